"""A stereo sample and a design → which observed segment is which design segment.

The whole chain of [Topo23]_: :func:`perception.stereo.graph.stereo_graph` (§II-C, pruned to
the design's leaf count) and :func:`graphs.optimal.match` (the solution space of Algorithms 1–2
ranked by the feature cost of Eq. 4). For synthetic samples, :func:`judge` says whether the
correspondence is right against the sample's ground truth, as [Topo23]_ §III scores its 54
samples: a sample is right when every segment is.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import partial as bind

import numpy as np
from numpy.typing import NDArray

from graphs.confidence import NoiseModel
from graphs.cost import CostWeights
from graphs.observed import build_observed
from graphs.optimal import MatchResult, doubtful_segments, match
from graphs.topology import NodeKind, Topology
from perception.stereo.crossings import JunctionReadings
from perception.stereo.graph import StereoGraph, StereoOptions, stereo_graph
from perception.stereo.overlay import draw_graph
from perception.stereo.sample import StereoSample
from schemas.errors import LoomError, Unmatchable
from schemas.sample import ATTACHMENT_LABEL

__all__ = [
    "EXCHANGE_TOLERANCE_M",
    "StereoMatch",
    "Verdict",
    "branch_count",
    "graph_overlay",
    "judge",
    "leaf_count",
    "match_overlay",
    "match_sample",
    "match_title",
    "min_leaf_length",
    "true_segments",
]

#: Design segments whose lengths differ by less than this (and whose diameters are equal)
#: may be exchanged: no camera can tell them apart (ζ_feature at 5 mm).
EXCHANGE_TOLERANCE_M = 0.005
#: Most other readings of the skeleton's junctions tried where the first does not embed in the
#: design (each is a perception and a match: about 0.1 s on a 2-core machine).
MAX_READINGS = 8


@dataclass(frozen=True)
class StereoMatch:
    """The observed graph of a sample and its match against the design.

    Attributes
    ----------
    graph : StereoGraph
        What perception saw.
    result : MatchResult
        The ranked correspondences (:func:`graphs.optimal.match`).
    timings_ms : dict of str to float
        Perception's steps, ``perception`` and ``matching``.
    """

    graph: StereoGraph
    result: MatchResult
    timings_ms: dict[str, float]


def leaf_count(topology: Topology) -> int:
    """The design's leaf nodes.

    Parameters
    ----------
    topology : Topology

    Returns
    -------
    int
    """
    return sum(1 for kind in topology.kind.values() if kind == NodeKind.LEAF)


def branch_count(topology: Topology) -> int:
    """The design's branch nodes (three segments or more).

    Parameters
    ----------
    topology : Topology

    Returns
    -------
    int
    """
    return sum(1 for kind in topology.kind.values() if kind == NodeKind.BRANCH)


def min_leaf_length(topology: Topology, options: StereoOptions | None = None) -> float:
    """The shortest observed leaf segment kept: shorter ones are clutter (clips, connectors).

    Parameters
    ----------
    topology : Topology
        The design.
    options : StereoOptions, optional
        Its ``min_leaf_m`` is the default threshold.

    Returns
    -------
    float
        Metres: the threshold, bounded by half the design's shortest leaf segment (a design
        may have leaves shorter than a clip).
    """
    threshold = (options or StereoOptions()).min_leaf_m
    leaf_lengths = [
        s.length
        for s in topology.segments
        if s.length is not None
        and (topology.kind[s.parent] == NodeKind.LEAF or topology.kind[s.child] == NodeKind.LEAF)
    ]
    return min([threshold, *(0.5 * x for x in leaf_lengths)])


def match_sample(
    topology: Topology,
    sample: StereoSample,
    *,
    k: int = 3,
    partial: bool | None = None,
    max_hidden: int = 2,
    options: StereoOptions | None = None,
    weights: CostWeights | None = None,
    mask: NDArray[np.bool_] | None = None,
    noise: NoiseModel | None = None,
) -> StereoMatch:
    """Perceive ``sample`` (leaves pruned to the design's) and match it to ``topology``.

    The match's confidence uses each observed segment's own ``length_std`` (perception's
    error model, :mod:`perception.stereo.noise`) in place of ``noise``'s global σ.

    Parameters
    ----------
    topology : Topology
        The design; every segment should have a length (metres).
    sample : StereoSample
    k : int
        Correspondences kept, best first.
    partial : bool, optional
        Whether the view may miss part of the harness; None lets the matcher decide.
    max_hidden : int
        Most design segments a partial view may leave unseen.
    options : StereoOptions, optional
        Perception's parameters; the defaults when omitted.
    weights : CostWeights, optional
        The feature cost's weights; the defaults when omitted.
    mask : (H, W) ndarray of bool, optional
        A harness mask made elsewhere (a colour rule, a model) instead of the sample's own
        mask or background subtraction.
    noise : NoiseModel, optional
        The global σ (where a segment has no ``length_std``) and the relative manufacturing
        tolerance (where the design gives none, ``LOOM_LENGTH_TOLERANCE_REL``); the defaults
        when omitted.

    Returns
    -------
    StereoMatch
    """
    clock = time.perf_counter()
    perceive = bind(
        stereo_graph,
        sample,
        expected_leaves=leaf_count(topology),
        options=options,
        min_leaf_m=min_leaf_length(topology, options),
        expected_branches=branch_count(topology),
    )
    graph = perceive(mask=mask)
    perceived = time.perf_counter()

    def solve(seen: StereoGraph) -> MatchResult:
        return match(
            topology,
            build_observed(seen.spec),
            k=k,
            partial=partial,
            max_hidden=max_hidden,
            weights=weights or CostWeights(),
            noise=noise,
        )

    readings_ms = None
    try:
        result = solve(graph)
    except Unmatchable:
        again = time.perf_counter()
        read = _read_again(graph, perceive, solve)
        if read is None:
            raise
        graph, result = read
        readings_ms = round(1e3 * (time.perf_counter() - again), 2)
    done = time.perf_counter()
    timings = {
        **graph.timings_ms,
        "perception": round(1e3 * (perceived - clock), 2),
        "matching": round(1e3 * (done - perceived), 2),
    }
    if readings_ms is not None:
        timings["readings"] = readings_ms
    return StereoMatch(graph=graph, result=result, timings_ms=timings)


def _read_again(
    graph: StereoGraph,
    perceive: Callable[..., StereoGraph],
    solve: Callable[[StereoGraph], MatchResult],
) -> tuple[StereoGraph, MatchResult] | None:
    """The sample seen with one junction read the other way, where the first reading does not
    embed in the design; ``None`` where no other reading does either.

    A junction on a skeleton cycle is a crossing or the harness's own branch point, and the
    depth cannot always tell (two junctions of one cycle both borne out, or none): a wrong
    reading leaves a false leaf and a false branch point, or cuts a branch off its node, and
    then no correspondence embeds. Each resolved crossing is tried as a node, and each
    junction left a node tried as a crossing first (:class:`JunctionReadings`), one at a
    time, on the same mask and table plane, at most :data:`MAX_READINGS`; of those that embed,
    the one whose best correspondence costs least is kept, with a warning naming the junction.
    """
    resolved = {c.centre for c in graph.tree.crossings}
    others = [JunctionReadings(avoid=frozenset({c})) for c in graph.tree.junctions if c in resolved]
    others += [
        JunctionReadings(first=frozenset({c})) for c in graph.tree.junctions if c not in resolved
    ]
    best: tuple[StereoGraph, MatchResult, JunctionReadings] | None = None
    for reading in others[:MAX_READINGS]:
        try:
            seen = perceive(mask=graph.mask, table=graph.table, readings=reading)
            if {c.centre for c in seen.tree.crossings} == resolved:
                continue  # the junction's test refused the other reading: nothing changed
            result = solve(seen)
        except LoomError:
            continue
        if best is None or result.best.cost < best[1].best.cost:
            best = (seen, result, reading)
    if best is None:
        return None
    seen, result, reading = best
    (centre,) = reading.avoid or reading.first
    what = "the harness's own branch point" if reading.avoid else "a crossing"
    warning = (
        f"the junction at pixel {centre} (row, col) was read as {what}: the first reading of "
        "it gave a graph that does not fit the design"
    )
    return replace(seen, warnings=(*seen.warnings, warning)), result


def graph_overlay(image: NDArray[np.uint8], graph: StereoGraph) -> NDArray[np.uint8]:
    """Each observed segment in its own colour; leaves ringed, branch nodes with degree.

    The title counts segments, leaves and branch nodes; the legend gives each segment's colour.

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR, the sample's image.
    graph : StereoGraph

    Returns
    -------
    (H, W, 3) ndarray of uint8
        BGR.
    """
    leaves, branches = _nodes(graph)
    title = (
        f"observed: {len(graph.pixels)} segments | {len(leaves)} leaves | "
        f"{len(branches)} branch nodes"
    )
    return draw_graph(
        image,
        graph.pixels,
        leaves=leaves,
        branches=branches,
        thickness=_thickness(graph),
        title=title,
    )


def match_overlay(image: NDArray[np.uint8], found: StereoMatch) -> NDArray[np.uint8]:
    """Each observed segment in the colour (and with the name) of its design segment.

    The title gives the cost, the margin and the solution count; the legend each design
    segment's colour; segments of :func:`graphs.optimal.doubtful_segments` (those the first
    alternative exchanges when the margin is under half the cost) are outlined and hatched.

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR, the sample's image.
    found : StereoMatch
        Its best correspondence is drawn; unassigned observed segments are grey.

    Returns
    -------
    (H, W, 3) ndarray of uint8
        BGR.
    """
    labels: dict[str, str | None] = dict.fromkeys(found.graph.pixels)
    for item in found.result.best.assignment:
        for observed in item.observed:
            labels[observed] = item.segment
    leaves, branches = _nodes(found.graph)
    result = found.result
    return draw_graph(
        image,
        found.graph.pixels,
        labels=labels,
        leaves=leaves,
        branches=branches,
        thickness=_thickness(found.graph),
        title=match_title(result),
        doubtful=doubtful_segments(result),
        names=[a.segment for a in result.best.assignment] + list(result.unmatched_segments),
    )


def match_title(result: MatchResult) -> str:
    """An overlay's title line: cost, margin, solution count (and what was not seen)."""
    margin = "none" if result.margin is None else f"{result.margin:.4f}"
    count = str(result.solution_count)
    count = count if len(count) <= 12 else f"{result.solution_count:.3e}"
    parts = [f"cost {result.best.cost:.4f}", f"margin {margin}", f"{count} solutions"]
    reversed_ = sum(a.reversed for a in result.best.assignment)
    if reversed_:
        parts.append(f"{reversed_} reversed")
    if result.unmatched_segments:
        parts.append(f"{len(result.unmatched_segments)} not seen")
    return " | ".join(parts)


