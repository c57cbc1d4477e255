"""``loom eval instances``: run the one-image instance pipeline over a data set and score it.

Time per image is mask in → routes and their masks out (file reading excluded),
after one warm-up image; the mask source's own time is reported beside it (one run per image).
Scores are the authors' PQ_dlo, the standard PQ and DICE (:mod:`perception.evaluation.metrics`),
means over images, per tier and per image, and Kirillov's PQ of the whole set (``pq_pooled``,
from the TP, FP, FN and matched IoU of every image).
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

from perception.evaluation.datasets import Sample, open_dataset
from perception.evaluation.metrics import (
    ImageScores,
    mean_by_tier,
    mean_scores,
    pooled_panoptic,
    score_image,
)
from perception.instances import (
    METHODS,
    FaithfulOptions,
    Instances,
    LoomOptions,
    Method,
    segment_instances,
)
from service.cli.eval.masks import MASK_CHOICES, MissingMask, mask_source, time_mask
from service.jobs.requests import BRANCHED, SEGMENT_BRANCHED

__all__ = ["MASK_CHOICES", "MissingMask", "evaluate_instances", "progress_bar"]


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
    model: Path | None = None,
    threads: int | None = None,
    branched: str = "auto",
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
        (:func:`~perception.evaluation.datasets.open_dataset`).
    root : Path
        The set's own folder.
    mask : str, optional
        One of :data:`MASK_CHOICES`: where the cable mask comes from.
    model : Path, optional
        With ``mask="model"``: the ONNX segmenter; ``None``: the one Loom ships.
    threads : int, optional
        With ``mask="model"``: the segmenter's threads; ``None``: onnxruntime's default.
    branched : {"auto", "yes", "no"}, optional
        ``auto`` (default): the instance method decides at each junction whether it is a
        crossing or a bifurcation; ``yes`` / ``no`` override it for every image. Whatever the
        data set is called.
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
        The report: overall (``pq`` the per-image mean, ``pq_pooled`` with ``tp``, ``fp``,
        ``fn`` over the set), per-tier and per-image scores and times.
    """
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if branched not in BRANCHED:
        raise ValueError(f"branched must be one of {', '.join(BRANCHED)}, got {branched!r}")
    chosen = cast(Method, method)
    source = mask_source(mask, model=model, threads=threads)
    data = open_dataset(dataset, root)
    if len(data) == 0:
        raise MissingMask(f"no images found under {root}", field="root", location="query")
    segment = partial(
        segment_instances, branched=SEGMENT_BRANCHED[branched], method=chosen, options=options
    )
    if overlays is not None:
        overlays.mkdir(parents=True, exist_ok=True)
    scores: list[ImageScores] = []
    per_image: list[dict[str, Any]] = []
    times: list[float] = []
    mask_times: list[float] = []
    for i, sample in enumerate(data):
        if i == 0:  # warm-up: caches, lazy imports, first allocations (the mask's too)
            segment(sample.image, source(sample))
        foreground, mask_ms = time_mask(source, sample)
        found, ms = _fastest(repeat, partial(segment, sample.image, foreground))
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
        mask_times.append(mask_ms)
        per_image.append(
            {
                "name": sample.name,
                "pq_dlo": score.pq_dlo,
                "pq": score.pq,
                "dice": score.dice,
                "tp": score.counts.tp,
                "fp": score.counts.fp,
                "fn": score.counts.fn,
                "ms": ms,
                "mask_ms": mask_ms,
            }
        )
        if overlays is not None:
            import cv2

            cv2.imwrite(str(overlays / f"{sample.name}.png"), _overlay(sample, found))
        if progress is not None:
            progress(i + 1, len(data), sample.name)
    asked = {
        "dataset": dataset.lower(),
        "mask": mask,
        "model": None if model is None else str(model),
        "method": method,
        "branched": branched,
    }
    return _report(asked, repeat, scores, times, mask_times, per_image)


def _fastest(repeat: int, run: Callable[[], Instances]) -> tuple[Instances, float]:
    """The last result of ``repeat`` runs and the fastest run's time (ms)."""
    ms = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        found = run()
        ms = min(ms, (time.perf_counter() - start) * 1e3)
    return found, ms


def _report(
    asked: dict[str, Any],
    repeat: int,
    scores: list[ImageScores],
    times: list[float],
    mask_times: list[float],
    per_image: list[dict[str, Any]],
) -> dict[str, Any]:
    """The ``--json`` report of :func:`evaluate_instances`: what was asked, then the figures."""
    overall = mean_scores(scores)
    pooled = pooled_panoptic(scores)
    return {
        **asked,
        "pq_dlo": overall.pq_dlo,
        "pq": overall.pq,
        "pq_pooled": pooled.pq,
        "tp": pooled.tp,
        "fp": pooled.fp,
        "fn": pooled.fn,
        "dice": overall.dice,
        "images": overall.count,
        "ms_per_image_median": statistics.median(times),
        "mask_ms_per_image_median": statistics.median(mask_times),
        "repeat": repeat,
        "per_tier": {
            tier: {"pq_dlo": m.pq_dlo, "pq": m.pq, "dice": m.dice, "images": m.count}
            for tier, m in sorted(mean_by_tier(scores).items())
        },
        "per_image": per_image,
    }
