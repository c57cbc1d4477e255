"""The best correspondence between a design T and an observed graph G, without enumeration.

The paper ([Topo23]_, Algorithms 1–2) enumerates every correspondence and
scores each; the space grows as a product of factorials. Here the optimum is
found by an exact dynamic programme over the tree instead, and the k best
alternatives by Lawler–Murty partitioning over that programme.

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
``scipy.optimize.linear_sum_assignment`` within each class. The number of
solutions is the number of automorphisms of the collapsed design.

*Partial view* (the paper's future work: G is a connected part of T): an
observed node may have fewer branches than its design node (an observed end may
be a design branch node whose other branches are all unseen); an observed chain
may pass through up to ``max_hidden`` design branch nodes whose other branches
are unseen; a truncated observed leaf may end anywhere along its design
segment. Children are assigned to distinct design branches by a rectangular
assignment. Design segments on no observed chain are reported as unmatched.

Both views find the exact optimum of the same cost: tests compare them with
brute-force enumeration.
"""

from __future__ import annotations

import heapq
import math
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from graphs.cost import Block, CostWeights, align_chain, fit_scale
from graphs.observed import ObservedEdge, ObservedGraph
from graphs.recursion import ensure_recursion_limit
from graphs.structure import tree_centre
from graphs.topology import Segment, Topology
from graphs.uniqueness import count_automorphisms
from schemas.errors import Unmatchable

__all__ = ["Match", "MatchResult", "SegmentMatch", "match"]

_BIG = 1e18  # a forbidden pairing in an assignment matrix


@dataclass(frozen=True, slots=True)
class SegmentMatch:
    """Design segment → observed segment(s).

    ``observed`` has one id, or several (in order from the design segment's
    ``from`` end) where several observed segments make up this design segment.
    ``reversed``: the design segment's ``from`` maps to the observed segment's
    ``to`` (always false for a list, which is already ordered from ``from``).
    """

    segment: str
    observed: tuple[str, ...]
    reversed: bool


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


