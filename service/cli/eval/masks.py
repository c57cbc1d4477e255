"""``loom eval masks``: how close a mask source comes to a data set's ground-truth mask.

Every instance figure rests on the cable mask it is handed, so the mask is measured on its own
too: for each image of a set, the mask of one source (``--mask``, the choices of ``loom eval
instances`` and the cable segmenter, ``model``) against the set's ground-truth mask
(:attr:`perception.evaluation.datasets.Sample.gt_mask`). The set's IoU is pooled — the sum of
the intersections over the sum of the unions (:func:`perception.evaluation.metrics.mask_overlap`)
— so that an image with little cable in it does not weigh as much as one full of cables; the
median of the per-image IoUs is reported beside it.

Time per image is image in → mask out (file reading excluded), one run per image after one
warm-up image, as the peers' figures are taken. For the files a set ships (``gt``, ``r101``,
``r50``) it is the time to read and binarise them, not a network's.

This module also holds what both evaluations share: :data:`MASK_CHOICES` and
:func:`mask_source`, which loads the segmenter once for a whole set.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.evaluation.datasets import Sample, open_dataset, read_soft_mask
from perception.evaluation.metrics import MaskOverlap, mask_overlap
from perception.image.masks import SBHC_HSV_RANGES, color_mask, given_mask
from schemas.errors import LoomError
from service.cli.files import FileProblem

__all__ = [
    "MASK_CHOICES",
    "MaskSource",
    "MissingMask",
    "evaluate_masks",
    "mask_source",
    "time_mask",
]

#: ``--mask`` choices: the ground truth, Loom's colour rule, the CVF-DLO authors' SBHC colour
#: thresholds (their published HSV ranges for SBHC's pink, green and teal cables on black: the
#: mask their code and the paper's SBHC rows use), the shipped DeepLabv3+ masks, or Loom's
#: cable segmenter (the shipped network, or the ONNX file of ``--model``).
MASK_CHOICES = ("gt", "color", "color-authors", "r101", "r50", "model")

#: A mask source of a set: one sample in, its ``(H, W)`` cable mask out.
MaskSource = Callable[[Sample], NDArray[np.bool_]]


class MissingMask(LoomError):
    """The chosen ``--mask`` is not shipped for this data set or image."""

    status = 422
    title = "Mask not available"


def mask_source(
    choice: str, *, model: Path | None = None, threads: int | None = None
) -> MaskSource:
    """The mask source ``choice`` of :data:`MASK_CHOICES`, ready to run on every sample.

    Parameters
    ----------
    choice : str
        One of :data:`MASK_CHOICES`.
    model : Path, optional
        With ``choice="model"``: the ONNX segmenter to run; ``None``: the one Loom ships.
    threads : int, optional
        With ``choice="model"``: the segmenter's thread count (``LOOM_SEGMENTER_THREADS``);
        ``None``: onnxruntime's default.

    Returns
    -------
    MaskSource
        The segmenter is loaded here, once, not per image.

    Raises
    ------
    ValueError
        An unknown ``choice``, or ``model`` with another choice than ``"model"``.
    FileProblem
        ``model`` is not a file (``field="--model"``).
    perception.image.model.InvalidModel
        ``model`` is no ONNX segmenter Loom can run (``field="model"``).
    """
    if choice not in MASK_CHOICES:
        raise ValueError(f"mask must be one of {', '.join(MASK_CHOICES)}, got {choice!r}")
    if model is not None and choice != "model":
        raise ValueError(f"a model file is only read with mask 'model', not {choice!r}")
    if choice == "model":
        return _segmenter(model, threads)
    return lambda sample: _mask_of(sample, choice)


def _segmenter(model: Path | None, threads: int | None) -> MaskSource:
    from perception.image.segmenter import load_segmenter

    if model is not None and not model.is_file():
        what = "a folder" if model.is_dir() else "no such file"
        raise FileProblem(f"{model} is {what}; expected an ONNX model file", field="--model")
    segment = load_segmenter(model, threads=threads)
    return lambda sample: np.asarray(segment(sample.image, allow_empty=True), dtype=bool)


def _mask_of(sample: Sample, choice: str) -> NDArray[np.bool_]:
    if choice == "gt":
        return np.asarray(sample.gt_mask)
    if choice == "color":
        return color_mask(sample.image, allow_empty=True)
    if choice == "color-authors":
        return color_mask(sample.image, allow_empty=True, hsv_ranges=SBHC_HSV_RANGES)
    path = sample.masks.get(choice)
    if path is None:
        raise MissingMask(
            f"no {choice} mask for {sample.name} (this set ships: "
            f"{', '.join(sorted(sample.masks)) or 'none'})",
            field="mask",
            location="query",
        )
    soft = read_soft_mask(path, shape=sample.shape)
    return given_mask(soft, soft=True, allow_empty=True)


def evaluate_masks(
    dataset: str,
    root: Path,
    *,
    mask: str,
    model: Path | None = None,
    threads: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, Any]:
    """Score one mask source against the ground-truth mask of every image; the ``--json`` keys.

    Parameters
    ----------
    dataset : str
        ``bwh``, ``ewd``, ``sbhc`` or ``labd``
        (:func:`~perception.evaluation.datasets.open_dataset`).
    root : Path
        The set's own folder.
    mask : str
        One of :data:`MASK_CHOICES`.
    model, threads : optional
        As for :func:`mask_source`.
    progress : callable, optional
        Called ``(done, total, name)`` after each image.

    Returns
    -------
    dict
        ``dataset``, ``mask``, ``model`` (the ``--model`` file; null: the shipped segmenter, or
        another source), ``mask_iou`` (pooled over the set), ``mask_iou_median``, ``images``,
        ``ms_per_image_median`` and ``per_image`` (``name``, ``mask_iou``, ``ms``).

    Raises
    ------
    MissingMask
        No image under ``root`` (``field="root"``), or the set ships no such mask.
    """
    source = mask_source(mask, model=model, threads=threads)
    data = open_dataset(dataset, root)
    if len(data) == 0:
        raise MissingMask(f"no images found under {root}", field="root", location="query")
    total = MaskOverlap()
    per_image: list[dict[str, Any]] = []
    for i, sample in enumerate(data):
        if i == 0:  # warm-up: the session's first run, lazy imports, first allocations
            source(sample)
        found, ms = time_mask(source, sample)
        overlap = mask_overlap(found, sample.gt_mask)
        total = total + overlap
        per_image.append({"name": sample.name, "mask_iou": overlap.iou, "ms": ms})
        if progress is not None:
            progress(i + 1, len(data), sample.name)
    return {
        "dataset": dataset.lower(),
        "mask": mask,
        "model": None if model is None else str(model),
        "mask_iou": total.iou,
        "mask_iou_median": statistics.median(p["mask_iou"] for p in per_image),
        "images": len(per_image),
        "ms_per_image_median": statistics.median(p["ms"] for p in per_image),
        "per_image": per_image,
    }


def time_mask(source: MaskSource, sample: Sample) -> tuple[NDArray[np.bool_], float]:
    """The mask of ``sample`` and the time it took, ms (one run)."""
    start = time.perf_counter()
    found = source(sample)
    return found, (time.perf_counter() - start) * 1e3
