"""DLO route search over a restricted undirected graph ([CVF-DLO]_ §III-C, Algorithm 1).

The graph is abstract: its nodes are *path ends* (any hashable ids), each DLO
path is a "solid" edge between its two ends, and each *End Pair* found at an
intersection is a "dashed" connection edge between two ends. Ends that lie at
no intersection are *free* (the isolated endpoints of [CVF-DLO]_, red in Fig. 5a):
routes start and stop there. A path with no ends (a closed loop) is its own
route.

A route starts at a free end, walks its path (solid) to the other end, then
alternates a connection (dashed) and a path (solid) until it reaches another
free end. A path may be traversed more than once in one route (a knot or a
loop-back), but each connection at most once (Algorithm 1 keeps the End Pairs
of the current branch in ``traversed`` and removes them on backtracking).
Every route is found twice, once from each end; only one direction is kept.

For unbranched images [CVF-DLO]_ then scores each route by colour consistency,
C_R = 100·C_H,ends + C_H,avg (Eq. 11, with C_H of Eqs. 2–4), and keeps the most
consistent route of each starting endpoint, the longer of two equal C_R (:func:`select_routes`).
For branched harnesses it keeps every candidate route, since routes share
trunks: use :func:`iter_routes` alone.

Nothing here reads images: colours, lengths and costs come in as numbers.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from graphs.route_graph import (
    DEFAULT_LIMIT,
    DEFAULT_MAX_STEPS,
    HSV,
    Connection,
    Route,
    RouteCost,
    RouteGraph,
    Rule,
    Unpaired,
)
from schemas.errors import InvalidGraph, SolutionSpaceTooLarge

__all__ = [
    "DEFAULT_LIMIT",
    "DEFAULT_MAX_STEPS",
    "HSV",
    "Connection",
    "Route",
    "RouteCost",
    "RouteGraph",
    "Rule",
    "Unpaired",
    "consistency_cost",
    "count_routes",
    "hsv_cost",
    "iter_routes",
    "route_consistency",
    "select_routes",
]


def iter_routes(
    graph: RouteGraph,
    *,
    limit: int = DEFAULT_LIMIT,
    max_steps: int = DEFAULT_MAX_STEPS,
    unpaired: Unpaired = "dead",
) -> Iterator[Route]:
    """Enumerate every route of the graph (Algorithm 1 of [CVF-DLO]_).

    Parameters
    ----------
    graph : RouteGraph
        Paths, End Pairs, free ends and closed loops.
    limit : int, optional
        The most routes the caller is prepared to receive.
    max_steps : int, optional
        The most connections the depth-first search may cross in all; bounds
        the time spent even where few routes come out of many dead ends.
    unpaired : {"dead", "free", "error"}, optional
        What an end that is neither free nor in any End Pair is. ``"dead"``
        (Algorithm 1 as printed: its ``PairEnds`` is empty, so no route passes
        it), ``"free"`` (a route may stop there, as at a free end), or
        ``"error"`` (raise :class:`InvalidGraph`).

    Returns
    -------
    Iterator[Route]
        Each route once, in a fixed order: open routes by starting free end,
        in the order of ``graph.paths`` (``end_a`` before ``end_b``), then by
        the order of ``graph.connections`` at each intersection; of a route and
        its reverse, the one whose end sequence comes first in that end order
        is kept. Closed loops follow, in the order of ``graph.closed_paths``.

    Raises
    ------
    ValueError
        If ``limit`` or ``max_steps`` is negative, or ``unpaired`` unknown.
    SolutionSpaceTooLarge
        If there are more than ``limit`` routes or the search needs more than
        ``max_steps`` steps (raised by this call, before anything is yielded).
    InvalidGraph
        With ``unpaired="error"``, naming the first unpaired end.

    Notes
    -----
    The search is Algorithm 1's depth-first search, written as one explicit
    stack (no recursion, any depth): ``traversed`` becomes a flag per
    connection set while it is on the current branch. It is exponential in the
    worst case (every bifurcation multiplies the routes), hence the limits.
    """
    if limit < 0 or max_steps < 0:
        raise ValueError(f"limit and max_steps must be >= 0, got {limit} and {max_steps}")
    index = _index(graph, unpaired=unpaired)
    routes: list[Route] = []
    for route in _search(graph, index, max_steps=max_steps):
        if len(routes) == limit:
            raise SolutionSpaceTooLarge(
                f"the graph has more than {limit} routes (the one past the limit starts at "
                f"free end {route.start!r}); raise the limit or split the graph",
                field="connections",
            )
        routes.append(route)
    return iter(routes)


def count_routes(
    graph: RouteGraph, *, max_steps: int = DEFAULT_MAX_STEPS, unpaired: Unpaired = "dead"
) -> int:
    """Count the routes of Algorithm 1 of [CVF-DLO]_ without keeping them.

    No closed form exists (the one-use rule on connections makes the count
    depend on the whole branch), so this runs the same search as
    :func:`iter_routes` and takes the same ``max_steps`` and ``unpaired``.

    Parameters
    ----------
    graph : RouteGraph
        Paths, End Pairs, free ends and closed loops.
    max_steps : int, optional
        The most connections the depth-first search may cross in all.
    unpaired : {"dead", "free", "error"}, optional
        What an end that is neither free nor in any End Pair is (see :func:`iter_routes`).

    Returns
    -------
    int
        The number of routes :func:`iter_routes` would yield, closed loops included.

    Raises
    ------
    ValueError
        If ``max_steps`` is negative, or ``unpaired`` unknown.
    SolutionSpaceTooLarge
        If the search needs more than ``max_steps`` steps.
    InvalidGraph
        With ``unpaired="error"``, naming the first unpaired end.
    """
    if max_steps < 0:
        raise ValueError(f"max_steps must be >= 0, got {max_steps}")
    index = _index(graph, unpaired=unpaired)
    return sum(1 for _ in _search(graph, index, max_steps=max_steps))


def hsv_cost(a: HSV, b: HSV) -> float:
    """HSV cost C_H of two colours (Eqs. 2–4 of [CVF-DLO]_).

    Each ``(hue, sat, val)`` (hue in radians, saturation and value in [0, 1])
    becomes the point ``(val, sat·cos hue, sat·sin hue)`` of Eq. 2; C_H is half
    their Euclidean distance. As printed, Eq. 2 is a cylinder, not the cone of
    the text, so C_H lies in [0, √5/2]. Shared by the pairing (``perception``).

    Parameters
    ----------
    a, b : (float, float, float)
        Colours as ``(hue, sat, val)``: hue in radians, saturation and value in [0, 1].

    Returns
    -------
    float
        C_H of Eq. 4, in [0, √5/2].

    Examples
    --------
    >>> hsv_cost((0.0, 1.0, 1.0), (math.pi, 1.0, 1.0))
    1.0
    """
    pa = (a[2], a[1] * math.cos(a[0]), a[1] * math.sin(a[0]))
    pb = (b[2], b[1] * math.cos(b[0]), b[1] * math.sin(b[0]))
    return math.dist(pa, pb) / 2.0


def consistency_cost(c_h_ends: float, c_h_avg: float, *, weight: float = 100.0) -> float:
    """Route consistency cost C_R = 100·C_H,ends + C_H,avg (Eq. 11 of [CVF-DLO]_).

    The large ``weight`` makes C_H,ends decide first (routes whose two ends
    differ in colour are filtered out) and C_H,avg break what remains.

    Parameters
    ----------
    c_h_ends : float
        C_H of the colours at the route's two free ends.
    c_h_avg : float
        The mean C_H between the first path's midpoint and the other paths' midpoints.
    weight : float, optional
        The weight of C_H,ends (100 in [CVF-DLO]_).

    Returns
    -------
    float
        C_R of Eq. 11.

    Examples
    --------
    >>> round(consistency_cost(0.044, 0.405), 3)
    4.805
    """
    return weight * c_h_ends + c_h_avg


def route_consistency(
    route: Route,
    *,
    end_colours: Mapping[Any, HSV],
    path_colours: Mapping[Any, HSV],
    colour_cost: Callable[[HSV, HSV], float] = hsv_cost,
    weight: float = 100.0,
) -> RouteCost:
    """C_H,ends, C_H,avg and C_R of one route ([CVF-DLO]_ §III-C, Eq. 11).

    Parameters
    ----------
    route : Route
        A route of :func:`iter_routes`.
    end_colours : Mapping[end, HSV]
        Colour at each free end ([CVF-DLO]_: HSV of the endpoint pixel).
    path_colours : Mapping[path id, HSV]
        Colour at the midpoint of each path.
    colour_cost : callable, optional
        C_H of two colours; :func:`hsv_cost` (Eq. 4) by default.
    weight : float, optional
        The weight of C_H,ends in Eq. 11 (100 in [CVF-DLO]_).

    Returns
    -------
    RouteCost
        C_H,ends = C_H(start, stop); C_H,avg = the mean C_H between the first
        path's midpoint and each *other distinct* path's midpoint (a path met
        twice is one physical segment, counted once; 0 for a one-path route);
        C_R by Eq. 11. A closed loop has C_H,ends = 0.

    Raises
    ------
    InvalidGraph
        If a colour is missing, naming the end or path.
    """
    if route.closed:
        c_ends = 0.0
    else:
        start, stop = (
            _colour(end_colours, route.start, "end_colours"),
            _colour(end_colours, route.stop, "end_colours"),
        )
        c_ends = colour_cost(start, stop)
    first = _colour(path_colours, route.paths[0], "path_colours")
    others = [p for p in dict.fromkeys(route.paths) if p != route.paths[0]]
    c_avg = (
        sum(colour_cost(first, _colour(path_colours, p, "path_colours")) for p in others)
        / len(others)
        if others
        else 0.0
    )
    return RouteCost(c_ends, c_avg, consistency_cost(c_ends, c_avg, weight=weight))


def select_routes(
    routes: Sequence[Route],
    costs: Sequence[float],
    *,
    rule: Rule = "per_endpoint",
    lengths: Mapping[Any, float] | None = None,
) -> tuple[Route, ...]:
    """Choose the routes of an unbranched image by C_R ([CVF-DLO]_ §III-C, Eq. 11).

    Parameters
    ----------
    routes : sequence of Route
        Candidate routes (e.g. all of :func:`iter_routes`).
    costs : sequence of float
        C_R (Eq. 11) of each route, aligned with ``routes``.
    rule : {"per_endpoint", "exclusive"}, optional
        ``"per_endpoint"`` is the rule of [CVF-DLO]_: for each starting endpoint,
        the route with the least C_R among the routes that start or stop there,
        the longer of two with equal C_R. ``"exclusive"`` makes that rule
        consistent: routes are taken greedily by increasing C_R (longer first
        on ties) and a route is kept only if neither of its free ends is
        already on a kept route, so each cable end belongs to one route.
        Paths are *not* exclusive in either rule: in Table I of [CVF-DLO]_ the
        two chosen cables share the long parallel paths 4–5 and 11–13.
    lengths : Mapping[path id, float], optional
        Length of each path, for the tie rule; a route's length is the sum
        over its path traversals. By default every path has length 1.

    Returns
    -------
    tuple of Route
        The chosen routes, in the order of ``routes``. Closed loops are always
        chosen. Do not use for branched harnesses, whose routes overlap: keep
        every candidate there.

    Raises
    ------
    ValueError
        If ``costs`` and ``routes`` differ in length, or ``rule`` is unknown.
    InvalidGraph
        If ``lengths`` lacks a path of a route, naming it.
    """
    if len(costs) != len(routes):
        raise ValueError(f"got {len(routes)} routes but {len(costs)} costs")
    if rule not in ("per_endpoint", "exclusive"):
        raise ValueError(f"rule must be 'per_endpoint' or 'exclusive', got {rule!r}")

    def length(route: Route) -> float:
        if lengths is None:
            return float(len(route.paths))
        return sum(_length(lengths, p) for p in route.paths)

    order = sorted(range(len(routes)), key=lambda i: (costs[i], -length(routes[i]), i))
    chosen = {i for i, r in enumerate(routes) if r.closed}
    taken: set[Hashable] = set()
    for i in order:
        route = routes[i]
        if route.closed:
            continue
        ends = {route.start, route.stop}
        if rule == "per_endpoint":
            if not ends <= taken:  # the best route of some endpoint not yet served
                chosen.add(i)
                taken |= ends
        elif not ends & taken:
            chosen.add(i)
            taken |= ends
    return tuple(routes[i] for i in sorted(chosen))


# --------------------------------------------------------------------------- private


@dataclass(frozen=True, slots=True)
class _Index:
    """Ends numbered 0..n-1 in path order, with what the search needs of each."""

    ends: tuple[Hashable, ...]
    other: tuple[int, ...]
    path: tuple[Hashable, ...]
    pairs: tuple[tuple[tuple[int, int], ...], ...]  # (connection index, other end)
    stop: tuple[bool, ...]
    start: tuple[int, ...]


def _index(graph: RouteGraph, *, unpaired: Unpaired) -> _Index:
    if unpaired not in ("dead", "free", "error"):
        raise ValueError(f"unpaired must be 'dead', 'free' or 'error', got {unpaired!r}")
    ends: list[Hashable] = []
    path: list[Hashable] = []
    for pid, (a, b) in graph.paths.items():
        ends += [a, b]
        path += [pid, pid]
    number = {e: k for k, e in enumerate(ends)}
    other = tuple(k ^ 1 for k in range(len(ends)))
    pairs: list[list[tuple[int, int]]] = [[] for _ in ends]
    for i, c in enumerate(graph.connections):
        x, y = number[c.a], number[c.b]
        pairs[x].append((i, y))
        pairs[y].append((i, x))
    stop = []
    for k, e in enumerate(ends):
        free = e in graph.free_ends
        if not free and not pairs[k]:
            if unpaired == "error":
                raise InvalidGraph(
                    f"end {e!r} of path {path[k]!r} is neither free nor in an End Pair",
                    field=f"paths[{path[k]!r}]",
                )
            free = unpaired == "free"
        stop.append(free)
    start = tuple(k for k in range(len(ends)) if stop[k])
    return _Index(
        tuple(ends), other, tuple(path), tuple(tuple(p) for p in pairs), tuple(stop), start
    )


def _search(graph: RouteGraph, ix: _Index, *, max_steps: int) -> Iterator[Route]:
    """Algorithm 1 as one explicit stack; yields each undirected route once."""
    used = [False] * len(graph.connections)
    steps = 0
    for s in ix.start:
        seq = [s, ix.other[s]]
        conns: list[int] = []
        if ix.stop[seq[-1]]:
            yield from _emit(ix, seq, conns)
            continue
        stack: list[Iterator[tuple[int, int]]] = [iter(ix.pairs[seq[-1]])]
        while stack:
            nxt = next(((ci, u) for ci, u in stack[-1] if not used[ci]), None)
            if nxt is None:  # GetPairEnd exhausted: back up over the connection into it
                stack.pop()
                if conns:
                    used[conns.pop()] = False
                    del seq[-2:]
                continue
            steps += 1
            if steps > max_steps:
                raise SolutionSpaceTooLarge(
                    f"the route search took more than {max_steps} steps (at free end "
                    f"{ix.ends[s]!r}); raise max_steps or split the graph",
                    field="connections",
                )
            ci, u = nxt
            used[ci] = True
            conns.append(ci)
            seq += [u, ix.other[u]]
            if ix.stop[seq[-1]]:  # GetPathEnd reached an isolated endpoint
                yield from _emit(ix, seq, conns)
                used[conns.pop()] = False
                del seq[-2:]
            else:
                stack.append(iter(ix.pairs[seq[-1]]))
    for pid in graph.closed_paths:
        yield Route((), (pid,), ())


def _emit(ix: _Index, seq: list[int], conns: list[int]) -> Iterator[Route]:
    # A route is found from both of its ends; keep the direction that reads first.
    if seq > seq[::-1]:
        return
    yield Route(
        tuple(ix.ends[k] for k in seq),
        tuple(ix.path[k] for k in seq[::2]),
        tuple(conns),
    )


def _colour(colours: Mapping[Any, HSV], key: Hashable, name: str) -> HSV:
    try:
        return colours[key]
    except KeyError:
        raise InvalidGraph(f"{name} has no entry for {key!r}", field=f"{name}[{key!r}]") from None


def _length(lengths: Mapping[Any, float], key: Hashable) -> float:
    try:
        return float(lengths[key])
    except KeyError:
        raise InvalidGraph(f"lengths has no entry for {key!r}", field=f"lengths[{key!r}]") from None
