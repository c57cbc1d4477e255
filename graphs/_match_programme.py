"""The exact dynamic programme of :func:`graphs.optimal.match` over the observed tree.

Instead of enumerating the solution space of [Topo23]_ (Algorithms 1–2), the observed tree G is
rooted and, for every (observed node g, design node t, design segment arriving at t), the
cheapest embedding of g's sub-tree with g ↦ t is memoised (:meth:`Problem.entry`). At each node
the children are assigned to the design branches by a rectangular min-cost assignment
(``scipy.optimize.linear_sum_assignment``); each child's chain is paired with the design path
it runs along by :func:`graphs.cost.align_chain` (the cost f(X) of Eqs. 1 and 4). The same tree
walk, with counts for costs, gives the size of the partial-view solution space
(:meth:`Problem.count`).

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from graphs._match_groups import GROUP_MIN, ClassBlock, assign_by_class
from graphs._match_types import BIG, ChildChoice, Entry, Key, SegmentMatch, Solution, block_matches
from graphs._match_views import Chain, DesignView, JointClasses, ObservedView, centre_of
from graphs.cost import Block, CostWeights, align_chain
from graphs.topology import Segment
from schemas.errors import Unmatchable

__all__ = ["BIG", "ChildChoice", "Entry", "Key", "Problem", "Solution", "assign"]


#: What :meth:`Problem.align` answers: cost, blocks, and the pairings the blocks make.
Aligned = tuple[float, tuple[Block, ...], frozenset[SegmentMatch]]


class Problem:
    """One matching problem: the two graphs, the view and the weights.

    ``entry`` is the dynamic programme, memoised per scale;
    :func:`graphs._match_alternatives.partitions` produces the Lawler–Murty
    children of a solution from that memo.
    """

    def __init__(
        self,
        design: DesignView,
        observed: ObservedView,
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
        self._children: dict[str, list[tuple[Chain, str]]] = {}
        self.root = self._observed_root()
        self.parent: dict[str, str | None] = self._observed_parents()
        if full:
            self.classes = JointClasses(design, observed, self.root)
        self.group_blocks: dict[tuple[str, str, str | None, float], list[ClassBlock] | None] = {}
        #: A pairing no choice may make (:func:`graphs.confidence.segment_confidence`).
        self.forbid: frozenset[SegmentMatch] = frozenset()
        self._unforbidden: dict[Key, Entry] | None = None  # the memo without ``forbid``
        self._toward: dict[str, str] = {}  # design node -> its segment toward ``forbid``
        self._forbidden_seen: frozenset[str] = frozenset()  # first observed ids of ``forbid``
        self._below: dict[str, frozenset[str]] | None = None  # see :meth:`below`
        self._under: dict[int, frozenset[str]] = {}  # id(chain) -> its segments and below
        #: best_path's answers without ``forbid`` or ``exclude`` at ``_memo_scale``
        self._paths: dict[tuple[int, str, str], tuple[Chain, tuple[float, ChildChoice | None]]]
        self._paths = {}
        self._memo: dict[Key, Entry] = {}
        self._memo_scale: float | None = None
        #: align_chain's answers, kept across scales' memos and forbidding solves: the same
        #: path and chain pair is aligned once per scale, however often the programme asks.
        self._aligned: dict[tuple[object, ...], tuple[Chain, Aligned]] = {}

    # -- set-up -------------------------------------------------------------- #
    def _observed_root(self) -> str:
        """The observed centre (full view) or a well-anchored visible node."""
        obs = self.observed
        if self.full:
            return centre_of(obs)[0]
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
        """Parent of each visible observed node from the root (and ``self.order``, BFS)."""
        parent: dict[str, str | None] = {self.root: None}
        order = [self.root]
        for node in order:
            for _, far in self.observed.chains[node]:
                if far not in parent:
                    parent[far] = node
                    order.append(far)
        self.order = order
        return parent

    def children(self, g: str) -> list[tuple[Chain, str]]:
        """The chains from ``g`` away from its parent, each with its far visible node."""
        hit = self._children.get(g)
        if hit is not None:
            return hit
        parent = self.parent[g]
        out = [(c, far) for c, far in self.observed.chains[g] if far != parent]
        if parent is not None and len(out) == len(self.observed.chains[g]):
            # Two chains between g and its parent cannot happen in a tree.
            raise AssertionError("observed chains are inconsistent")
        self._children[g] = out
        return out

    def root_candidates(self) -> list[str]:
        """Design nodes the observed root may map to in this view."""
        g = self.root
        if self.full:
            return [t for t in self.classes.design_roots if self.classes.same(g, t, None)]
        deg = self.observed.graph.degree(g)
        # an observed end may sit at any design node: a leaf, or a branch or an inliner
        # whose onward segments are unseen
        return [t for t in self.design.topology.nodes if self.design.degree(t) >= deg]

    def feasible(self) -> bool:
        """Whether the observed root has any candidate image."""
        return bool(self.root_candidates())

    def initial_scale(self) -> float:
        """px per metre to start the alternation from (see :func:`graphs.optimal._fit_scale`)."""
        observed = [e.length for e in self.observed.graph.segments]
        design = [s.length for s in self.design.topology.segments if s.length is not None]
        if not design:
            raise Unmatchable("a pixel graph needs design lengths to fit a scale", field="graph")
        if self.full:
            return sum(observed) / sum(design)
        return float(np.median(observed) / np.median(design))

    # -- solving ------------------------------------------------------------- #
    def entry(self, g: str, t: str, via: Segment | None, scale: float) -> Entry:
        """Min cost of g's observed sub-tree with g ↦ t, arriving at t through ``via``."""
        if self._memo_scale != scale:
            self._memo, self._memo_scale, self._paths = {}, scale, {}
        key = (g, t, None if via is None else via.id)
        hit = self._memo.get(key)
        if hit is None:
            if self._unforbidden is not None and (
                (via is not None and self._toward[t] == via.id)
                or self._forbidden_seen.isdisjoint(self.below(g))
            ):
                # The forbidden segment is behind ``via``, or the observed segments it is
                # forbidden to take are not below g: this sub-tree cannot make the forbidden
                # pairing, so its unconstrained entry holds.
                hit = self._unforbidden.get(key)
            if hit is None:
                hit = self._embed(g, t, via, scale)
            self._memo[key] = hit
        return hit

    def solve_forbidding(
        self, pairings: frozenset[SegmentMatch], *, scale: float
    ) -> Solution | None:
        """The best correspondence that makes none of ``pairings`` (all of one design segment).

        Entries of design sub-trees that do not contain that segment are taken from the
        unconstrained memo; only those that do are solved again.
        """
        (segment,) = {p.segment for p in pairings}
        if self._memo_scale != scale:
            self._memo, self._memo_scale, self._paths = {}, scale, {}
        saved = self._memo, self.forbid
        self._toward = self.design.toward(segment)
        self._forbidden_seen = frozenset(p.observed[0] for p in pairings)
        self._unforbidden, self._memo, self.forbid = self._memo, {}, pairings
        try:
            return self.best_root(scale, exclude=frozenset())
        finally:
            self._memo, self.forbid = saved
            self._unforbidden, self._toward, self._forbidden_seen = None, {}, frozenset()

    def below(self, g: str) -> frozenset[str]:
        """The observed segments of g's sub-tree (the chains away from the root)."""
        if self._below is None:
            below: dict[str, frozenset[str]] = {}
            for node in reversed(self.order):
                ids: set[str] = set()
                for chain, far in self.children(node):
                    under = below[far] | {edge.id for edge, _ in chain}
                    self._under[id(chain)] = under
                    ids |= under
                below[node] = frozenset(ids)
            self._below = below
        return self._below[g]

    def under(self, chain: Chain, far: str) -> frozenset[str]:
        """The observed segments of ``chain`` (one of g's children) and of ``far``'s sub-tree.

        Asked only by a forbidding solve: the sets are made on first use, as :meth:`below`'s.
        """
        self.below(far)
        return self._under[id(chain)]

    def solve(self, *, scale: float) -> Solution | None:
        """The best correspondence at this scale."""
        return self.best_root(scale, exclude=frozenset())

    def best_root(self, scale: float, *, exclude: frozenset[str]) -> Solution | None:
        """The best correspondence with the observed root off ``exclude``, or ``None``."""
        best: tuple[float, str] | None = None
        for t in self.root_candidates():
            if t in exclude:
                continue
            cost, _ = self.entry(self.root, t, None, scale)
            if cost < BIG and (best is None or cost < best[0]):
                best = (cost, t)
        if best is None:
            return None
        states: dict[str, Key] = {}
        choices: dict[str, tuple[ChildChoice, ...]] = {}
        self.unfold((self.root, best[1], None), scale, states, choices)
        return Solution(best[0], self.ordered(states), choices)

    def ordered(self, states: Mapping[str, Key]) -> dict[str, Key]:
        """``states`` in observed BFS order."""
        return {g: states[g] for g in self.order if g in states}

    def unfold(
        self,
        key: Key,
        scale: float,
        states: dict[str, Key],
        choices: dict[str, tuple[ChildChoice, ...]],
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

    def _embed(self, g: str, t: str, via: Segment | None, scale: float) -> Entry:
        """One memo entry: g's children assigned to t's branches at least cost."""
        kids = self.children(g)
        if not kids:
            return 0.0, ()
        branches = self.branches(t, via)
        if len(kids) > len(branches) or (self.full and len(kids) != len(branches)):
            return BIG, ()
        if self.full and len(kids) >= GROUP_MIN and not self.forbid:
            return assign_by_class(self, g, t, via, scale)
        options = [
            [self.best_path(chain, far, t, b, scale) for b in branches] for chain, far in kids
        ]
        return assign(options)

    def branches(self, t: str, via: Segment | None) -> list[Segment]:
        """Design segments at ``t`` other than the arriving ``via``."""
        return [s for s, _ in self.design.adjacency[t] if via is None or s.id != via.id]

    def best_path(
        self,
        chain: Chain,
        far: str,
        t: str,
        first: Segment,
        scale: float,
        exclude: frozenset[str] = frozenset(),
    ) -> tuple[float, ChildChoice | None]:
        """Cheapest image of one observed chain entering design branch ``first`` at t.

        Memoised without ``exclude``; a forbidding solve reuses the unconstrained answer
        where neither the chain nor its far sub-tree holds an observed segment the forbidden
        pairings name.
        """
        key: tuple[int, str, str] | None = None  # where the answer is memoised
        if not exclude:
            if self._memo_scale != scale:
                self._memo, self._memo_scale, self._paths = {}, scale, {}
            if not (self.forbid and not self._forbidden_seen.isdisjoint(self.under(chain, far))):
                key = (id(chain), t, first.id)
                hit = self._paths.get(key)
                if hit is not None and hit[0] is chain:
                    return hit[1]
        best = self._cheapest_path(chain, far, t, first, scale, exclude)
        if key is not None:
            self._paths[key] = (chain, best)
        return best

    def _cheapest_path(
        self, chain: Chain, far: str, t: str, first: Segment, scale: float, exclude: frozenset[str]
    ) -> tuple[float, ChildChoice | None]:
        """:meth:`best_path`, computed."""
        obs = self.observed
        truncated = obs.truncated_leaf(far, chain)
        far_degree = obs.graph.degree(far)
        best: tuple[float, ChildChoice | None] = (BIG, None)
        if self.full:  # only the chain to the next visible node: linear on long chains
            candidates: Iterable[tuple[list[tuple[Segment, bool]], str]] = [
                self.design.chain_from(t, first)
            ]
        else:
            candidates = ((p, y) for p, y, _ in self.design.paths(t, first, self.max_hidden))
        for path, y in candidates:
            if y in exclude:
                continue
            y_degree = self.design.degree(y)
            if self.full:
                if y_degree == 2 or not self.classes.same(far, y, path[-1][0]):
                    continue
            elif truncated or far_degree == 1:
                pass  # an end seen at a leaf, or at a branch or an inliner whose rest is unseen
            elif y_degree < far_degree:
                continue
            sub, _ = self.entry(far, y, path[-1][0], scale)
            if sub >= best[0]:
                continue
            cost, blocks, matches = self.align(path, chain, truncated, scale)
            if self.forbid and not self.forbid.isdisjoint(matches):
                continue
            total = cost + sub
            if total < best[0]:
                best = (total, ChildChoice(chain, far, y, path[-1][0], first.id, blocks))
        return best

    def align(
        self, path: list[tuple[Segment, bool]], chain: Chain, truncated: bool, scale: float
    ) -> tuple[float, tuple[Block, ...], frozenset[SegmentMatch]]:
        """:func:`graphs.cost.align_chain` of a design path and an observed chain, memoised.

        Returns its cost, its blocks and what they pair (:func:`block_matches`, for
        :attr:`forbid`). The chain is named by its identity (it is one of
        ``observed.chains``, alive as long as the problem); the entry keeps the chain
        itself, so an identity is never taken for another's.
        """
        key = (id(chain), truncated, scale, *((seg.id, forward) for seg, forward in path))
        hit = self._aligned.get(key)
        if hit is None or hit[0] is not chain:
            cost, blocks = align_chain(
                path, chain, truncated_end=truncated, scale=scale, weights=self.weights
            )
            matches = frozenset(m for b in blocks for m in block_matches(b))
            hit = self._aligned[key] = (chain, (cost, blocks, matches))
        return hit[1]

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

        def n_paths(chain: Chain, far: str, t: str, b: Segment) -> int:
            obs = self.observed
            truncated = obs.truncated_leaf(far, chain)
            far_degree = obs.graph.degree(far)
            total = 0
            for path, y, _ in self.design.paths(t, b, self.max_hidden):
                y_degree = self.design.degree(y)
                if truncated or far_degree == 1:
                    total += 1
                elif far_degree >= 3 and y_degree >= far_degree:
                    total += n_embed(far, y, path[-1][0])
            return total

        return sum(n_embed(self.root, t, None) for t in self.root_candidates())


def assign(options: Sequence[Sequence[tuple[float, ChildChoice | None]]]) -> Entry:
    """Rectangular min-cost assignment of rows (children) to columns (branches).

    Among assignments of the same cost the one :func:`_break_ties` prefers is taken.
    """
    if not options:
        return 0.0, ()
    table = [[c for c, _ in row] for row in options]
    cost_matrix = np.array(table)
    if cost_matrix.shape[1] < cost_matrix.shape[0]:
        return BIG, ()
    rows, cols = linear_sum_assignment(cost_matrix)
    total = float(cost_matrix[rows, cols].sum())
    if total >= BIG:
        return BIG, ()
    if 1 < len(rows) <= TIE_BREAK_MAX_ROWS:
        moved = _break_ties(options, table, cols.tolist())
        if moved is not None:
            cols = np.asarray(moved, dtype=np.intp)
            total = float(cost_matrix[rows, cols].sum())
    picked = [options[r][c][1] for r, c in zip(rows, cols, strict=True)]
    return total, tuple(c for c in picked if c is not None)


#: Nodes of more children than this keep the assignment the solver gave (the pass is O(n²)).
TIE_BREAK_MAX_ROWS = 32

#: Two assignments whose costs differ by less than this (metres of cost) are tied.
TIE_M = 1e-12


def _squared(choice: ChildChoice | None) -> float:
    """Σ of the squared length terms of a child chain's blocks (0 for no choice)."""
    return 0.0 if choice is None else sum(b.length * b.length for b in choice.blocks)


def _break_ties(
    options: Sequence[Sequence[tuple[float, ChildChoice | None]]],
    cost: Sequence[Sequence[float]],
    cols: list[int],
) -> list[int] | None:
    """The optimal assignment ``cols`` moved, at the same cost, to the least Σ of squares;
    ``None`` where no other assignment ties with it (the usual case, found in one scan).

    Eq. 4's L1 norm ties two children exactly whenever their observed lengths lie on the same
    side of the two design lengths they could exchange (136.0 and 137.0 mm against 137.9 and
    138.8 mm cost 3.7 mm either way), and a measurement bias common to every length makes that
    the usual case for sibling leaves of nearly one length. Between such ties the sum of the
    chains' squared length terms decides, as the Gaussian likelihood of the lengths would: the
    observed lengths keep their design order. Pairs of rows are exchanged, and a row moved to a
    free column, while the cost stays within ``TIE_M`` and the sum of squares falls; the cost
    itself (Eq. 4) is unchanged.
    """
    n_rows, n_cols = len(cost), len(cost[0])

    def tied_pair(i: int, j: int) -> bool:
        a, b = cols[i], cols[j]
        return abs(cost[i][b] + cost[j][a] - cost[i][a] - cost[j][b]) <= TIE_M

    def tied_free(i: int, c: int) -> bool:
        return abs(cost[i][c] - cost[i][cols[i]]) <= TIE_M

    taken = set(cols)
    free = [c for c in range(n_cols) if c not in taken]
    if not any(tied_pair(i, j) for i in range(n_rows) for j in range(i + 1, n_rows)) and not any(
        tied_free(i, c) for i in range(n_rows) for c in free
    ):
        return None
    cols = list(cols)
    squares: dict[tuple[int, int], float] = {}

    def sq(r: int, c: int) -> float:
        if (r, c) not in squares:
            squares[(r, c)] = _squared(options[r][c][1])
        return squares[(r, c)]

    changed = True
    while changed:
        changed = False
        for i in range(n_rows):
            for j in range(i + 1, n_rows):
                a, b = cols[i], cols[j]
                if tied_pair(i, j) and sq(i, b) + sq(j, a) < sq(i, a) + sq(j, b) - TIE_M * TIE_M:
                    cols[i], cols[j] = b, a
                    changed = True
            for k, c in enumerate(free):
                a = cols[i]
                if tied_free(i, c) and sq(i, c) < sq(i, a) - TIE_M * TIE_M:
                    cols[i], free[k] = c, a
                    changed = True
    return cols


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