def match(
    topology: Topology,
    graph: ObservedGraph,
    *,
    k: int = 3,
    weights: CostWeights | None = None,
    partial: bool | None = None,
    max_hidden: int = 2,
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
        ``None`` (default): a full-view match where G is isomorphic to T as seen,
        else a partial view. ``False``: full view only. ``True``: partial view.
    max_hidden : int
        Partial views: design branch nodes an observed chain may pass whose
        other branches are unseen.

    Raises
    ------
    Unmatchable
        If no correspondence explains ``graph``.
    ValueError
        For a negative ``k`` or ``max_hidden``.
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    if max_hidden < 0:
        raise ValueError(f"max_hidden must be >= 0, got {max_hidden}")
    weights = weights or CostWeights()
    started = time.perf_counter()
    design = _DesignView(topology)
    observed = _ObservedView(graph)

    full = None
    if partial is not True:
        full = _Problem(design, observed, full=True, max_hidden=0, weights=weights)
        if not full.feasible():
            full = None
            if partial is False:
                raise Unmatchable(
                    "the observed graph is not the design as seen (different branch structure); "
                    "allow a partial view to embed it",
                    field="graph",
                )
    problem = full or _Problem(design, observed, full=False, max_hidden=max_hidden, weights=weights)
    is_px = graph.units == "px"
    scale = problem.initial_scale() if is_px else 1.0

    ensure_recursion_limit(20 * (len(topology.segments) + len(graph.segments)) + 1000)
    best = problem.solve(scale=scale)
    if best is None:
        raise Unmatchable(
            "no correspondence embeds the observed graph in the design "
            "(more branches or ends than the design has where they are seen)",
            field="graph",
        )
    if is_px:
        best, scale = _fit_scale(problem, best, scale)
    solved = time.perf_counter()
    ranked = list(_k_best(problem, best, scale, k + 1))
    ranked_done = time.perf_counter()
    count = count_automorphisms(topology) if problem.full else problem.count()
    counted = time.perf_counter()

    matches = [problem.to_match(s) for s in ranked]
    matched = {m.segment for m in matches[0].assignment}
    return MatchResult(
        best=matches[0],
        alternatives=tuple(matches[1:]),
        solution_count=count,
        margin=(matches[1].cost - matches[0].cost) if len(matches) > 1 else None,
        partial=not problem.full,
        unmatched_segments=tuple(s.id for s in topology.segments if s.id not in matched),
        scale=scale if is_px else None,
        timings_ms={
            "match": 1e3 * (solved - started),
            "alternatives": 1e3 * (ranked_done - solved),
            "count": 1e3 * (counted - ranked_done),
        },
    )


# --------------------------------------------------------------------------- #
# The two graphs as visible nodes and chains


class _DesignView:
    """Undirected design tree: node → [(segment, neighbour)], plus chain steps."""

    def __init__(self, topology: Topology) -> None:
        self.topology = topology
        self.adjacency: dict[str, list[tuple[Segment, str]]] = defaultdict(list)
        for s in topology.segments:
            self.adjacency[s.parent].append((s, s.child))
            self.adjacency[s.child].append((s, s.parent))
        self.visible = [n for n in topology.nodes if len(self.adjacency[n]) != 2]
        # Euler intervals of the rooted design, to test "t* lies beyond (t, via)".
        self.tin: dict[str, int] = {}
        self.tout: dict[str, int] = {}
        self._euler(topology.root)

    def degree(self, node: str) -> int:
        return len(self.adjacency[node])

    def _euler(self, root: str) -> None:
        clock = 0
        stack: list[tuple[str, str | None, bool]] = [(root, None, False)]
        while stack:
            node, parent, done = stack.pop()
            if done:
                self.tout[node] = clock
                continue
            self.tin[node] = clock
            clock += 1
            stack.append((node, parent, True))
            for _, other in self.adjacency[node]:
                if other != parent:
                    stack.append((other, node, False))

    def beyond(self, node: str, via: Segment | None, target: str) -> bool:
        """Is ``target`` in the part of T reached from ``node`` away from ``via``?"""
        if via is None:
            return True
        other = via.parent if via.child == node else via.child
        inside = self._in_subtree
        if self.topology.parent_segment.get(node) == via.id:  # came down from the parent
            return inside(target, node)
        return not inside(target, other)

    def _in_subtree(self, target: str, top: str) -> bool:
        return self.tin[top] <= self.tin[target] < self.tout[top] or target == top

    def paths(
        self, start: str, first: Segment, max_hidden: int
    ) -> Iterator[tuple[list[tuple[Segment, bool]], str, int]]:
        """Design paths from ``start`` beginning with ``first``: (path, end node, hidden).

        Each element is (segment, written forward along the walk). The walk goes
        on through inliners always, and through a branch node into each of its
        other branches while fewer than ``max_hidden`` branch nodes were passed.
        """
        stack = [([(first, first.design_from == start)], first, start, 0)]
        while stack:
            path, seg, came_from, hidden = stack.pop()
            node = seg.child if seg.parent == came_from else seg.parent
            yield path, node, hidden
            onward = [(s, o) for s, o in self.adjacency[node] if s.id != seg.id]
            if not onward:
                continue
            if len(onward) == 1:
                s, _ = onward[0]
                stack.append(([*path, (s, s.design_from == node)], s, node, hidden))
            elif hidden < max_hidden:
                for s, _ in onward:
                    stack.append(([*path, (s, s.design_from == node)], s, node, hidden + 1))


class _ObservedView:
    """Observed graph as visible nodes joined by chains of observed segments."""

    def __init__(self, graph: ObservedGraph) -> None:
        self.graph = graph
        self.visible = [n for n in graph.nodes if graph.degree(n) != 2]
        if not self.visible:  # cannot happen for a tree, kept as a guard
            raise Unmatchable("the observed graph has no ends", field="graph")
        # node -> [(chain as (edge, forward) from node, far visible node)]
        self.chains: dict[str, list[tuple[list[tuple[ObservedEdge, bool]], str]]] = {}
        for start in self.visible:
            out = []
            for eid in graph.incident[start]:
                chain, node, edge = [], start, graph.edge(eid)
                while True:
                    chain.append((edge, edge.a == node))
                    node = edge.other(node)
                    if graph.degree(node) != 2:
                        break
                    a, b = graph.incident[node]
                    edge = graph.edge(b if a == edge.id else a)
                out.append((chain, node))
            self.chains[start] = out

    def truncated_leaf(self, node: str, chain: list[tuple[ObservedEdge, bool]]) -> bool:
        """The chain ends at ``node``, an observed leaf whose segment leaves the view."""
        return self.graph.degree(node) == 1 and chain[-1][0].truncated


# --------------------------------------------------------------------------- #
# The dynamic programme


_Key = tuple[str, str, str | None]  # (observed node, design node, arriving design segment)
_Entry = tuple[float, tuple["_ChildChoice", ...]]


@dataclass(frozen=True, slots=True)
class _ChildChoice:
    chain: list[tuple[ObservedEdge, bool]]
    far: str  # observed node
    target: str  # design node
    via: Segment  # last design segment of the path
    branch: str  # first design segment of the path: the branch taken at the parent
    blocks: tuple[Block, ...]


@dataclass(frozen=True, slots=True)
class _Solution:
    """A correspondence as the state of every visible observed node."""

    cost: float
    states: Mapping[str, _Key]  # observed node -> its key
    choices: Mapping[str, tuple[_ChildChoice, ...]]  # observed node -> its children's choices

    @property
    def node_map(self) -> tuple[tuple[str, str], ...]:
        return tuple((g, key[1]) for g, key in self.states.items())

    @property
    def blocks(self) -> tuple[Block, ...]:
        return tuple(b for cs in self.choices.values() for c in cs for b in c.blocks)


class _Problem:
    """One matching problem: the two graphs, the view and the weights.

    ``entry`` is the dynamic programme, memoised per scale; ``partitions``
    produces the Lawler–Murty children of a solution from that memo.
    """

    def __init__(
        self,
        design: _DesignView,
        observed: _ObservedView,
        *,
        full: bool,
        max_hidden: int,
        weights: CostWeights,
    ) -> None:
        self.design = design
        self.observed = observed
        self.full = full
        self.max_hidden = max_hidden
        self.weights = weights
        self.root = self._observed_root()
        self.parent: dict[str, str | None] = self._observed_parents()
        if full:
            self.classes = _JointClasses(design, observed, self.root)
        self._memo: dict[_Key, _Entry] = {}
        self._memo_scale: float | None = None

    # -- set-up -------------------------------------------------------------- #
    def _observed_root(self) -> str:
        """The observed centre (full view) or a well-anchored visible node."""
        obs = self.observed
        if self.full:
            return _centre_of(obs)[0]
        branches = [n for n in obs.visible if obs.graph.degree(n) >= 3]
        if branches:
            return max(branches, key=lambda n: (obs.graph.degree(n), n))
        leaves = [
            n for n in obs.visible if not any(obs.truncated_leaf(n, c) for c, _ in obs.chains[n])
        ]
        if not leaves:
            raise Unmatchable(
                "every end of the observed graph is truncated: nothing anchors it to the design",
                field="graph",
            )
        return min(leaves)

    def _observed_parents(self) -> dict[str, str | None]:
        parent: dict[str, str | None] = {self.root: None}
        order = [self.root]
        for node in order:
            for _, far in self.observed.chains[node]:
                if far not in parent:
                    parent[far] = node
                    order.append(far)
        self.order = order
        return parent

    def children(self, g: str) -> list[tuple[list[tuple[ObservedEdge, bool]], str]]:
        parent = self.parent[g]
        out = [(c, far) for c, far in self.observed.chains[g] if far != parent]
        if parent is not None and len(out) == len(self.observed.chains[g]):
            # Two chains between g and its parent cannot happen in a tree.
            raise AssertionError("observed chains are inconsistent")
        return out

    def root_candidates(self) -> list[str]:
        g = self.root
        if self.full:
            return [t for t in self.classes.design_roots if self.classes.same(g, t, None)]
        deg = self.observed.graph.degree(g)
        if deg == 1:
            return [t for t in self.design.topology.nodes if self.design.degree(t) != 2]
        return [t for t in self.design.topology.nodes if self.design.degree(t) >= deg]

    def feasible(self) -> bool:
        return bool(self.root_candidates())

    def initial_scale(self) -> float:
        """px per metre to start the alternation from (see :func:`_fit_scale`)."""
        observed = [e.length for e in self.observed.graph.segments]
        design = [s.length for s in self.design.topology.segments if s.length is not None]
        if not design:
            raise Unmatchable("a pixel graph needs design lengths to fit a scale", field="graph")
        if self.full:
            return sum(observed) / sum(design)
        return float(np.median(observed) / np.median(design))

    # -- solving ------------------------------------------------------------- #
    def entry(self, g: str, t: str, via: Segment | None, scale: float) -> _Entry:
        """Min cost of g's observed sub-tree with g ↦ t, arriving at t through ``via``."""
        if self._memo_scale != scale:
            self._memo, self._memo_scale = {}, scale
        key = (g, t, None if via is None else via.id)
        hit = self._memo.get(key)
        if hit is None:
            hit = self._embed(g, t, via, scale)
            self._memo[key] = hit
        return hit

    def solve(self, *, scale: float) -> _Solution | None:
        """The best correspondence at this scale."""
        return self._best_root(scale, exclude=frozenset())

    def _best_root(self, scale: float, *, exclude: frozenset[str]) -> _Solution | None:
        best: tuple[float, str] | None = None
        for t in self.root_candidates():
            if t in exclude:
                continue
            cost, _ = self.entry(self.root, t, None, scale)
            if cost < _BIG and (best is None or cost < best[0]):
                best = (cost, t)
        if best is None:
            return None
        states: dict[str, _Key] = {}
        choices: dict[str, tuple[_ChildChoice, ...]] = {}
        self._unfold((self.root, best[1], None), scale, states, choices)
        return _Solution(best[0], self._ordered(states), choices)

    def _ordered(self, states: Mapping[str, _Key]) -> dict[str, _Key]:
        return {g: states[g] for g in self.order if g in states}

    def _unfold(
        self,
        key: _Key,
        scale: float,
        states: dict[str, _Key],
        choices: dict[str, tuple[_ChildChoice, ...]],
    ) -> None:
        """Write the optimal states below ``key`` (from the memo) into the dicts."""
        stack = [key]
        while stack:
            g, t, via_id = stack.pop()
            states[g] = (g, t, via_id)
            via = None if via_id is None else self.design.topology.segment(via_id)
            _, picked = self.entry(g, t, via, scale)
            choices[g] = picked
            stack.extend((c.far, c.target, c.via.id) for c in picked)

    def _embed(self, g: str, t: str, via: Segment | None, scale: float) -> _Entry:
        kids = self.children(g)
        if not kids:
            return 0.0, ()
        branches = self._branches(t, via)
        if len(kids) > len(branches) or (self.full and len(kids) != len(branches)):
            return _BIG, ()
        options = [
            [self._best_path(chain, far, t, b, scale) for b in branches] for chain, far in kids
        ]
        return _assign(options)

    def _branches(self, t: str, via: Segment | None) -> list[Segment]:
        return [s for s, _ in self.design.adjacency[t] if via is None or s.id != via.id]

    def _best_path(
        self,
        chain: list[tuple[ObservedEdge, bool]],
        far: str,
        t: str,
        first: Segment,
        scale: float,
        exclude: frozenset[str] = frozenset(),
    ) -> tuple[float, _ChildChoice | None]:
        """Cheapest image of one observed chain entering design branch ``first`` at t."""
        obs = self.observed
        truncated = obs.truncated_leaf(far, chain)
        far_degree = obs.graph.degree(far)
        best: tuple[float, _ChildChoice | None] = (_BIG, None)
        for path, y, _ in self.design.paths(t, first, 0 if self.full else self.max_hidden):
            if y in exclude:
                continue
            y_degree = self.design.degree(y)
            if self.full:
                if y_degree == 2 or not self.classes.same(far, y, path[-1][0]):
                    continue
            elif truncated:
                pass
            elif far_degree == 1:
                if y_degree == 2:  # an end seen at a leaf, or at a branch whose rest is unseen
                    continue
            elif y_degree < far_degree:
                continue
            sub, _ = self.entry(far, y, path[-1][0], scale)
            if sub >= best[0]:
                continue
            cost, blocks = align_chain(
                path, chain, truncated_end=truncated, scale=scale, weights=self.weights
            )
            total = cost + sub
            if total < best[0]:
                best = (total, _ChildChoice(chain, far, y, path[-1][0], first.id, blocks))
        return best

    # -- k best ------------------------------------------------------------- #
    def partitions(
        self, solution: _Solution, start: int, inherited: frozenset[str], scale: float
    ) -> Iterator[tuple[float, Callable[[], _Solution], int, frozenset[str]]]:
        """Lawler–Murty children of ``solution``: the best of each part, exactly.

        ``solution`` is the best correspondence with the observed nodes before
        position ``start`` (in BFS order) forced to their images and the node at
        ``start`` kept off ``inherited``. Part m forces positions < m as in
        ``solution`` and keeps node m off its image there. With every ancestor of
        node m forced, only its parent's assignment of children changes: earlier
        siblings keep their images, node m and later siblings are re-assigned,
        and everything after m in BFS order is free, hence optimal.

        Yields ``(cost, build, m, banned)``; ``build()`` makes the solution, so
        only the parts that are popped from the queue are ever materialised.
        """
        position = {g: i for i, g in enumerate(self.order)}
        for m in range(start, len(self.order)):
            g = self.order[m]
            if g not in solution.states:
                continue
            banned = frozenset({solution.states[g][1]}) | (inherited if m == start else frozenset())
            if m == 0:
                found = self._best_root(scale, exclude=banned)
                if found is not None:
                    yield found.cost, _constant(found), 0, banned
                continue
            parent = self.parent[g]
            assert parent is not None
            part = self._reassign(solution, parent, g, banned, position, scale)
            if part is not None:
                yield part[0], part[1], m, banned

    def _choice_cost(self, choice: _ChildChoice, scale: float) -> float:
        below, _ = self.entry(choice.far, choice.target, choice.via, scale)
        return sum(b.cost for b in choice.blocks) + below

    def _reassign(
        self,
        solution: _Solution,
        parent: str,
        g: str,
        banned: frozenset[str],
        position: Mapping[str, int],
        scale: float,
    ) -> tuple[float, Callable[[], _Solution]] | None:
        _, t, via_id = solution.states[parent]
        via = None if via_id is None else self.design.topology.segment(via_id)
        kids = self.children(parent)
        old = solution.choices[parent]
        by_far = {c.far: c for c in old}
        forced = {i for i, (_, far) in enumerate(kids) if position[far] < position[g]}
        taken = {by_far[kids[i][1]].branch for i in forced}
        free_rows = [i for i in range(len(kids)) if i not in forced]
        free_cols = [b for b in self._branches(t, via) if b.id not in taken]
        if self.full and len(free_rows) != len(free_cols):
            return None
        options = [
            [
                self._best_path(
                    kids[i][0], kids[i][1], t, b, scale, banned if kids[i][1] == g else frozenset()
                )
                for b in free_cols
            ]
            for i in free_rows
        ]
        value, picked = _assign(options)
        if value >= _BIG:
            return None
        # What the re-assigned rows cost in ``solution``: their chains plus their
        # sub-trees, which are free (hence optimal) there.
        before = sum(self._choice_cost(by_far[kids[i][1]], scale) for i in free_rows)

        def build() -> _Solution:
            states = dict(solution.states)
            choices = dict(solution.choices)
            new = {c.far: c for c in old}
            for choice in picked:
                new[choice.far] = choice
                self._unfold((choice.far, choice.target, choice.via.id), scale, states, choices)
            choices[parent] = tuple(new[far] for _, far in kids)
            return _Solution(solution.cost - before + value, self._ordered(states), choices)

        return solution.cost - before + value, build

    # -- counting ------------------------------------------------------------- #
    def count(self) -> int:
        """Number of embeddings (partial view), regardless of cost."""
        memo: dict[tuple[str, str, str | None], int] = {}

        def n_embed(g: str, t: str, via: Segment | None) -> int:
            key = (g, t, None if via is None else via.id)
            if key in memo:
                return memo[key]
            kids = self.children(g)
            branches = [s for s, _ in self.design.adjacency[t] if via is None or s.id != via.id]
            counts = [[n_paths(chain, far, t, b) for b in branches] for chain, far in kids]
            memo[key] = _injective_assignments(counts, len(branches))
            return memo[key]

        def n_paths(chain: list[tuple[ObservedEdge, bool]], far: str, t: str, b: Segment) -> int:
            obs = self.observed
            truncated = obs.truncated_leaf(far, chain)
            far_degree = obs.graph.degree(far)
            total = 0
            for path, y, _ in self.design.paths(t, b, self.max_hidden):
                y_degree = self.design.degree(y)
                if truncated or (far_degree == 1 and y_degree != 2):
                    total += 1
                elif far_degree >= 3 and y_degree >= far_degree:
                    total += n_embed(far, y, path[-1][0])
            return total

        return sum(n_embed(self.root, t, None) for t in self.root_candidates())

    # -- results ------------------------------------------------------------- #
    def to_match(self, solution: _Solution) -> Match:
        assignment: dict[str, SegmentMatch] = {}
        residuals = {"length": 0.0, "diameter": 0.0, "color": 0.0}
        for block in solution.blocks:
            residuals["length"] += block.length
            residuals["diameter"] += block.diameter
            residuals["color"] += block.color
            if len(block.design) == 1:
                d, forward = block.design[0], block.design_forward[0]
                ids = [o.id for o in block.observed]
                if len(ids) == 1:
                    assignment[d.id] = SegmentMatch(
                        d.id, tuple(ids), reversed=forward != block.observed_forward[0]
                    )
                else:
                    assignment[d.id] = SegmentMatch(
                        d.id, tuple(ids if forward else ids[::-1]), reversed=False
                    )
            else:
                o, o_forward = block.observed[0], block.observed_forward[0]
                for d, forward in zip(block.design, block.design_forward, strict=True):
                    assignment[d.id] = SegmentMatch(d.id, (o.id,), reversed=forward != o_forward)
        order = [s.id for s in self.design.topology.segments if s.id in assignment]
        return Match(
            assignment=tuple(assignment[s] for s in order),
            cost=solution.cost,
            residuals=residuals,
            node_map=dict(solution.node_map),
        )


def _assign(options: Sequence[Sequence[tuple[float, _ChildChoice | None]]]) -> _Entry:
    """Rectangular min-cost assignment of rows (children) to columns (branches)."""
    if not options:
        return 0.0, ()
    cost_matrix = np.array([[c for c, _ in row] for row in options])
    if cost_matrix.shape[1] < cost_matrix.shape[0]:
        return _BIG, ()
    rows, cols = linear_sum_assignment(cost_matrix)
    total = float(cost_matrix[rows, cols].sum())
    if total >= _BIG:
        return _BIG, ()
    picked = [options[r][c][1] for r, c in zip(rows, cols, strict=True)]
    return total, tuple(c for c in picked if c is not None)


def _injective_assignments(counts: Sequence[Sequence[int]], n_cols: int) -> int:
    """Σ over injective maps rows → columns of Π counts[r][map(r)] (a permanent)."""
    n_rows = len(counts)
    if n_rows == 0:
        return 1
    if n_rows > n_cols:
        return 0
    # dp over subsets of rows already placed, columns taken one at a time.
    dp: dict[int, int] = {0: 1}
    for col in range(n_cols):
        nxt = dict(dp)
        for mask, ways in dp.items():
            for r in range(n_rows):
                if not mask >> r & 1 and counts[r][col]:
                    key = mask | 1 << r
                    nxt[key] = nxt.get(key, 0) + ways * counts[r][col]
        dp = nxt
    return dp.get((1 << n_rows) - 1, 0)


def _constant(solution: _Solution) -> Callable[[], _Solution]:
    return lambda: solution


def _fit_scale(problem: _Problem, best: _Solution, scale: float) -> tuple[_Solution, float]:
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


def _k_best(problem: _Problem, best: _Solution, scale: float, k: int) -> Iterator[_Solution]:
    """Lawler–Murty partitioning over the node map, in order of cost.

    The solutions other than S = [(g1, t1), …, (gn, tn)] (observed BFS order)
    fall into parts: g1 ↦ t1 forbidden; g1 ↦ t1 forced and g2 ↦ t2 forbidden; …
    The best of each part is found exactly by :meth:`_Problem.partitions`.
    """
    counter = 0
    heap: list[tuple[float, int, Callable[[], _Solution], int, frozenset[str]]] = [
        (best.cost, counter, _constant(best), 0, frozenset())
    ]
    yielded = 0
    while heap and yielded < k:
        _, _, build, start, inherited = heapq.heappop(heap)
        solution = build()
        yield solution
        yielded += 1
        if yielded == k:
            return
        for cost, child, m, banned in problem.partitions(solution, start, inherited, scale):
            counter += 1
            heapq.heappush(heap, (cost, counter, child, m, banned))


# --------------------------------------------------------------------------- #
# Joint canonical classes for the full view


def _centre_of(obs: _ObservedView) -> list[str]:
    """Centre node(s) of the collapsed observed tree."""
    return tree_centre({n: [far for _, far in obs.chains[n]] for n in obs.visible})


class _JointClasses:
    """Canonical classes of rooted sub-trees shared by G (at its centre) and T.

    G is rooted at ``root``; T is rooted at each candidate image of ``root`` (its
    centre node or, if bicentral, each of its two centres). Two sub-trees are
    isomorphic iff their class ids are equal.
    """

    def __init__(self, design: _DesignView, observed: _ObservedView, root: str) -> None:
        self.intern: dict[tuple[int, ...], int] = {}
        self.observed = self._classes(root, lambda n: [far for _, far in observed.chains[n]])
        design_chains = _design_chains(design)
        centres = tree_centre({n: [f for _, f in design_chains[n]] for n in design_chains})
        observed_centres = _centre_of(observed)
        self.design_roots = centres if len(centres) == len(observed_centres) else []
        self.design: dict[str, dict[str, int]] = {
            t: self._classes(t, lambda n: [far for _, far in design_chains[n]]) for t in centres
        }

    def _classes(self, root: str, neighbours: Callable[[str], list[str]]) -> dict[str, int]:
        parent = {root: root}
        order = [root]
        for node in order:
            for far in neighbours(node):
                if far not in parent:
                    parent[far] = node
                    order.append(far)
        cls: dict[str, int] = {}
        kids: dict[str, list[int]] = defaultdict(list)
        for node in reversed(order):
            key = tuple(sorted(kids[node]))
            cls[node] = self.intern.setdefault(key, len(self.intern))
            if node != root:
                kids[parent[node]].append(cls[node])
        return cls

    def same(self, g: str, t: str, via: Segment | None) -> bool:
        """Are g's observed sub-tree and t's design sub-tree (away from ``via``) isomorphic?

        Away from the centres every rooting gives the same classes; a centre is
        the root of its own table, or (reached over the central chain) a child in
        the other centre's table.
        """
        if not self.design_roots:
            return False
        if t in self.design:
            if via is None:
                table = self.design[t]
            else:
                table = self.design[next(c for c in self.design if c != t)]
        else:
            table = self.design[self.design_roots[0]]
        cls = table.get(t)
        return cls is not None and cls == self.observed.get(g)


def _design_chains(design: _DesignView) -> dict[str, list[tuple[list[Segment], str]]]:
    out: dict[str, list[tuple[list[Segment], str]]] = {}
    for start in design.visible:
        chains = []
        for first, _ in design.adjacency[start]:
            path = next(
                (p, y) for p, y, _ in design.paths(start, first, 0) if design.degree(y) != 2
            )
            chains.append(([s for s, _ in path[0]], path[1]))
        out[start] = chains
    return out