def _thickness(graph: StereoGraph) -> int:
    """Line width (px): half a cable width, within 2–8."""
    return int(np.clip(round(graph.tree.width_px * 0.5), 2, 8))


def _nodes(
    graph: StereoGraph,
) -> tuple[list[tuple[int, int]], list[tuple[tuple[int, int], int]]]:
    """The leaf pixels, and the branch-node pixels with their degrees."""
    deg = graph.tree.degree()
    leaves = [graph.tree.nodes[n] for n, d in deg.items() if d == 1]
    branches = [(graph.tree.nodes[n], d) for n, d in deg.items() if d >= 3]
    return leaves, branches


# ---------------------------------------------------------------------------------------------
# ground truth


def true_segments(
    graph: StereoGraph, segments: NDArray[np.integer], truth_ids: list[str], *, share: float = 0.1
) -> dict[str, frozenset[str]]:
    """Observed segment → the design segments its skeleton pixels truly lie on.

    ``segments`` is the sample's per-pixel label map (``k + 1`` = ``truth_ids[k]``); pixels
    on attachments or background do not vote. A design segment counts when it holds at
    least ``share`` of the voting pixels: an observed segment through a degree-2 design node
    (an inliner, which no camera sees) lies on both design segments of the chain.

    Parameters
    ----------
    graph : StereoGraph
    segments : (H, W) ndarray of int
        The sample's label map.
    truth_ids : list of str
        ``truth.segments``' ids, in label order.
    share : float
        Smallest share of the voting pixels that makes a design segment count.

    Returns
    -------
    dict of str to frozenset of str
        Observed segment id → design segment ids; empty when none of its pixels is on a cable.
    """
    out: dict[str, frozenset[str]] = {}
    for sid, rc in graph.pixels.items():
        values = segments[rc[:, 0], rc[:, 1]]
        votes = Counter(int(v) for v in values if 0 < v < ATTACHMENT_LABEL)
        total = sum(votes.values())
        out[sid] = frozenset(
            truth_ids[label - 1] for label, n in votes.items() if n >= share * total
        )
    return out


