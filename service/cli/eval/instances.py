"""``loom eval instances``: run the one-image instance pipeline over a data set and score it.

Time per image is mask in → routes and their masks out (file reading excluded),
after one warm-up image; scores are the authors' PQ_dlo, the standard PQ and
DICE (:mod:`perception.evaluation.metrics`), means over images, per tier and per image.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np

from perception.evaluation.datasets import Sample, open_dataset, read_soft_mask
from perception.evaluation.metrics import ImageScores, mean_by_tier, mean_scores, score_image
from perception.image.masks import SBHC_HSV_RANGES, color_mask, given_mask
from perception.instances import (
    METHODS,
    FaithfulOptions,
    Instances,
    LoomOptions,
    Method,
    segment_instances,
)
from schemas.errors import LoomError

__all__ = ["MASK_CHOICES", "evaluate_instances", "progress_bar"]

#: ``--mask`` choices: the ground truth, Loom's colour rule, the CVF-DLO authors' SBHC colour
#: thresholds (their published HSV ranges for SBHC's pink, green and teal cables on black: the
#: mask their code and the paper's SBHC rows use), or the shipped DeepLabv3+ masks.
MASK_CHOICES = ("gt", "color", "color-authors", "r101", "r50")
#: Data sets of branched harnesses (routes overlap on trunks: keep every candidate route).
_BRANCHED = {"bwh", "labd"}


class MissingMask(LoomError):
    """The chosen ``--mask`` is not shipped for this data set or image."""

    status = 422
    title = "Mask not available"


def _mask_of(sample: Sample, choice: str) -> np.ndarray:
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


def progress_bar(stream: TextIO = sys.stderr) -> Callable[[int, int, str], None]:
    """A one-line progress bar on ``stream`` (a terminal or a log)."""

    def show(done: int, total: int, name: str) -> None:
        width = 30
        filled = int(width * done / max(total, 1))
        stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {name:<14}")
        if done == total:
            stream.write("\n")
        stream.flush()

    return show


def _overlay(sample: Sample, found: Instances) -> np.ndarray:
    import cv2

    canvas = (sample.image * 0.4).astype(np.uint8)
    rng = np.random.default_rng(0)
    for route in found.routes:
        colour = rng.integers(60, 256, size=3)
        canvas[route.mask] = (0.4 * canvas[route.mask] + 0.6 * colour).astype(np.uint8)
        if len(route.pixels):
            cv2.polylines(
                canvas,
                [route.pixels[:, ::-1].astype(np.int32)],
                False,
                tuple(int(c) for c in colour),
                1,
            )
    return canvas


def evaluate_instances(
    dataset: str,
    root: Path,
    *,
    mask: str = "gt",
    overlays: Path | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    method: str = "loom",
    repeat: int = 1,
    options: FaithfulOptions | LoomOptions | None = None,
) -> dict[str, Any]:
    """Score the instance pipeline on every image of ``root``; the keys of ``--json``.

    Parameters
    ----------
    dataset : str
        ``bwh``, ``ewd``, ``sbhc`` or ``labd``
        (:func:`~perception.evaluation.datasets.open_dataset`); ``bwh`` and ``labd`` are
        branched.
    root : Path
        The set's own folder.
    mask : str, optional
        One of :data:`MASK_CHOICES`: where the cable mask comes from.
    overlays : Path, optional
        A folder to write each image's routes to, drawn over it.
    progress : callable, optional
        Called ``(done, total, name)`` after each image.
    method : str, optional
        ``method=`` of :func:`~perception.instances.segment_instances`.
    repeat : int, optional
        Each image is timed ``repeat`` times and its fastest run kept (``ms``), so that other
        work on the machine, which only ever slows a run down, moves the figures less.
    options : FaithfulOptions or LoomOptions, optional
        The options of ``method``; ``None``: its defaults.

    Returns
    -------
    dict
        The report: overall, per-tier and per-image scores and times.
    """
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat!r}")
    if mask not in MASK_CHOICES:
        raise ValueError(f"mask must be one of {', '.join(MASK_CHOICES)}, got {mask!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    chosen = cast(Method, method)
    data = open_dataset(dataset, root)
    if len(data) == 0:
        raise MissingMask(f"no images found under {root}", field="root", location="query")
    branched = dataset.lower() in _BRANCHED
    if overlays is not None:
        overlays.mkdir(parents=True, exist_ok=True)
    scores: list[ImageScores] = []
    per_image: list[dict[str, Any]] = []
    times: list[float] = []
    for i, sample in enumerate(data):
        foreground = _mask_of(sample, mask)
        if i == 0:  # warm-up: caches, lazy imports, first allocations
            segment_instances(
                sample.image, foreground, branched=branched, method=chosen, options=options
            )
        found, ms = _fastest(
            repeat,
            partial(
                segment_instances,
                sample.image,
                foreground,
                branched=branched,
                method=chosen,
                options=options,
            ),
        )
        routes = [r.mask for r in found.routes]
        score = score_image(
            routes,
            sample.instances,
            sample.gt_mask,
            pred_mask=foreground if not routes else None,
            name=sample.name,
            tier=sample.tier,
        )
        scores.append(score)
        times.append(ms)
        per_image.append(
            {
                "name": sample.name,
                "pq_dlo": score.pq_dlo,
                "pq": score.pq,
                "dice": score.dice,
                "ms": ms,
            }
        )
        if overlays is not None:
            import cv2

            cv2.imwrite(str(overlays / f"{sample.name}.png"), _overlay(sample, found))
        if progress is not None:
            progress(i + 1, len(data), sample.name)
    return _report(dataset, mask, method, repeat, scores, times, per_image)


def _fastest(repeat: int, run: Callable[[], Instances]) -> tuple[Instances, float]:
    """The last result of ``repeat`` runs and the fastest run's time (ms)."""
    ms = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        found = run()
        ms = min(ms, (time.perf_counter() - start) * 1e3)
    return found, ms


def _report(
    dataset: str,
    mask: str,
    method: str,
    repeat: int,
    scores: list[ImageScores],
    times: list[float],
    per_image: list[dict[str, Any]],
) -> dict[str, Any]:
    """The ``--json`` report of :func:`evaluate_instances`."""
    overall = mean_scores(scores)
    return {
        "dataset": dataset.lower(),
        "mask": mask,
        "method": method,
        "pq_dlo": overall.pq_dlo,
        "pq": overall.pq,
        "dice": overall.dice,
        "images": overall.count,
        "ms_per_image_median": statistics.median(times),
        "repeat": repeat,
        "per_tier": {
            tier: {"pq_dlo": m.pq_dlo, "pq": m.pq, "dice": m.dice, "images": m.count}
            for tier, m in sorted(mean_by_tier(scores).items())
        },
        "per_image": per_image,
    }
