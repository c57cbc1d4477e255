"""``loom eval stereo``: synthesize (or read) stereo samples, perceive, match, judge.

A sample is *right* when every design segment in view is assigned its true observed
segment(s), exchanges between segments no camera can tell apart excepted
(:func:`perception.stereo.match.judge`). Timing covers perception and matching only:
synthesis and file reading are excluded, as the issue defines ``ms_per_sample_median``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from graphs.topology import Topology
from perception.stereo.match import judge, match_sample, min_leaf_length, true_segments
from perception.stereo.sample import StereoSample, read_sample
from schemas.errors import LoomError

__all__ = ["evaluate_stereo", "sample_folders"]

Progress = Callable[[int, int, str], None]


def sample_folders(root: Path) -> list[Path]:
    """The sample folders under ``root`` (each holds a ``calibration.json``), sorted."""
    if (root / "calibration.json").is_file():
        return [root]
    return sorted(p.parent for p in root.glob("*/calibration.json"))


def evaluate_stereo(
    topology: Topology,
    *,
    samples: int = 20,
    seed: int = 0,
    partial: bool = False,
    root: Path | None = None,
    knobs: Any = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Accuracy, segment accuracy, length error and time per sample (the issue's keys)."""
    source = (
        _read_set(root)
        if root is not None
        else _synthesize(topology, samples, seed, partial, knobs)
    )
    total = len(sample_folders(root)) if root is not None else samples
    shortest_seen = min_leaf_length(topology)
    right = 0
    seg_right = seg_total = 0
    errors: list[float] = []
    errors_fps: list[float] = []
    times: list[float] = []
    failures: list[dict[str, str]] = []
    per_sample: list[dict[str, Any]] = []
    for index, (name, sample) in enumerate(source):
        if progress is not None:
            progress(index, total, name)
        if isinstance(sample, LoomError):
            failures.append({"sample": name, "reason": str(sample)})
            per_sample.append({"name": name, "right": False, "error": str(sample)})
            continue
        truth = sample.truth
        if truth is None or sample.segments is None:
            failures.append({"sample": name, "reason": "no truth.json / segments.png"})
            continue
        clock = time.perf_counter()
        try:
            found = match_sample(topology, sample)
        except LoomError as exc:
            times.append(1e3 * (time.perf_counter() - clock))
            failures.append({"sample": name, "reason": f"{type(exc).__name__}: {exc}"})
            per_sample.append({"name": name, "right": False, "error": str(exc)})
            seg_total += len(truth.segments)
            continue
        times.append(1e3 * (time.perf_counter() - clock))
        ids = [s.id for s in truth.segments]
        observed_truth = true_segments(found.graph, sample.segments, ids)
        # in view: more of it in the frame than the shortest leaf perception keeps (a sliver
        # at the border is indistinguishable from a clip, and is pruned as one)
        visible = {s.id for s in truth.segments if s.visible_fraction * s.length_m >= shortest_seen}
        verdict = judge(topology, found, observed_truth, visible=visible)
        right += verdict.right
        seg_right += verdict.segments_right
        seg_total += verdict.segments
        if not verdict.right:
            failures.append(
                {"sample": name, "reason": f"wrong segments: {', '.join(verdict.wrong)}"}
            )
        true_length = {s.id: s.length_m for s in truth.segments if not s.truncated}
        by_id = {s.id: s for s in found.graph.spec.segments}
        # design segments matched to the same observed chain (a chain through an inliner)
        # form one group: its estimate is the chain's length, its truth the group's
        groups: dict[tuple[str, ...], list[str]] = {}
        for item in found.result.best.assignment:
            groups.setdefault(tuple(item.observed), []).append(item.segment)
        for chain, designs in groups.items():
            seen = [by_id[o] for o in chain]
            if any(o.truncated for o in seen) or not all(d in true_length for d in designs):
                continue
            if any(d in verdict.wrong for d in designs):
                continue  # a wrong match says nothing about the length estimate
            true = sum(true_length[d] for d in designs)
            errors.append(abs(sum(o.length for o in seen) - true))
            errors_fps.append(abs(sum(o.features["length_fps_m"] for o in seen) - true))
        per_sample.append(
            {
                "name": name,
                "right": verdict.right,
                "segments_right": verdict.segments_right,
                "segments": verdict.segments,
                "ms": round(times[-1], 1),
                "warnings": list(found.graph.warnings),
            }
        )
    if progress is not None:
        progress(total, total, "done")
    n = total
    return {
        "samples": n,
        "accuracy": right / n if n else 0.0,
        "segment_accuracy": seg_right / seg_total if seg_total else 0.0,
        "length_error_mean_m": statistics.fmean(errors) if errors else None,
        "length_error_fps_mean_m": statistics.fmean(errors_fps) if errors_fps else None,
        "ms_per_sample_median": statistics.median(times) if times else None,
        "failures": failures,
        "per_sample": per_sample,
    }


def _synthesize(
    topology: Topology, count: int, seed: int, partial: bool, knobs: Any
) -> Iterator[tuple[str, StereoSample | LoomError]]:
    from perception.synthetic.scenes import SynthKnobs, synthesize

    base = knobs if knobs is not None else SynthKnobs()
    if partial:
        base = replace(base, partial=True)
    for i in range(count):
        try:
            yield f"seed {seed + i}", synthesize(topology, seed=seed + i, knobs=base)
        except LoomError as exc:
            yield f"seed {seed + i}", exc


def _read_set(root: Path) -> Iterator[tuple[str, StereoSample | LoomError]]:
    for folder in sample_folders(root):
        try:
            yield folder.name, read_sample(folder)
        except LoomError as exc:
            yield folder.name, exc
