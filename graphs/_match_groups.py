"""The assignment at a node of many interchangeable children (full view, for :mod:`graphs.optimal`).

A node of the observed tree with n children is solved by an n × n min-cost assignment: n² chain
alignments and an O(n³) Hungarian step, hopeless for a star of 30,000 leaves. In the full view
children pair only within their joint canonical class (:class:`graphs._match_views.JointClasses`),
so the assignment splits into one block per class. A block of single-segment leaves whose cost
is lengths only (:func:`graphs.cost.lengths_only`: ``w·|a − b|``) is a one-dimensional
assignment, and the sorted pairing is optimal for it (the cost matrix of sorted lengths is
Monge); any other block keeps the Hungarian assignment.

The Lawler–Murty parts of such a block (:mod:`graphs._match_alternatives`: leaf g banned from
its image, the leaves after it re-assigned) are exact in O(n) each: with g paired to column b,
the rest is the sorted pairing of the remaining lengths, which differs from the identity of
ranks only between the ranks of g and b, so every b is scored from prefix sums.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from graphs._match_types import BIG, ChildChoice, Entry, ProblemView, Solution
from graphs._match_views import Chain
from graphs.cost import lengths_only
from graphs.topology import Segment

__all__ = ["GROUP_MIN", "ClassBlock", "LeafBlock", "SortedParts", "assign_by_class", "blocks_at"]

#: Nodes with at least this many children are assigned class by class.
GROUP_MIN = 64


@dataclass(frozen=True, slots=True)
class LeafBlock:
    """One class of single-segment leaves at a node, with length-only costs."""

    rows: tuple[int, ...]  # indices into the node's children
    cols: tuple[Segment, ...]  # the design branches of the class
    x: np.ndarray  # observed length per row, metres
    y: np.ndarray  # design length per column, metres
    x_order: np.ndarray  # rows by length (stable)
    y_order: np.ndarray  # columns by length (stable)
    leaves: tuple[str, ...]  # the design leaf at the end of each column
    weight: float
    col_of_leaf: Mapping[str, int]  # column index of each design leaf


def class_blocks(
    problem: ProblemView, kids: Sequence[tuple[Chain, str]], t: str, branches: Sequence[Segment]
) -> list[tuple[list[int], list[Segment]]] | None:
    """Children and branches of each joint class; ``None`` if some class does not pair up."""
    rows: dict[int | None, list[int]] = defaultdict(list)
    cols: dict[int | None, list[Segment]] = defaultdict(list)
    for i, (_, far) in enumerate(kids):
        rows[problem.classes.observed.get(far)].append(i)
    for b in branches:
        path, y = problem.design.chain_from(t, b)
        visible = problem.design.degree(y) != 2
        cols[problem.classes.design_class(y, path[-1][0]) if visible else None].append(b)
    if None in rows or any(len(cols.get(k, ())) != len(r) for k, r in rows.items()):
        return None
    return [(rows[k], cols[k]) for k in rows]


def leaf_block(
    problem: ProblemView,
    kids: Sequence[tuple[Chain, str]],
    t: str,
    rows: Sequence[int],
    cols: Sequence[Segment],
    scale: float,
) -> LeafBlock | None:
    """The block as a one-dimensional assignment, or ``None`` if its costs are not 1-D."""
    edges = []
    for i in rows:
        chain, far = kids[i]
        leaf = problem.observed.graph.degree(far) == 1
        if not leaf or len(chain) != 1 or problem.observed.truncated_leaf(far, chain):
            return None
        edges.append(chain[0][0])
    leaves = []
    for b in cols:
        path, end = problem.design.chain_from(t, b)
        if len(path) != 1 or problem.design.degree(end) != 1:
            return None
        leaves.append(end)
    if not lengths_only(cols, edges, problem.weights):
        return None
    x = np.array([e.length for e in edges], dtype=float) / scale
    y = np.array([b.length for b in cols], dtype=float)
    return LeafBlock(
        rows=tuple(rows),
        cols=tuple(cols),
        x=x,
        y=y,
        x_order=np.argsort(x, kind="stable"),
        y_order=np.argsort(y, kind="stable"),
        leaves=tuple(leaves),
        weight=problem.weights.length,
        col_of_leaf={y: j for j, y in enumerate(leaves)},
    )


#: One class at a node: its rows, its columns and, when its costs are 1-D, the sorted block.
ClassBlock = tuple[list[int], list[Segment], LeafBlock | None]


def blocks_at(
    problem: ProblemView, g: str, t: str, via: Segment | None, scale: float
) -> list[ClassBlock] | None:
    """The class blocks of g's children with g ↦ t (arriving by ``via``), cached on the problem.

    The dynamic programme and every partitioned solution at the same state share them.
    """
    key = (g, t, None if via is None else via.id, scale)
    if key in problem.group_blocks:
        return problem.group_blocks[key]
    kids = problem.children(g)
    blocks = class_blocks(problem, kids, t, problem.branches(t, via))
    found = None
    if blocks is not None:
        found = [(r, c, leaf_block(problem, kids, t, r, c, scale)) for r, c in blocks]
    problem.group_blocks[key] = found
    return found


def assign_by_class(
    problem: ProblemView, g: str, t: str, via: Segment | None, scale: float
) -> Entry:
    """The min-cost assignment of g's children to t's branches, class by class (full view).

    The same optimum as one assignment over all children (pairs across classes are
    forbidden there); a block of leaves with length-only costs is paired by sorting.
    """
    kids = problem.children(g)
    blocks = blocks_at(problem, g, t, via, scale)
    if blocks is None:
        return BIG, ()
    picked: list[tuple[float, ChildChoice | None]] = [(BIG, None)] * len(kids)
    for rows, cols, leaf in blocks:
        if leaf is not None:
            pairs = zip(leaf.x_order, leaf.y_order, strict=True)
            for r, c in pairs:
                chain, far = kids[rows[r]]
                picked[rows[r]] = problem.best_path(chain, far, t, cols[c], scale)
            continue
        options = [[problem.best_path(*kids[i], t, b, scale) for b in cols] for i in rows]
        matrix = np.array([[c for c, _ in row] for row in options])
        for r, c in zip(*linear_sum_assignment(matrix), strict=True):
            picked[rows[r]] = options[r][c]
    costs = np.array([c for c, _ in picked])
    total = float(costs.sum())
    if total >= BIG:
        return BIG, ()
    return total, tuple(c for _, c in picked if c is not None)


class _Sweep:
    """The free lengths of one sorted block, merged in order, for the parts after the first.

    With ``solution`` optimal on the free rows R → columns C (a sorted pairing), pairing
    row a with column b and the rest sorted costs more by
    ``Δ(b) = 2w·|{t between x_a and y_b : D(t) has the wrong sign}|``, where
    ``D(t) = #{free x ≤ t} − #{free y ≤ t}`` (the L1 cost of a 1-D pairing is ∫|D|; taking
    x_a and y_b out changes D by one between them). Δ grows as y_b moves away from x_a, so
    the best column is the nearest allowed one on either side: a walk from x_a over the
    free entries only (a doubly linked list of the merged order; D is constant between
    them), with D at x_a from a Fenwick tree. Rows leave the free set in BFS order.
    """

    def __init__(self, leaf: LeafBlock, pos: np.ndarray, image: np.ndarray) -> None:
        n = len(leaf.rows)
        values = np.concatenate((leaf.x, leaf.y))
        order = np.argsort(values, kind="stable")
        self.values: list[float] = values[order].tolist()
        where = np.empty(2 * n, dtype=np.int64)
        where[order] = np.arange(2 * n)
        self.ident: list[int] = np.where(order < n, order, order - n).tolist()
        contrib = np.zeros(2 * n, dtype=np.int64)  # +1 a free row's x, -1 a free column's y
        contrib[where[:n]] = 1
        contrib[where[n + image]] = -1
        self.contrib: list[int] = contrib.tolist()
        self.tree: list[int] = _fenwick(contrib)
        self.next: list[int] = list(range(1, 2 * n + 1))  # 2n: past the end
        self.prev: list[int] = list(range(-1, 2 * n - 1))  # -1: before the start
        self.where: list[int] = where.tolist()
        self.image: list[int] = image.tolist()
        self.leaving: list[int] = np.argsort(pos, kind="stable").tolist()  # rows in BFS order
        self.pos: list[int] = pos.tolist()
        self.weight = leaf.weight
        self.left = 0
        self.n = n

    def _remove(self, q: int) -> None:
        """Entry q leaves the free set: out of the list and of D."""
        change = -self.contrib[q]
        self.contrib[q] = 0
        tree, i, size = self.tree, q + 1, len(self.tree)
        while i < size:
            tree[i] += change
            i += i & -i
        after, before = self.next[q], self.prev[q]
        if before >= 0:
            self.next[before] = after
        if after < self.n * 2:
            self.prev[after] = before

    def _prefix(self, q: int) -> int:
        total, i, tree = 0, q + 1, self.tree
        while i > 0:
            total += tree[i]
            i -= i & -i
        return total

    def best(self, row: int, at: int, banned: set[int]) -> tuple[float, int] | None:
        """(Δ, column) of the cheapest allowed column for ``row``, the rows before ``at`` out."""
        n, pos, leaving = self.n, self.pos, self.leaving
        while self.left < n and pos[leaving[self.left]] < at:
            r = leaving[self.left]
            self._remove(self.where[r])
            self._remove(self.where[n + self.image[r]])
            self.left += 1
        p = self.where[row]
        d = self._prefix(p)
        values, contrib, ident = self.values, self.contrib, self.ident
        nxt, prv = self.next, self.prev
        end = 2 * n
        candidates = []
        q, dq, gap = p, d, 0.0  # right: wrong sign is D <= 0 on [x_a, y_b)
        while nxt[q] < end:
            after = nxt[q]
            if dq <= 0:
                gap += values[after] - values[q]
            q = after
            dq += contrib[q]
            if contrib[q] == -1 and ident[q] not in banned:
                candidates.append((gap, ident[q]))
                break
        cur, dq, gap = p, d - 1, 0.0  # left: wrong sign is D >= 0 on [y_b, x_a)
        while prv[cur] >= 0:
            q = prv[cur]
            if dq >= 0:
                gap += values[cur] - values[q]
            if contrib[q] == -1 and ident[q] not in banned:
                candidates.append((gap, ident[q]))
                break
            dq -= contrib[q]
            cur = q
        if not candidates:
            return None
        gap, col = min(candidates)
        return 2.0 * self.weight * gap, col


def _fenwick(values: np.ndarray) -> list[int]:
    """The Fenwick tree (1-based) of ``values`` in O(n): node i sums (i − lowbit(i), i]."""
    prefix = np.concatenate(([0], np.cumsum(values)))
    i = np.arange(len(prefix))
    tree = prefix - prefix[i - (i & -i)]
    return tree.tolist()


def _free_by_length(
    leaf: LeafBlock, pos: np.ndarray, image: np.ndarray, row: int
) -> tuple[np.ndarray, np.ndarray]:
    """The rows from ``row`` on (BFS order) and their images, each sorted by length."""
    free = pos >= pos[row]
    taken = np.zeros(len(leaf.cols), dtype=bool)
    taken[image[free]] = True
    return leaf.x_order[free[leaf.x_order]], leaf.y_order[taken[leaf.y_order]]


def _rest_costs(xs: np.ndarray, ys: np.ndarray, a: int, w: float) -> np.ndarray:
    """Cost of the sorted pairing of xs without rank a and ys without rank b, for every b."""
    r = len(xs)
    pid = np.concatenate(([0.0], np.cumsum(w * np.abs(xs - ys))))
    pup = np.concatenate(([0.0], np.cumsum(w * np.abs(xs[1:] - ys[:-1]))))  # x_{i+1} ↔ y_i
    pdn = np.concatenate(([0.0], np.cumsum(w * np.abs(xs[:-1] - ys[1:]))))  # x_i ↔ y_{i+1}
    b = np.arange(r)
    rest = np.empty(r)
    rest[a] = pid[a] + pid[r] - pid[a + 1]
    hi, lo = b[a + 1 :], b[:a]
    rest[a + 1 :] = pid[a] + (pup[hi] - pup[a]) + (pid[r] - pid[hi + 1])
    rest[:a] = pid[lo] + (pdn[a] - pdn[lo]) + (pid[r] - pid[a + 1])
    return rest


def _pairing(rows: np.ndarray, cols: np.ndarray, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """Row a with column b, the others paired by rank."""
    paired_rows = np.concatenate(([rows[a]], np.delete(rows, a)))
    paired_cols = np.concatenate(([cols[b]], np.delete(cols, b)))
    return paired_rows, paired_cols


@dataclass(slots=True)
class _Images:
    """``solution``'s side of one sorted block: per row its BFS position, image and cost."""

    leaf: LeafBlock
    pos: np.ndarray
    image: np.ndarray  # column index per row
    paid: np.ndarray  # what the row's choice costs in ``solution``
    row_of: Mapping[str, int]  # observed leaf -> row
    sweep: _Sweep | None = None


