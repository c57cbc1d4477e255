"""How sure the matcher is of each design segment: exact min-marginals of the tree programme.

For each design segment s, the best correspondence that assigns s differently from the best
one (another observed segment, or the other direction) is found exactly, by solving the
dynamic programme again with that one pairing forbidden
(:meth:`graphs._match_programme.Problem.solve_forbidding`) — not sampled, and not limited to
the k ranked alternatives. Its extra cost is s's ``margin``; the segments it assigns
differently too are those s would be ``exchanges_with``. Where s is not sure, the next
alternatives that assign s otherwise still (its images so far forbidden too) add their
exchanges while they stay within their bound, up to :data:`MAX_ALTERNATIVES`: a camera that
cannot tell s from two partners names both.

A segment is ``sure`` when no such correspondence exists, or when its extra cost is more than
the noise model can explain. An exchange X (s and the segments it exchanges with) changes the
length cost of each block in X; an error δ on an observed length and a deviation ε of the
built length from the design can move each of those terms by at most |δ| + |ε| in the best
and in the alternative alike, so the margin can be made up by noise only if

    margin ≤ w · Σ_{i ∈ X} (k · σ_best(i) + k · σ_alt(i) + 2 · t_i)

(σ_c(i): the standard deviation of the length of design segment i's observed image in
correspondence c — √Σσ_o² over its observed segments o, each σ_o the segment's own
``length_std`` where the observed graph gives one, else the global σ; an image the alternative
does not have counts as the best's; t_i: the manufacturing tolerance of i, its design's
``length_tolerance`` where the design states one, else τ · L_i with τ relative and L_i its
design length; w: the length weight; k = 2). With one global σ this is
2 · w · Σ (k · σ + t_i). Above it, s is sure.

A whole match is ``ok`` (every segment sure, every block's length error within
3 · (σ_block + Σ t_i), σ_block = √Σσ_o² over the block's observed segments), ``doubtful``
(some segment not sure) or ``mismatch`` (some block's length error beyond that: the harness
seen is not the design, e.g. a branch built at a wrong length). The segments of a block beyond
that bound are never sure, whatever their margin (:func:`doubt_unexplained`): their image does
not fit them, so which segment it is cannot be vouched for; nor are the segments that meet such
a block at a node, which name its segments among their exchanges.

The same bounds choose the view (:func:`graphs.optimal.match` with ``partial=None``): a block's
length error is *far* beyond the noise model above :data:`FAR_BEYOND` · (k · σ_block + Σ t_i),
three times what noise may move it by in the rule for ``sure`` (:func:`far_beyond_noise`); a
correspondence *explains* the observation when no block is beyond 3 · (σ_block + Σ t_i), the
bound of ``mismatch`` (:func:`explains`). A full view with a block far beyond the noise model
gives way to a partial view that explains the observation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace

from graphs._match_programme import Problem, Solution
from graphs._match_types import SegmentMatch
from graphs.cost import Block
from graphs.observed import ObservedGraph
from graphs.topology import Segment, Topology

__all__ = [
    "FAR_BEYOND",
    "NoiseModel",
    "SegmentConfidence",
    "doubt_unexplained",
    "explains",
    "far_beyond_noise",
    "segment_confidence",
    "segments_at",
    "unexplained",
    "verdict",
]

#: Most alternatives within the noise bound looked at for one segment's ``exchanges_with``.
MAX_ALTERNATIVES = 8

#: A block's length error is far beyond the noise model above this many times k · σ + Σ t
#: (module docstring): a full view needing it gives way to a partial view that explains all.
FAR_BEYOND = 3.0

#: Designs above this many segments get no per-segment confidence: it costs one partial solve
#: per segment (a 40-segment design about 50 ms, a 183-segment one 0.6 s on 2 cores).
MAX_SEGMENTS = 64


@dataclass(frozen=True, slots=True)
class NoiseModel:
    """What a length measurement and a built harness may deviate by.

    ``length_sigma_m``: standard deviation of an observed length where the observed graph
    gives none (the stereo chain's measured mean error on synthetic samples is 1.3 mm,
    σ ≈ 1.6 mm for a half-normal; 2 mm by default). ``length_tolerance_rel``: the
    manufacturing tolerance of a segment's length, relative (``LOOM_LENGTH_TOLERANCE_REL``,
    1 % by default), where the design gives no ``length_tolerance``. ``k``: how many σ count
    as noise. ``observed_sigma``: observed segment id → its own σ, in the graph's matcher
    units (metres; pixels for a ``px`` graph, ``observed_px``), from its ``length_std``
    (:meth:`with_observed`).
    """

    length_sigma_m: float = 0.002
    length_tolerance_rel: float = 0.01
    k: float = 2.0
    observed_sigma: Mapping[str, float] = field(default_factory=dict)
    observed_px: bool = False

    def with_observed(self, graph: ObservedGraph) -> NoiseModel:
        """This model with the observed graph's own ``length_std`` per segment.

        :func:`graphs.optimal.match` applies it to the graph it matches, so a graph whose
        segments carry ``length_std`` (perception's error model) is judged by it.

        Parameters
        ----------
        graph : ObservedGraph
            The graph to be matched; segments without ``length_std`` keep the global σ.

        Returns
        -------
        NoiseModel
            A copy whose ``observed_sigma`` holds each given σ in matcher units (metres; pixels
            for a ``px`` graph, divided by the fitted scale when used).

        Examples
        --------
        >>> from graphs.observed import build_observed
        >>> from schemas.graph import ObservedGraphSpec
        >>> spec = ObservedGraphSpec.model_validate({"units": "mm",
        ...     "nodes": [{"id": "a"}, {"id": "b"}],
        ...     "segments": [{"id": "e", "from": "a", "to": "b", "length": 300,
        ...                   "length_std": 1.5}]})
        >>> NoiseModel().with_observed(build_observed(spec)).observed_sigma
        {'e': 0.0015}
        """
        given = {e.id: e.length_std for e in graph.segments if e.length_std is not None}
        return replace(self, observed_sigma=given, observed_px=graph.units == "px")

    def tolerance(self, segment: Segment) -> float:
        """How far ``segment``'s built length may lie from its design length, metres."""
        if segment.length_tolerance is not None:
            return segment.length_tolerance
        return self.length_tolerance_rel * (segment.length or 0.0)

    def sigma(self, observed: Iterable[str], scale: float | None = 1.0) -> float:
        """The standard deviation (m) of the summed length of these observed segments.

        ``scale``: px per metre for a ``px`` graph; ``None`` where it is not known (then a
        pixel graph's own σ cannot be converted and the global σ stands in).
        """
        total = 0.0
        for o in observed:
            own = self.observed_sigma.get(o)
            if own is not None and self.observed_px:
                own = None if scale is None else own / scale
            total += (self.length_sigma_m if own is None else own) ** 2
        return math.sqrt(total)


@dataclass(frozen=True, slots=True)
class SegmentConfidence:
    """How sure the best correspondence is of one design segment."""

    segment: str
    margin: float | None  # extra cost of the best correspondence assigning it otherwise
    exchanges_with: tuple[str, ...]  # what that correspondence assigns otherwise too
    sure: bool


def segment_confidence(
    problem: Problem,
    topology: Topology,
    best: Sequence[SegmentMatch],
    best_cost: float,
    scale: float,
    noise: NoiseModel,
    assignment_of: Callable[[Solution], Sequence[SegmentMatch]],
) -> tuple[SegmentConfidence, ...]:
    """Each matched design segment's margin, exchanges and ``sure`` (module docstring)."""
    tolerance = {s.id: noise.tolerance(s) for s in topology.segments}
    weight = problem.weights.length
    base = {m.segment: m for m in best}
    sigma_best = {s: noise.k * noise.sigma(m.observed, scale) for s, m in base.items()}

    def bound(changed: Sequence[str], theirs: Mapping[str, SegmentMatch]) -> float:
        # ``changed`` includes the segment itself; an image one correspondence lacks counts
        # as the other's (module docstring)
        total = 0.0
        for s in changed:
            alt = theirs.get(s)
            moved = None if alt is None else noise.k * noise.sigma(alt.observed, scale)
            own = sigma_best.get(s, moved)
            assert own is not None  # s is in the best or in the alternative
            total += own + (own if moved is None else moved) + 2.0 * tolerance.get(s, 0.0)
        return weight * total

    def changed_by(solution: Solution) -> tuple[dict[str, SegmentMatch], list[str]]:
        # what the alternative assigns otherwise, and what it sees that the best left unseen
        theirs = {m.segment: m for m in assignment_of(solution)}
        changed = [s for s, m in base.items() if theirs.get(s) != m]
        return theirs, changed + [s for s in theirs if s not in base]

    out = []
    for item in best:
        forbidden = frozenset({item})
        other = problem.solve_forbidding(forbidden, scale=scale)
        if other is None:
            out.append(SegmentConfidence(item.segment, None, (), True))
            continue
        margin = max(0.0, other.cost - best_cost)
        theirs, changed = changed_by(other)
        exchanged = [s for s in changed if s != item.segment]
        if margin > bound(changed, theirs):
            out.append(SegmentConfidence(item.segment, margin, tuple(exchanged), True))
            continue
        # Not sure: every further alternative within its bound names more possible partners
        # (in cost order, until one is beyond its bound).
        for _ in range(MAX_ALTERNATIVES - 1):
            if item.segment not in theirs:
                break  # it leaves the segment unseen: there is no image left to forbid
            forbidden |= {theirs[item.segment]}
            other = problem.solve_forbidding(forbidden, scale=scale)
            if other is None:
                break
            theirs, changed = changed_by(other)
            if other.cost - best_cost > bound(changed, theirs):
                break
            exchanged += [s for s in changed if s != item.segment and s not in exchanged]
        out.append(SegmentConfidence(item.segment, margin, tuple(exchanged), False))
    return tuple(out)


def verdict(
    confidence: Sequence[SegmentConfidence],
    blocks: Sequence[Block],
    noise: NoiseModel,
    weight: float,
    *,
    scale: float | None = None,
) -> str:
    """``ok``, ``doubtful`` or ``mismatch`` for a whole match (module docstring).

    ``scale``: px per metre for a ``px`` graph (its own σ are in pixels); ``None`` (default)
    where it is not known, and then the global σ stands in for a pixel graph's own σ (a metric
    graph's own σ are used either way).
    """
    if not explains(blocks, noise, weight, scale=scale):
        return "mismatch"
    return "ok" if all(c.sure for c in confidence) else "doubtful"


def explains(
    blocks: Iterable[Block], noise: NoiseModel, weight: float, *, scale: float | None = None
) -> bool:
    """Whether every block's length error is within 3 · (σ_block + Σ t_i) (module docstring).

    The bound of a ``mismatch`` verdict; blocks with a design length of ``null`` are not
    judged. ``scale`` as in :func:`verdict`.
    """
    return not unexplained(blocks, noise, weight, scale=scale)


def unexplained(
    blocks: Iterable[Block], noise: NoiseModel, weight: float, *, scale: float | None = None
) -> tuple[str, ...]:
    """The design segments of the blocks whose length error is beyond 3 · (σ_block + Σ t_i).

    Blocks with a design length of ``null`` are not judged. ``scale`` as in :func:`verdict`.
    """
    return tuple(
        s.id
        for block, sigma, tolerance in _judged(blocks, noise, scale)
        if block.length > weight * 3.0 * (sigma + tolerance)  # block.length: weighted error
        for s in block.design
    )


def doubt_unexplained(
    confidence: Sequence[SegmentConfidence],
    blocks: Iterable[Block],
    noise: NoiseModel,
    weight: float,
    topology: Topology,
    *,
    scale: float | None = None,
) -> tuple[SegmentConfidence, ...]:
    """``confidence`` with every segment of an :func:`unexplained` block, and its neighbours,
    made not sure.

    Why: ``sure`` says "this is that segment"; a segment whose own image is longer or shorter
    than noise and tolerance allow is either built wrong or seen as something else (two
    cables paired wrongly at a crossing, a hidden leaf merged into it), and the margin of a
    correspondence that does not fit there does not tell which. One that was sure by its
    margin names no exchanges (every alternative is beyond the noise); one already not sure
    keeps its own. A design segment that meets such a block at a node (a *neighbour*) is not
    vouched for either: where perception joined or split the harness wrongly at that node, the
    stretch the block's image has too much or too little of is the neighbour's, and a
    neighbour's image may fit it by chance. It names the block's segments it meets (after its
    own exchanges where it was not sure already). A neighbour the match leaves unseen is named
    by the block's segments it meets: the stretch their image has too much may be it.
    """
    doubted = set(unexplained(blocks, noise, weight, scale=scale))
    suspects: dict[str, set[str]] = {}  # a neighbour -> the doubted segments it meets
    for seg_id in doubted:
        segment = topology.segment(seg_id)
        for node in (segment.parent, segment.child):
            for other in segments_at(topology, node):
                if other not in doubted:
                    suspects.setdefault(other, set()).add(seg_id)

    seen = {c.segment for c in confidence}
    unseen = {x for x in suspects if x not in seen}  # a hidden neighbour may be the misfit

    def doubt(c: SegmentConfidence) -> SegmentConfidence:
        if c.segment in doubted:
            # sure by its margin: no alternative is within the noise, its image just does
            # not fit it; it names the neighbours the match leaves unseen
            own = () if c.sure else c.exchanges_with
            hidden = sorted(x for x in unseen if c.segment in suspects[x] and x not in own)
            return replace(c, sure=False, exchanges_with=own + tuple(hidden))
        met = suspects.get(c.segment)
        if not met:
            return c
        # one sure by its margin had no alternative within the noise: it names the block
        own = () if c.sure else c.exchanges_with
        named = own + tuple(s for s in sorted(met) if s not in own)
        return replace(c, sure=False, exchanges_with=named)

    return tuple(doubt(c) for c in confidence)


def segments_at(topology: Topology, node: str) -> tuple[str, ...]:
    """The design segments that meet at ``node`` (its parent's, then its children's)."""
    parent = topology.parent_segment.get(node)
    return ((parent,) if parent is not None else ()) + tuple(topology.children.get(node, ()))


def far_beyond_noise(
    blocks: Iterable[Block],
    noise: NoiseModel,
    weight: float,
    *,
    scale: float | None = None,
    factor: float = FAR_BEYOND,
) -> bool:
    """Whether some block's length error is above ``factor`` · (k · σ_block + Σ t_i).

    k · σ_block + Σ t_i is what noise may move one block's length error by in the rule for
    ``sure`` (module docstring); a block ``factor`` times beyond it (default
    :data:`FAR_BEYOND`) is not noise: the correspondence needs a length the harness does not
    have, e.g. a hidden leaf merged into its neighbour. ``scale`` as in :func:`verdict`.

    Examples
    --------
    >>> from graphs.cost import Block
    >>> from graphs.observed import ObservedEdge
    >>> from graphs.topology import Segment
    >>> d = [Segment("s2", "a", "b", 0.2), Segment("s3", "b", "c", 0.1)]
    >>> o = [ObservedEdge("e1", "x", "y", 0.2)]
    >>> merged = Block(tuple(d), tuple(o), (True, True), (True,), False, 0.1, 0.0, 0.0)
    >>> far_beyond_noise([merged], NoiseModel(), 1.0)  # 0.1 m > 3 · (2 · 2 mm + 3 mm)
    True
    >>> far_beyond_noise([merged], NoiseModel(), 1.0, factor=20.0)  # not above 0.14 m
    False
    """
    return any(
        block.length > weight * factor * (noise.k * sigma + tolerance)
        for block, sigma, tolerance in _judged(blocks, noise, scale)
    )


def _judged(
    blocks: Iterable[Block], noise: NoiseModel, scale: float | None
) -> Iterator[tuple[Block, float, float]]:
    """Each block with a design length, with σ_block and Σ t_i (a ``null`` length is not
    judged)."""
    for block in blocks:
        if any(s.length is None for s in block.design):
            continue
        sigma = noise.sigma([o.id for o in block.observed], scale)
        yield block, sigma, sum(noise.tolerance(s) for s in block.design)
