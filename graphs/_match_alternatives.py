"""The k best correspondences after the optimum, by Lawler–Murty partitioning.

Used by :func:`graphs.optimal.match`. Murty's partitioning, as generalised by Lawler
([Lawler72]_), ranks solutions without enumerating them: the solutions other than the best one
S fall into disjoint parts, each defined by forcing a prefix of S and forbidding the next
choice; the best of each part goes into a priority queue, and each popped solution is
partitioned in turn. Here the choices are the images of the visible observed nodes in BFS
order, and the best of a part is found exactly from the memo of the dynamic programme
(:class:`graphs._match_programme.Problem`).

References
----------
.. [Lawler72] E. L. Lawler, "A procedure for computing the K best solutions to discrete
   optimization problems and its application to the shortest path problem", Management
   Science 18(7):401–405, 1972.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterator, Mapping

from graphs._match_groups import SortedParts
from graphs._match_programme import BIG, ChildChoice, Problem, Solution, assign

__all__ = ["k_best", "partitions"]

#: One part of the partition: (cost of its best, how to build it, position m, images banned at m).
Part = tuple[float, Callable[[], Solution], int, frozenset[str]]


def k_best(problem: Problem, best: Solution, scale: float, k: int) -> Iterator[Solution]:
    """Lawler–Murty partitioning over the node map, in order of cost ([Lawler72]_).

    The solutions other than S = [(g1, t1), …, (gn, tn)] (observed BFS order)
    fall into parts: g1 ↦ t1 forbidden; g1 ↦ t1 forced and g2 ↦ t2 forbidden; …
    The best of each part is found exactly by :func:`partitions`.
    """
    counter = 0
    heap: list[tuple[float, int, Callable[[], Solution], int, frozenset[str]]] = [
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
        for cost, child, m, banned in partitions(problem, solution, start, inherited, scale):
            counter += 1
            heapq.heappush(heap, (cost, counter, child, m, banned))


def partitions(
    problem: Problem, solution: Solution, start: int, inherited: frozenset[str], scale: float
) -> Iterator[Part]:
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
    position = {g: i for i, g in enumerate(problem.order)}
    sorted_parts = SortedParts(problem, solution, position, scale)
    for m in range(start, len(problem.order)):
        g = problem.order[m]
        if g not in solution.states:
            continue
        banned = frozenset({solution.states[g][1]}) | (inherited if m == start else frozenset())
        if m == 0:
            found = problem.best_root(scale, exclude=banned)
            if found is not None:
                yield found.cost, _constant(found), 0, banned
            continue
        parent = problem.parent[g]
        assert parent is not None
        if sorted_parts.covers(parent, g):
            part = sorted_parts.part(parent, g, banned, first=m == start)
        else:
            part = _reassign(problem, solution, parent, g, banned, position, scale)
        if part is not None:
            yield part[0], part[1], m, banned


def _choice_cost(problem: Problem, choice: ChildChoice, scale: float) -> float:
    """What one child choice costs: its chain's blocks plus its (optimal) sub-tree."""
    below, _ = problem.entry(choice.far, choice.target, choice.via, scale)
    return sum(b.cost for b in choice.blocks) + below


def _reassign(
    problem: Problem,
    solution: Solution,
    parent: str,
    g: str,
    banned: frozenset[str],
    position: Mapping[str, int],
    scale: float,
) -> tuple[float, Callable[[], Solution]] | None:
    """The best of part m: ``parent``'s children from ``g`` on re-assigned, ``g`` off ``banned``."""
    _, t, via_id = solution.states[parent]
    via = None if via_id is None else problem.design.topology.segment(via_id)
    kids = problem.children(parent)
    old = solution.choices[parent]
    by_far = {c.far: c for c in old}
    forced = {i for i, (_, far) in enumerate(kids) if position[far] < position[g]}
    taken = {by_far[kids[i][1]].branch for i in forced}
    free_rows = [i for i in range(len(kids)) if i not in forced]
    free_cols = [b for b in problem.branches(t, via) if b.id not in taken]
    if problem.full and len(free_rows) != len(free_cols):
        return None
    options = [
        [
            problem.best_path(
                kids[i][0], kids[i][1], t, b, scale, banned if kids[i][1] == g else frozenset()
            )
            for b in free_cols
        ]
        for i in free_rows
    ]
    value, picked = assign(options)
    if value >= BIG:
        return None
    # What the re-assigned rows cost in ``solution``: their chains plus their
    # sub-trees, which are free (hence optimal) there.
    before = sum(_choice_cost(problem, by_far[kids[i][1]], scale) for i in free_rows)

    def build() -> Solution:
        states = dict(solution.states)
        choices = dict(solution.choices)
        new = {c.far: c for c in old}
        for choice in picked:
            new[choice.far] = choice
            problem.unfold((choice.far, choice.target, choice.via.id), scale, states, choices)
        choices[parent] = tuple(new[far] for _, far in kids)
        return Solution(solution.cost - before + value, problem.ordered(states), choices)

    return solution.cost - before + value, build


def _constant(solution: Solution) -> Callable[[], Solution]:
    """A builder that returns an already made solution."""
    return lambda: solution