@dataclass(frozen=True)
class Verdict:
    """How right a match is against the truth.

    Attributes
    ----------
    right : bool
        Every judged design segment is right.
    segments_right, segments : int
        Right ones, and all judged.
    wrong : tuple of str
        The design segments judged wrong, sorted.
    """

    right: bool
    segments_right: int
    segments: int
    wrong: tuple[str, ...]
    right_or_flagged: bool = True  # every judged segment right, or not sure and its truth named
    confidently_wrong: tuple[str, ...] = ()  # judged wrong while the match said sure
    doubtful: tuple[str, ...] = ()  # judged segments the match said it is not sure of


def judge(
    topology: Topology,
    found: StereoMatch,
    observed_truth: Mapping[str, frozenset[str]],
    *,
    visible: set[str] | None = None,
    tolerance_m: float = 0.0,
) -> Verdict:
    """Is every design segment assigned its true observed segment(s)?

    Judged exactly by default: a design segment counts right when each observed segment
    assigned to it truly lies on it (see :func:`true_segments`); with ``tolerance_m`` > 0,
    also when it lies on a design segment whose length is within ``tolerance_m`` and whose
    diameter is equal (the old exchange rule, :data:`EXCHANGE_TOLERANCE_M`). A design segment
    left unassigned while in view is wrong. With the match's per-segment confidence
    (:mod:`graphs.confidence`), a wrong segment the match called sure is *confidently wrong*;
    one it was not sure of is *flagged* when the design segment it truly saw is among those it
    ``exchanges_with``. A design segment left unseen while in view is not claimed surely
    when segments the match is not sure of name it among theirs; it is flagged when one of
    those holds its true image. Without confidence (large designs) every segment counts as
    sure.

    Parameters
    ----------
    topology : Topology
        The design.
    found : StereoMatch
        Its best correspondence is judged.
    observed_truth : mapping of str to frozenset of str
        :func:`true_segments` of the sample.
    visible : set of str, optional
        The design segments that can be judged (those in view); default all.
    tolerance_m : float
        Segments whose lengths differ by less (and whose diameters are equal) may be exchanged.

    Returns
    -------
    Verdict
    """
    judged = set(visible) if visible is not None else {s.id for s in topology.segments}
    by_design: dict[str, tuple[str, ...]] = {
        a.segment: a.observed for a in found.result.best.assignment
    }
    confidence = {c.segment: c for c in found.result.confidence}
    named_by: dict[str, list[str]] = {}  # a segment -> the segments not sure of, naming it
    for doubted in found.result.confidence:
        if not doubted.sure:
            for other in doubted.exchanges_with:
                named_by.setdefault(other, []).append(doubted.segment)
    wrong, unflagged, confidently_wrong, doubtful = [], [], [], []
    for seg_id in sorted(judged):
        c = confidence.get(seg_id)
        observed = by_design.get(seg_id, ())
        if not observed and c is None and seg_id in named_by:
            # left unseen, but named by segments the match is not sure of: "unseen" is not
            # claimed surely, and it is flagged where one of them holds its true image
            doubtful.append(seg_id)
            wrong.append(seg_id)
            held = {
                t
                for n in named_by[seg_id]
                for o in by_design.get(n, ())
                for t in observed_truth.get(o, ())
            }
            if seg_id not in held:
                unflagged.append(seg_id)
            continue
        sure = c is None or c.sure
        if not sure:
            doubtful.append(seg_id)
        if observed and all(
            any(_alike(topology, seg_id, t, tolerance_m) for t in observed_truth.get(o, ()))
            for o in observed
        ):
            continue
        wrong.append(seg_id)
        if sure:
            confidently_wrong.append(seg_id)
            unflagged.append(seg_id)
            continue
        truly = {t for o in observed for t in observed_truth.get(o, ())} - {seg_id}
        if not observed or not truly or not truly <= set(c.exchanges_with if c else ()):
            unflagged.append(seg_id)
    return Verdict(
        right=not wrong,
        segments_right=len(judged) - len(wrong),
        segments=len(judged),
        wrong=tuple(wrong),
        right_or_flagged=not unflagged,
        confidently_wrong=tuple(confidently_wrong),
        doubtful=tuple(doubtful),
    )


def _alike(topology: Topology, a: str, b: str, tolerance_m: float) -> bool:
    """Whether design segments ``a`` and ``b`` are the same or cannot be told apart."""
    if a == b:
        return True
    sa, sb = topology.by_id[a], topology.by_id[b]
    if sa.length is None or sb.length is None:
        return False
    return abs(sa.length - sb.length) < tolerance_m and sa.diameter == sb.diameter
