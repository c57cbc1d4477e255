"""The best correspondence between a design T and an observed graph G, without enumeration.

[Topo23]_ (Algorithms 1–2) enumerates every correspondence and scores each by
f(X) (Eqs. 1 and 4); the space grows as a product of factorials. Here the
optimum of the same cost is found by an exact dynamic programme over the tree
instead, and the k best alternatives by Lawler–Murty partitioning over that
programme.

Modules
-------
:mod:`graphs._match_views`
    the two graphs as visible nodes and chains; joint canonical classes (full view).
:mod:`graphs._match_programme`
    the dynamic programme, its memo and the count of partial-view embeddings.
:mod:`graphs._match_alternatives`
    the k best after the optimum (Lawler–Murty).
:mod:`graphs._match_groups`
    nodes of many children (≥ ``GROUP_MIN``, full view): the assignment class by class,
    sorted for single leaves with length-only costs, and their Lawler–Murty parts.
:mod:`graphs._match_types`
    the values the programme passes around.
:mod:`graphs._long_chains`
    long chains (> ``EXACT_CELLS`` prefix pairs, length-only costs) aligned in a band.
this module
    the public result types, :func:`match` and the pixel-scale alternation.

Model
-----
A camera sees ends and branch points, not degree-2 nodes: both graphs are read
as *visible* nodes (degree ≠ 2) joined by chains. A correspondence maps every
visible observed node to a design node and, with it, every observed chain onto
the design path between the images of its ends; design and observed segments
along a chain are then paired by :func:`graphs.cost.align_chain` (a design
inliner the camera missed, a clip or a kink that broke the skeleton).

*Full view* (the collapsed graphs are isomorphic): visible nodes map to visible
nodes of the same degree and chains to chains. Both trees are rooted at their
centres and given joint canonical classes, so only isomorphic sub-trees are
ever paired; at each node the children are assigned by
``scipy.optimize.linear_sum_assignment`` within each class (at a node of many
single leaves whose cost is |Δ length|, by sorting both sides: a star of 30,000
leaves is n log n, not n³). The number of solutions is the number of
automorphisms of the collapsed design.

*Partial view* (future work in [Topo23]_: G is a connected part of T): an
observed node may have fewer branches than its design node (an observed end may
be a design branch node whose other branches are all unseen, or a design inliner
whose onward chain is unseen: a hidden leaf at the end of a chain); an observed chain
may pass through up to ``max_hidden`` design branch nodes whose other branches
are unseen; a truncated observed leaf may end anywhere along its design
segment. Children are assigned to distinct design branches by a rectangular
assignment. Design segments on no observed chain are reported as unmatched.

*Which view* (``partial=None``): the full view where it exists, unless its best
needs a block's length error far beyond the noise model and the partial view's
best explains every block within it (:func:`_by_evidence`; the bounds are
:func:`graphs.confidence.far_beyond_noise` and :func:`graphs.confidence.explains`;
designs of up to :data:`EVIDENCE_MAX_SEGMENTS` segments, above which the full view
stands). Where the collapsed graphs differ only the partial view exists.

Both views find the exact optimum of the same cost: tests compare them with
brute-force enumeration. One exception, for chains no exact alignment could
finish: above 40,000 prefix pairs (e.g. 200 × 200 segments) with length-only
costs, a chain is aligned within a band of 16 segments with blocks of at most
8 (:mod:`graphs._long_chains`), exact whenever the optimum stays in it.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from graphs._long_chains import BANDED_WARNING, fits_band, longest_chain
from graphs._match_alternatives import k_best
from graphs._match_programme import Problem, Solution
from graphs._match_types import SegmentMatch, block_matches
from graphs._match_views import DesignView, ObservedView
from graphs.collector import collector_paused
from graphs.confidence import MAX_SEGMENTS as CONFIDENCE_MAX_SEGMENTS
from graphs.confidence import (
    NoiseModel,
    SegmentConfidence,
    doubt_unexplained,
    explains,
    far_beyond_noise,
    segment_confidence,
    verdict,
)
from graphs.cost import CostWeights, fit_scale
from graphs.observed import ObservedGraph
from graphs.recursion import ensure_recursion_limit
from graphs.topology import Topology
from graphs.uniqueness import count_automorphisms
from schemas.errors import Unmatchable

__all__ = [
    "DOUBT_RATIO",
    "Match",
    "MatchResult",
    "SegmentMatch",
    "doubtful_segments",
    "exchanged_segments",
    "match",
]

#: A match is in doubt when its margin is below this share of its cost.
DOUBT_RATIO = 0.5


@dataclass(frozen=True, slots=True)
class Match:
    """One correspondence: its assignment, cost and residual per feature."""

    assignment: tuple[SegmentMatch, ...]
    cost: float
    residuals: Mapping[str, float]
    node_map: Mapping[str, str]  # visible observed node → design node


@dataclass(frozen=True, slots=True)
class MatchResult:
    """The best correspondence, ranked alternatives and the size of the space."""

    best: Match
    alternatives: tuple[Match, ...]
    solution_count: int
    margin: float | None
    partial: bool
    unmatched_segments: tuple[str, ...]
    scale: float | None
    timings_ms: Mapping[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    #: Per design segment of the best: margin, exchanges, sure (:mod:`graphs.confidence`);
    #: empty above :data:`graphs.confidence.MAX_SEGMENTS` segments.
    confidence: tuple[SegmentConfidence, ...] = ()
    verdict: str | None = None  # "ok" | "doubtful" | "mismatch"; None without confidence


def exchanged_segments(best: Match, other: Match) -> tuple[str, ...]:
    """The design segments ``other`` assigns differently from ``best``, in ``best``'s order.

    A segment differs when its observed segment(s) or its direction differ, or when one of
    the two leaves it unmatched (a partial view); what an alternative exchanges, so a person
    can look at exactly those segments. Segments only ``other`` matches come last.

    Examples
    --------
    >>> def m(*pairs):
    ...     return Match(tuple(SegmentMatch(d, (o,), False) for d, o in pairs), 1.0, {}, {})
    >>> exchanged_segments(m(("s1", "o1"), ("s2", "o2"), ("s3", "o3")),
    ...                    m(("s1", "o2"), ("s2", "o1"), ("s3", "o3")))
    ('s1', 's2')
    """
    theirs = {m.segment: m for m in other.assignment}
    mine = {m.segment for m in best.assignment}
    differ = [m.segment for m in best.assignment if theirs.get(m.segment) != m]
    return (*differ, *(m.segment for m in other.assignment if m.segment not in mine))


def doubtful_segments(result: MatchResult, *, ratio: float = DOUBT_RATIO) -> tuple[str, ...]:
    """The design segments whose assignment is in doubt: what a person should look at.

    The match is in doubt when the first alternative costs little more than the best: its
    margin is below ``ratio`` of the best's cost (a perfect match, cost 0, is never in
    doubt). The doubtful segments are then those the first alternative exchanges
    (:func:`exchanged_segments`); otherwise none.
    """
    if not result.alternatives or result.margin is None:
        return ()
    if result.margin >= ratio * result.best.cost:
        return ()
    return exchanged_segments(result.best, result.alternatives[0])


def match(
    topology: Topology,
    graph: ObservedGraph,
    *,
    k: int = 3,
    weights: CostWeights | None = None,
    partial: bool | None = None,
    max_hidden: int = 2,
    noise: NoiseModel | None = None,
) -> MatchResult:
    """Find the best correspondence of ``graph`` to ``topology`` and k alternatives.

    Parameters
    ----------
    topology : Topology
        The designed harness tree T.
    graph : ObservedGraph
        The observed tree G (lengths in metres, or pixels: then one scale is fitted).
    k : int
        How many alternatives to rank after the best (0 for none).
    weights : CostWeights, optional
        The weights Q of the feature cost (default: Eq. 4 for lengths).
    partial : bool, optional
        ``None`` (default): a full-view match where G is isomorphic to T as seen, unless
        its best needs a length error far beyond ``noise`` on some block and the partial
        view's best explains every block within it; else a partial view. ``False``: full
        view only. ``True``: partial view.
    max_hidden : int
        Partial views: design branch nodes an observed chain may pass whose
        other branches are unseen.
    noise : NoiseModel, optional
        The observed lengths' noise and the built lengths' tolerance that decide each
        segment's ``sure`` and the ``verdict`` (:mod:`graphs.confidence`).

    Returns
    -------
    MatchResult
        The best correspondence, up to ``k`` alternatives in order of cost, the
        size of the solution space (the automorphisms of the collapsed design for
        a full view, the embeddings for a partial one), the margin to the first
        alternative, the design segments no observed segment covers and, for a
        pixel graph, the fitted scale (px per metre).

    Raises
    ------
    Unmatchable
        If no correspondence explains ``graph``.
    ValueError
        For a negative ``k`` or ``max_hidden``.

    Examples
    --------
    A relabelled, shuffled copy of the harness of [Topo23]_ with ±5 % length noise:

    >>> import random
    >>> from graphs.examples import observe, paper_harness
    >>> from graphs.topology import build_topology
    >>> design = build_topology(paper_harness())
    >>> seen = observe(design, rng=random.Random(0), noise=0.05)
    >>> result = match(design, seen.graph, k=2)
    >>> round(result.best.cost, 3), result.solution_count, result.partial
    (0.054, 8, False)
    >>> all(seen.truth[a.segment] == list(a.observed) for a in result.best.assignment)
    True
    >>> [round(m.cost, 3) for m in result.alternatives]
    [0.304, 0.604]
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    if max_hidden < 0:
        raise ValueError(f"max_hidden must be >= 0, got {max_hidden}")
    with collector_paused():  # see graphs.collector: it halves a 30,000-leaf match
        noise = (noise or NoiseModel()).with_observed(graph)  # each segment's own σ, if given
        return _match(topology, graph, k, weights or CostWeights(), partial, max_hidden, noise)


