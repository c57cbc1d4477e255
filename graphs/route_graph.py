"""The data model of the route search of [CVF-DLO]_ §III-C: paths, End Pairs, routes.

:class:`RouteGraph` is Algorithm 1's restricted undirected graph, checked when it is made, so
the search (:mod:`graphs.routes`) and its callers in ``perception`` can take it as valid;
:class:`Route` and :class:`RouteCost` are what the search and the colour consistency of Eq. 11
return. Everything is re-exported by :mod:`graphs.routes`.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from schemas.errors import InvalidGraph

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
]

#: Default for ``iter_routes(limit=...)``: the most routes returned.
DEFAULT_LIMIT = 10_000
#: Default for ``iter_routes(max_steps=...)``: the most search steps taken.
DEFAULT_MAX_STEPS = 1_000_000

#: An HSV colour ``(hue, sat, val)``: hue in radians, saturation and value in [0, 1].
HSV = tuple[float, float, float]

#: What an end in no End Pair and not free is (see :func:`graphs.routes.iter_routes`).
Unpaired = Literal["dead", "free", "error"]
#: How Eq. 11 chooses routes (see :func:`graphs.routes.select_routes`).
Rule = Literal["per_endpoint", "exclusive"]


@dataclass(frozen=True, slots=True)
class Connection:
    """One End Pair: a dashed edge between two ends at an intersection.

    ``cost`` is the pairing cost C_P (Eq. 7 of [CVF-DLO]_) that chose the pair; it is carried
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

    ``ends`` is the sequence of ends visited, as [CVF-DLO]_ writes routes in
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
        """Whether the route is a closed loop.

        Returns
        -------
        bool
            True for a closed loop (a path with no ends).
        """
        return not self.ends

    @property
    def start(self) -> Hashable | None:
        """Where the route starts.

        Returns
        -------
        Hashable or None
            The free end the route starts at (``None`` for a closed loop).
        """
        return self.ends[0] if self.ends else None

    @property
    def stop(self) -> Hashable | None:
        """Where the route stops.

        Returns
        -------
        Hashable or None
            The free end the route stops at (``None`` for a closed loop).
        """
        return self.ends[-1] if self.ends else None


@dataclass(frozen=True, slots=True)
class RouteCost:
    """The route consistency cost of Eq. 11 of [CVF-DLO]_ and its two terms."""

    c_h_ends: float
    c_h_avg: float
    c_r: float


def _connection(c: object, i: int) -> Connection:
    """A :class:`Connection` from one, or from an ``(end, end[, cost])`` tuple."""
    if isinstance(c, Connection):
        return c
    if isinstance(c, tuple | list) and len(c) in (2, 3):
        cost = float(c[2]) if len(c) == 3 else 0.0
        return Connection(c[0], c[1], cost)
    raise InvalidGraph(
        f"a connection is (end, end) or (end, end, cost), got {c!r}", field=f"connections[{i}]"
    )


def _validate(graph: RouteGraph) -> None:
    """Raise :class:`InvalidGraph` for what :class:`RouteGraph` lists under Raises."""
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