class SortedParts:
    """The Lawler–Murty parts of one solution at its sorted leaf blocks, exactly.

    Made once per partitioned solution (:func:`graphs._match_alternatives.partitions`);
    keeps each block, the solution's images and the sweep between its parts.
    """

    def __init__(
        self, problem: ProblemView, solution: Solution, position: Mapping[str, int], scale: float
    ) -> None:
        self.problem = problem
        self.solution = solution
        self.position = position
        self.scale = scale
        self._blocks: dict[str, _Images | None] = {}  # observed leaf -> its block

    def covers(self, parent: str, g: str) -> bool:
        """Whether ``g`` is in a sorted leaf block of ``parent`` (then use :meth:`part`)."""
        return self.problem.full and self._images(parent, g) is not None

    def part(
        self, parent: str, g: str, banned: frozenset[str], *, first: bool
    ) -> tuple[float, Callable[[], Solution]] | None:
        """The best of the part: ``g`` off ``banned``, the leaves after it re-assigned.

        ``None`` when the part is empty, else ``(cost, build)``. ``first``: the part at
        the position the solution was found for (O(n) there: it may be optimal only
        under inherited bans); every later part takes O(log n) and a short walk
        (:class:`_Sweep`).
        """
        problem, solution, scale = self.problem, self.solution, self.scale
        block = self._images(parent, g)
        assert block is not None
        leaf, pos, image, paid = block.leaf, block.pos, block.image, block.paid
        t = solution.states[parent][1]
        kids = problem.children(parent)
        rg = block.row_of[g]
        banned_cols = {leaf.col_of_leaf[n] for n in banned if n in leaf.col_of_leaf}
        if first:
            rows, cols = _free_by_length(leaf, pos, image, rg)
            xs, ys, w = leaf.x[rows], leaf.y[cols], leaf.weight
            a = int(np.flatnonzero(rows == rg)[0])
            scores = w * np.abs(leaf.x[rg] - ys) + _rest_costs(xs, ys, a, w)
            scores[np.isin(cols, list(banned_cols))] = np.inf
            b = int(np.argmin(scores))
            if scores[b] == np.inf:
                return None
            col = int(cols[b])
            cost = solution.cost - float(paid[pos >= pos[rg]].sum()) + float(scores[b])
        else:  # the solution is optimal on the free rows: the nearest allowed column is best
            if block.sweep is None:
                block.sweep = _Sweep(leaf, pos, image)
            found = block.sweep.best(rg, int(pos[rg]), banned_cols)
            if found is None:
                return None
            delta, col = found
            cost = solution.cost + delta
        cost = max(solution.cost, cost)  # a part costs no less than the solution: clamp rounding

        def build() -> Solution:
            rows, cols = _free_by_length(leaf, pos, image, rg)
            a = int(np.flatnonzero(rows == rg)[0])
            b = int(np.flatnonzero(cols == col)[0])
            states = dict(solution.states)
            choices = dict(solution.choices)
            new = {c.far: c for c in solution.choices[parent]}
            paired_rows, paired_cols = _pairing(rows, cols, a, b)
            moved = image[paired_rows] != paired_cols  # a leaf keeping its column keeps its choice
            for r, c in zip(paired_rows[moved].tolist(), paired_cols[moved].tolist(), strict=True):
                chain, far = kids[leaf.rows[r]]
                _, choice = problem.best_path(chain, far, t, leaf.cols[c], scale)
                assert choice is not None
                new[far] = choice
                problem.unfold((far, choice.target, choice.via.id), scale, states, choices)
            choices[parent] = tuple(new[far] for _, far in kids)
            paid_now = leaf.weight * np.abs(leaf.x[paired_rows] - leaf.y[paired_cols])
            before = math.fsum(paid[pos >= pos[rg]].tolist())
            exact = solution.cost - before + math.fsum(paid_now.tolist())
            return Solution(max(solution.cost, exact), problem.ordered(states), choices)

        return cost, build

    def _images(self, parent: str, g: str) -> _Images | None:
        """g's sorted leaf block at ``parent`` with the solution's images, cached."""
        if g in self._blocks:
            return self._blocks[g]
        problem, solution = self.problem, self.solution
        kids = problem.children(parent)
        _, t, via_id = solution.states[parent]
        via = None if via_id is None else problem.design.topology.segment(via_id)
        blocks = None if len(kids) < GROUP_MIN else blocks_at(problem, parent, t, via, self.scale)
        if blocks is None:
            self._blocks.update(dict.fromkeys((far for _, far in kids), None))
            return None
        by_far = {c.far: c for c in solution.choices[parent]}
        for rows, cols, leaf in blocks:
            fars = [kids[i][1] for i in rows]
            found = None
            if leaf is not None:
                col_of = {b.id: j for j, b in enumerate(cols)}
                found = _Images(
                    leaf,
                    np.array([self.position[f] for f in fars]),
                    np.array([col_of[by_far[f].branch] for f in fars]),
                    np.array([sum(b.cost for b in by_far[f].blocks) for f in fars]),
                    {f: r for r, f in enumerate(fars)},
                )
            self._blocks.update(dict.fromkeys(fars, found))
        return self._blocks[g]
