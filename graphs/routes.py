"""DLO route search over a restricted undirected graph (Algorithm 1 of [CVF-DLO]_).

The graph is abstract: its nodes are *path ends* (any hashable ids), each DLO
path is a "solid" edge between its two ends, and each *End Pair* found at an
intersection is a "dashed" connection edge between two ends. Ends that lie at
no intersection are *free* (the paper's isolated endpoints, red in its Fig. 5a):
routes start and stop there. A path with no ends (a closed loop) is its own
route.

A route starts at a free end, walks its path (solid) to the other end, then
alternates a connection (dashed) and a path (solid) until it reaches another
free end. A path may be traversed more than once in one route (a knot or a
loop-back), but each connection at most once (Algorithm 1 keeps the End Pairs
of the current branch in ``traversed`` and removes them on backtracking).
Every route is found twice, once from each end; only one direction is kept.

For unbranched images the paper then scores each route by colour consistency,
C_R = 100·C_H,ends + C_H,avg (Eq. 11), and keeps the most consistent route of
each starting endpoint, the longer of two equal C_R (:func:`select_routes`).
For branched harnesses it keeps every candidate route, since routes share
trunks: use :func:`iter_routes` alone.

Nothing here reads images: colours, lengths and costs come in as numbers.

References
----------
.. [CVF-DLO] CVF-DLO: Cross-Visual-Field Branched Deformable Linear Objects
   Route Estimation, Section III-C, Algorithm 1, Eqs. 2–4 and 11, Table I.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from schemas.errors import InvalidGraph, SolutionSpaceTooLarge

__all__ = [
    "DEFAULT_LIMIT",
    "DEFAULT_MAX_STEPS",
    "Connection",
    "Route",
    "RouteCost",
    "RouteGraph",
    "consistency_cost",
    "count_routes",
    "hsv_cost",
    "iter_routes",
    "route_consistency",
    "select_routes",
]

#: Default for ``iter_routes(limit=...)``: the most routes returned.
DEFAULT_LIMIT = 10_000
#: Default for ``iter_routes(max_steps=...)``: the most search steps taken.
DEFAULT_MAX_STEPS = 1_000_000

#: An HSV colour ``(hue, sat, val)``: hue in radians, saturation and value in [0, 1].
HSV = tuple[float, float, float]

Unpaired = Literal["dead", "free", "error"]
Rule = Literal["per_endpoint", "exclusive"]


@dataclass(frozen=True, slots=True)
class Connection:
    """One End Pair: a dashed edge between two ends at an intersection.

    ``cost`` is the pairing cost C_P (Eq. 7) that chose the pair; it is carried
    along for the caller and plays no part in the search or in Eq. 11.
    """

    a: Hashable
    b: Hashable
    cost: float = 0.0


@dataclass(frozen=True, slots=True)
class RouteGraph:
    """The restricted undirected graph of Algorithm 1 of [CVF-DLO]_.

    Parameters
    ----------
    paths : Mapping[path id, (end, end)]
        Every open path and its two ends. An end belongs to exactly one path.
    connections : sequence of Connection or (end, end) or (end, end, cost)
        The End Pairs. An end may be in several (a bifurcation pairs the trunk
        end with each branch end); a free end is in none.
    free_ends : iterable of end
        The isolated endpoints, where routes start and stop.
    closed_paths : iterable of path id
        Paths with no ends (closed loops); each is a route of its own.

    Raises
    ------
    InvalidGraph
        Naming the offending element (``paths[P]``, ``connections[i]``,
        ``free_ends``, ``closed_paths``) when an end is on two paths or both
        ends of a path coincide, a connection names an unknown end, joins an
        end to itself, repeats an earlier one or touches a free end, a free end
        is on no path, or a closed path is also an open one.
    """

    paths: Mapping[Any, tuple[Hashable, Hashable]]
    connections: tuple[Connection, ...] = ()
    free_ends: frozenset[Hashable] = field(default_factory=frozenset)
    closed_paths: tuple[Hashable, ...] = ()

    def __post_init__(self) -> None:
        paths = dict(self.paths)
        conns = tuple(_connection(c, i) for i, c in enumerate(self.connections))
        free = frozenset(self.free_ends)
        closed = tuple(dict.fromkeys(self.closed_paths))
        object.__setattr__(self, "paths", paths)
        object.__setattr__(self, "connections", conns)
        object.__setattr__(self, "free_ends", free)
        object.__setattr__(self, "closed_paths", closed)
        _validate(self)


@dataclass(frozen=True, slots=True)
class Route:
    """One route of Algorithm 1 of [CVF-DLO]_.

    ``ends`` is the sequence of ends visited, as the paper writes routes in
    Table I: ``ends[0]`` and ``ends[-1]`` are free ends, ``ends[2k]`` →
    ``ends[2k+1]`` walks ``paths[k]`` and ``ends[2k+1]`` → ``ends[2k+2]``
    crosses ``graph.connections[connections[k]]``. A closed loop has no ends,
    one path and no connections.
    """

    ends: tuple[Hashable, ...]
    paths: tuple[Hashable, ...]
    connections: tuple[int, ...]

    @property
    def closed(self) -> bool:
        """True for a closed loop (a path with no ends)."""
        return not self.ends

    @property
    def start(self) -> Hashable | None:
        """The free end the route starts at (``None`` for a closed loop)."""
        return self.ends[0] if self.ends else None

    @property
    def stop(self) -> Hashable | None:
        """The free end the route stops at (``None`` for a closed loop)."""
        return self.ends[-1] if self.ends else None


@dataclass(frozen=True, slots=True)
class RouteCost:
    """The route consistency cost of Eq. 11 of [CVF-DLO]_ and its two terms."""

    c_h_ends: float
    c_h_avg: float
    c_r: float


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

    Raises
    ------
    SolutionSpaceTooLarge
        If the search needs more than ``max_steps`` steps.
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
    """C_H,ends, C_H,avg and C_R of one route (Section III-C, Eq. 11 of [CVF-DLO]_).

    Parameters
    ----------
    route : Route
        A route of :func:`iter_routes`.
    end_colours : Mapping[end, HSV]
        Colour at each free end (the paper: HSV of the endpoint pixel).
    path_colours : Mapping[path id, HSV]
        Colour at the midpoint of each path.
    colour_cost : callable, optional
        C_H of two colours; :func:`hsv_cost` (Eq. 4) by default.
    weight : float, optional
        The weight of C_H,ends in Eq. 11 (100 in the paper).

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
    """Choose the routes of an unbranched image by C_R (Section III-C of [CVF-DLO]_).

    Parameters
    ----------
    routes : sequence of Route
        Candidate routes (e.g. all of :func:`iter_routes`).
    costs : sequence of float
        C_R (Eq. 11) of each route, aligned with ``routes``.
    rule : {"per_endpoint", "exclusive"}, optional
        ``"per_endpoint"`` is the paper's rule: for each starting endpoint,
        the route with the least C_R among the routes that start or stop there,
        the longer of two with equal C_R. ``"exclusive"`` makes that rule
        consistent: routes are taken greedily by increasing C_R (longer first
        on ties) and a route is kept only if neither of its free ends is
        already on a kept route, so each cable end belongs to one route.
        Paths are *not* exclusive in either rule: in the paper's Table I the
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


def _connection(c: object, i: int) -> Connection:
    if isinstance(c, Connection):
        return c
    if isinstance(c, tuple | list) and len(c) in (2, 3):
        cost = float(c[2]) if len(c) == 3 else 0.0
        return Connection(c[0], c[1], cost)
    raise InvalidGraph(
        f"a connection is (end, end) or (end, end, cost), got {c!r}", field=f"connections[{i}]"
    )


def _validate(graph: RouteGraph) -> None:
    owner: dict[Hashable, Hashable] = {}
    for pid, pair in graph.paths.items():
        if len(pair) != 2:
            raise InvalidGraph(
                f"path {pid!r} needs two ends, got {pair!r}", field=f"paths[{pid!r}]"
            )
        a, b = pair
        if a == b:
            raise InvalidGraph(f"both ends of path {pid!r} are {a!r}", field=f"paths[{pid!r}]")
        for e in pair:
            if e in owner:
                raise InvalidGraph(
                    f"end {e!r} is on path {owner[e]!r} and on path {pid!r}",
                    field=f"paths[{pid!r}]",
                )
            owner[e] = pid
    seen: dict[frozenset[Hashable], int] = {}
    for i, c in enumerate(graph.connections):
        where = f"connections[{i}]"
        for e in (c.a, c.b):
            if e not in owner:
                raise InvalidGraph(f"connection {i} names unknown end {e!r}", field=where)
            if e in graph.free_ends:
                raise InvalidGraph(
                    f"connection {i} touches free end {e!r}; a free end is at no intersection",
                    field=where,
                )
        if c.a == c.b:
            raise InvalidGraph(f"connection {i} joins end {c.a!r} to itself", field=where)
        key = frozenset((c.a, c.b))
        if key in seen:
            raise InvalidGraph(
                f"connection {i} repeats connection {seen[key]} ({c.a!r}, {c.b!r})", field=where
            )
        seen[key] = i
    for e in graph.free_ends:
        if e not in owner:
            raise InvalidGraph(f"free end {e!r} is on no path", field="free_ends")
    for pid in graph.closed_paths:
        if pid in graph.paths:
            raise InvalidGraph(
                f"path {pid!r} is both closed and open (it has ends)", field="closed_paths"
            )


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
