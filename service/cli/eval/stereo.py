"""``loom eval stereo``: synthesize (or read) stereo samples, perceive, match, judge.

A sample is *right* when every design segment in view is assigned its true observed
segment(s), judged exactly (:func:`perception.stereo.match.judge`; no exchange rule). It is
*right or flagged* when every wrong segment was one the match said it is not sure of, with
the segment it truly saw among those it ``exchanges_with``; a wrong segment the match called
sure is *confidently wrong*. Timing covers perception and matching only:
synthesis and file reading are excluded, as the issue defines ``ms_per_sample_median``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from graphs.topology import Topology
from perception.stereo import (
    StereoMatch,
    StereoSample,
    Verdict,
    judge,
    match_sample,
    min_leaf_length,
    read_sample,
    true_segments,
)
from schemas.errors import LoomError
from schemas.sample import SampleTruth

if TYPE_CHECKING:
    from perception.synthetic import SynthKnobs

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
    knobs: SynthKnobs | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Accuracy, segment accuracy, length error and time per sample (the issue's keys).

    Samples are synthesized (``samples`` of them from ``seed``, with ``knobs``, partial views
    when ``partial``) or, with ``root``, read from a saved set; each is perceived, matched
    and judged against its truth.
    """
    source = (
        _read_set(root)
        if root is not None
        else _synthesize(topology, samples, seed, partial, knobs)
    )
    total = len(sample_folders(root)) if root is not None else samples
    shortest_seen = min_leaf_length(topology)
    tally = _Tally()
    for index, (name, sample) in enumerate(source):
        if progress is not None:
            progress(index, total, name)
        _score(topology, name, sample, shortest_seen, tally)
    if progress is not None:
        progress(total, total, "done")
    return _report(tally, total)


@dataclass
class _Tally:
    """Running totals over the samples of one evaluation."""

    right: int = 0
    right_or_flagged: int = 0
    segments_right: int = 0
    segments: int = 0
    confidently_wrong: int = 0
    doubtful: int = 0
    verdicts: dict[str, int] = field(default_factory=dict)  # the match's verdict, counted
    errors: list[float] = field(default_factory=list)  # |estimate − truth| (m) per chain
    errors_fps: list[float] = field(default_factory=list)  # the same, farthest point sampling
    times: list[float] = field(default_factory=list)  # ms of perception and matching
    failures: list[dict[str, str]] = field(default_factory=list)
    per_sample: list[dict[str, Any]] = field(default_factory=list)


def _score(
    topology: Topology,
    name: str,
    sample: StereoSample | LoomError,
    shortest_seen: float,
    tally: _Tally,
) -> None:
    """Perceive, match and judge one sample; add what it shows to ``tally``."""
    if isinstance(sample, LoomError):
        tally.failures.append({"sample": name, "reason": str(sample)})
        tally.per_sample.append({"name": name, "right": False, "error": str(sample)})
        return
    truth = sample.truth
    if truth is None or sample.segments is None:
        tally.failures.append({"sample": name, "reason": "no truth.json / segments.png"})
        return
    clock = time.perf_counter()
    try:
        found = match_sample(topology, sample)
    except LoomError as exc:
        tally.times.append(1e3 * (time.perf_counter() - clock))
        tally.failures.append({"sample": name, "reason": f"{type(exc).__name__}: {exc}"})
        tally.per_sample.append({"name": name, "right": False, "error": str(exc)})
        tally.segments += len(truth.segments)
        return
    tally.times.append(1e3 * (time.perf_counter() - clock))
    ids = [s.id for s in truth.segments]
    observed_truth = true_segments(found.graph, sample.segments, ids)
    # in view: more of it in the frame than the shortest leaf perception keeps (a sliver
    # at the border is indistinguishable from a clip, and is pruned as one)
    visible = {s.id for s in truth.segments if s.visible_fraction * s.length_m >= shortest_seen}
    verdict = judge(topology, found, observed_truth, visible=visible)
    tally.right += verdict.right
    tally.right_or_flagged += verdict.right_or_flagged
    tally.segments_right += verdict.segments_right
    tally.segments += verdict.segments
    tally.confidently_wrong += len(verdict.confidently_wrong)
    tally.doubtful += len(verdict.doubtful)
    said = found.result.verdict or "none"
    tally.verdicts[said] = tally.verdicts.get(said, 0) + 1
    if not verdict.right:
        tally.failures.append(
            {"sample": name, "reason": f"wrong segments: {', '.join(verdict.wrong)}"}
        )
    _length_errors(found, truth, verdict, tally)
    tally.per_sample.append(
        {
            "name": name,
            "right": verdict.right,
            "right_or_flagged": verdict.right_or_flagged,
            "verdict": found.result.verdict,
            "confidently_wrong": list(verdict.confidently_wrong),
            "doubtful": list(verdict.doubtful),
            "segments_right": verdict.segments_right,
            "segments": verdict.segments,
            "ms": round(tally.times[-1], 1),
            "warnings": list(found.graph.warnings),
        }
    )


def _length_errors(found: StereoMatch, truth: SampleTruth, verdict: Verdict, tally: _Tally) -> None:
    """Add the length errors of the rightly matched, untruncated chains of one sample.

    Design segments matched to the same observed chain (a chain through an inliner) form one
    group: its estimate is the chain's length, its truth the group's.
    """
    true_length = {s.id: s.length_m for s in truth.segments if not s.truncated}
    by_id = {s.id: s for s in found.graph.spec.segments}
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
        tally.errors.append(abs(sum(o.length for o in seen) - true))
        tally.errors_fps.append(abs(sum(o.features["length_fps_m"] for o in seen) - true))


def _report(tally: _Tally, n: int) -> dict[str, Any]:
    """The evaluation's JSON document over ``n`` samples."""
    return {
        "samples": n,
        "accuracy": tally.right / n if n else 0.0,
        "accuracy_sure": tally.right_or_flagged / n if n else 0.0,
        "segment_accuracy": tally.segments_right / tally.segments if tally.segments else 0.0,
        "confidently_wrong_rate": (
            tally.confidently_wrong / tally.segments if tally.segments else 0.0
        ),
        "doubtful_rate": tally.doubtful / tally.segments if tally.segments else 0.0,
        "verdict_counts": dict(sorted(tally.verdicts.items())),
        "length_error_mean_m": statistics.fmean(tally.errors) if tally.errors else None,
        "length_error_fps_mean_m": (
            statistics.fmean(tally.errors_fps) if tally.errors_fps else None
        ),
        "ms_per_sample_median": statistics.median(tally.times) if tally.times else None,
        "failures": tally.failures,
        "per_sample": tally.per_sample,
    }


def _synthesize(
    topology: Topology, count: int, seed: int, partial: bool, knobs: SynthKnobs | None
) -> Iterator[tuple[str, StereoSample | LoomError]]:
    """Samples ``seed``, ``seed + 1``, … synthesized; a sample that cannot be made, its error."""
    from perception.synthetic import SynthKnobs, synthesize

    base = knobs if knobs is not None else SynthKnobs()
    if partial:
        base = replace(base, partial=True)
    for i in range(count):
        try:
            yield f"seed {seed + i}", synthesize(topology, seed=seed + i, knobs=base)
        except LoomError as exc:
            yield f"seed {seed + i}", exc


def _read_set(root: Path) -> Iterator[tuple[str, StereoSample | LoomError]]:
    """The samples of a saved set, by folder name; a folder that cannot be read, its error."""
    for folder in sample_folders(root):
        try:
            yield folder.name, read_sample(folder)
        except LoomError as exc:
            yield folder.name, exc