def _match(
    topology: Topology,
    graph: ObservedGraph,
    k: int,
    weights: CostWeights,
    partial: bool | None,
    max_hidden: int,
    noise: NoiseModel,
) -> MatchResult:
    """:func:`match` after its arguments are checked."""
    started = time.perf_counter()
    design = DesignView(topology)
    observed = ObservedView(graph)
    is_px = graph.units == "px"
    ensure_recursion_limit(20 * (len(topology.segments) + len(graph.segments)) + 1000)

    def partial_view() -> Problem:
        return Problem(design, observed, full=False, max_hidden=max_hidden, weights=weights)

    full = None
    if partial is not True:
        full = Problem(design, observed, full=True, max_hidden=0, weights=weights)
        if not full.feasible():
            full = None
            if partial is False:
                raise Unmatchable(
                    "the observed graph is not the design as seen (different branch structure); "
                    "allow a partial view to embed it",
                    field="graph",
                )
    problem = full or partial_view()
    found = _solve(problem, is_px)
    if full is not None and partial is None and len(topology.segments) <= EVIDENCE_MAX_SEGMENTS:
        problem, found = _by_evidence(full, found, partial_view, is_px, noise)
    if found is None:
        raise Unmatchable(
            "no correspondence embeds the observed graph in the design "
            "(more branches or ends than the design has where they are seen)",
            field="graph",
        )
    best, scale = found
    solved = time.perf_counter()
    ranked = list(k_best(problem, best, scale, k + 1))
    ranked_done = time.perf_counter()
    count = count_automorphisms(topology) if problem.full else problem.count()
    counted = time.perf_counter()

    matches = [_to_match(problem, s) for s in ranked]
    matched = {m.segment for m in matches[0].assignment}
    confidence: tuple[SegmentConfidence, ...] = ()
    judged = None
    if len(topology.segments) <= CONFIDENCE_MAX_SEGMENTS:
        confidence = segment_confidence(
            problem,
            topology,
            matches[0].assignment,
            matches[0].cost,
            scale,
            noise,
            lambda solution: _to_match(problem, solution).assignment,
        )
        confidence = doubt_unexplained(
            confidence, ranked[0].blocks, noise, weights.length, topology
        )
        judged = verdict(confidence, ranked[0].blocks, noise, weights.length)
    confident = time.perf_counter()
    return MatchResult(
        best=matches[0],
        alternatives=tuple(matches[1:]),
        solution_count=count,
        margin=(matches[1].cost - matches[0].cost) if len(matches) > 1 else None,
        partial=not problem.full,
        unmatched_segments=tuple(s.id for s in topology.segments if s.id not in matched),
        scale=scale if is_px else None,
        warnings=_alignment_warnings(topology, graph),
        timings_ms={
            "match": 1e3 * (solved - started),
            "alternatives": 1e3 * (ranked_done - solved),
            "count": 1e3 * (counted - ranked_done),
            "confidence": 1e3 * (confident - counted),
        },
        confidence=confidence,
        verdict=judged,
    )


def _to_match(problem: Problem, solution: Solution) -> Match:
    """A solution of the programme as a public :class:`Match` (assignment in design order)."""
    assignment: dict[str, SegmentMatch] = {}
    residuals = dict.fromkeys(_compared_features(problem), 0.0)
    for block in solution.blocks:
        for feature in residuals:
            residuals[feature] += getattr(block, feature)
        for item in block_matches(block):
            assignment[item.segment] = item
    order = [s.id for s in problem.design.topology.segments if s.id in assignment]
    return Match(
        assignment=tuple(assignment[s] for s in order),
        cost=solution.cost,
        residuals=residuals,
        node_map=dict(solution.node_map),
    )


def _compared_features(problem: Problem) -> tuple[str, ...]:
    """The features the cost compared: length, and diameter / colour where both sides know one.

    A feature neither graph states costs nothing; reporting its residual as 0.0 would read
    as a perfect fit.
    """
    design = problem.design.topology.segments
    observed = problem.observed.graph.segments
    features = ["length"]
    if any(s.diameter is not None for s in design) and any(
        e.diameter is not None for e in observed
    ):
        features.append("diameter")
    if any(s.color for s in design) and any(e.color for e in observed):
        features.append("color")
    return tuple(features)


#: Designs above this many segments keep the full view whenever it exists: the partial view
#: the evidence rule would solve costs far more than the full one on large designs (1,000
#: segments at 5 % noise: 12.8 s against 0.04 s), and their segments get no confidence either
#: (:data:`graphs.confidence.MAX_SEGMENTS`, the same bound).
EVIDENCE_MAX_SEGMENTS = CONFIDENCE_MAX_SEGMENTS


def _solve(
    problem: Problem, is_px: bool, start: float | None = None
) -> tuple[Solution, float] | None:
    """The best correspondence of one view and its scale (1 for metric graphs), or ``None``.

    ``start``: the scale a pixel graph's alternation starts from (default: the view's own
    initial guess, :meth:`graphs._match_programme.Problem.initial_scale`).
    """
    scale = (start or problem.initial_scale()) if is_px else 1.0
    best = problem.solve(scale=scale)
    if best is None:
        return None
    if is_px:
        best, scale = _fit_scale(problem, best, scale)
    return best, scale


def _by_evidence(
    full: Problem,
    found: tuple[Solution, float] | None,
    partial_view: Callable[[], Problem],
    is_px: bool,
    noise: NoiseModel,
) -> tuple[Problem, tuple[Solution, float] | None]:
    """The view ``partial=None`` reports: the full one, unless the evidence says partial.

    The full view's best stands unless it needs a block's length error far beyond the noise
    model (:func:`graphs.confidence.far_beyond_noise`) and the partial view's best explains
    every block within it (:func:`graphs.confidence.explains`): then the observation is more
    likely a part of the harness than all of it with a length it does not have (a hidden leaf
    at the end of a chain, merged into its neighbour). The partial view is solved only then,
    so a full view within the noise model costs nothing more. Without a full solution the
    partial view is the only candidate.
    """
    weight = full.weights.length
    if found is not None and not far_beyond_noise(found[0].blocks, noise, weight, scale=found[1]):
        return full, found
    try:
        problem = partial_view()
        # a pixel graph's partial view starts from the full view's scale: fitted over every
        # block, most of them right, it is nearer than the ratio of the median lengths
        other = _solve(problem, is_px, None if found is None else found[1])
    except Unmatchable:  # e.g. every end truncated: nothing anchors a partial view
        return full, found
    if other is None:
        return full, found
    if found is None or explains(other[0].blocks, noise, weight, scale=other[1]):
        return problem, other
    return full, found


def _fit_scale(problem: Problem, best: Solution, scale: float) -> tuple[Solution, float]:
    """Alternate assignment and a weighted-median scale until the assignment is stable."""
    seen = {best.node_map}
    for _ in range(20):
        new_scale = fit_scale(best.blocks, scale=scale)
        if math.isclose(new_scale, scale, rel_tol=1e-12):
            break
        scale = new_scale
        again = problem.solve(scale=scale)
        if again is None:
            break
        best = again
        if again.node_map in seen:
            break
        seen.add(again.node_map)
    return best, scale


def _alignment_warnings(topology: Topology, graph: ObservedGraph) -> tuple[str, ...]:
    """Say so where a chain pair may have been aligned in the band, not proven optimal."""
    m = longest_chain((s.parent, s.child) for s in topology.segments)
    n = longest_chain((e.a, e.b) for e in graph.segments)
    return (BANDED_WARNING,) if fits_band(m, n) else ()
