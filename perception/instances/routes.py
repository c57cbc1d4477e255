"""From End Pairs to routes, shared by both methods: [CVF-DLO]_ §III-C.

The skeleton and its End Pairs become a :class:`~graphs.routes.RouteGraph` (each open path a
solid edge between its two ends, each End Pair a connection, the ends at no intersection free,
closed paths loops), whose routes :func:`~graphs.routes.iter_routes` enumerates (Algorithm 1)
or, where the solution space is too large, a greedy subset stands in. Each route is priced by
C_R (Eq. 11) from the colours of its ends and paths, and unbranched images keep the routes
Eq. 11's selection chooses. A route's centreline is its paths' pixels in walking order, joined
across each intersection disc by a straight line of pixels.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.routes import (
    DEFAULT_LIMIT,
    DEFAULT_MAX_STEPS,
    HSV,
    Connection,
    Route,
    RouteGraph,
    Rule,
    Unpaired,
    iter_routes,
    route_consistency,
    select_routes,
)
from perception.dlo.pairing import Pairing
from perception.dlo.skeleton import PathEnd, Skeleton
from perception.instances.cleanup import line_between
from perception.instances.end_matching import median_rows
from schemas.errors import SolutionSpaceTooLarge

__all__ = [
    "candidate_routes",
    "path_colours",
    "route_cost",
    "route_graph",
    "route_pixels",
    "selected_routes",
]


def route_graph(skeleton: Skeleton, pairings: tuple[Pairing, ...]) -> RouteGraph:
    """The route graph of §III-C: paths as solid edges, End Pairs as connections.

    Parameters
    ----------
    skeleton : Skeleton
        The skeleton the pairings were made on.
    pairings : tuple of Pairing
        The End Pairs of each intersection; a pair met twice (or of an end with itself) gives
        one connection (none).

    Returns
    -------
    RouteGraph
        Paths keyed by :attr:`Path.index`, ends :class:`PathEnd`; connections in pairing
        order.
    """
    paths = {p.index: (p.ends[0], p.ends[1]) for p in skeleton.paths if not p.closed}
    conns = []
    seen: set[frozenset[PathEnd]] = set()
    for pairing in pairings:
        for pair in pairing.pairs:
            key = frozenset((pair.end_a, pair.end_b))
            if pair.end_a != pair.end_b and key not in seen:
                seen.add(key)
                conns.append(Connection(pair.end_a, pair.end_b, pair.cost))
    free = frozenset(e for e in skeleton.ends if e.intersection is None)
    closed = tuple(p.index for p in skeleton.paths if p.closed)
    return RouteGraph(paths, tuple(conns), free, closed)


def candidate_routes(
    skeleton: Skeleton,
    graph: RouteGraph,
    pairings: tuple[Pairing, ...],
    *,
    limit: int = DEFAULT_LIMIT,
    max_steps: int = DEFAULT_MAX_STEPS,
    unpaired: Unpaired = "dead",
) -> list[Route]:
    """Every route of ``graph`` (Algorithm 1), or a greedy subset where there are too many.

    Parameters
    ----------
    skeleton : Skeleton
    graph : RouteGraph
        From :func:`route_graph` of ``skeleton`` and ``pairings``.
    pairings : tuple of Pairing
    limit, max_steps, unpaired
        As in :func:`~graphs.routes.iter_routes`.

    Returns
    -------
    list of Route
        In the search's order.

    Notes
    -----
    Where the route search exceeds ``limit`` routes or ``max_steps`` steps
    (:class:`~schemas.errors.SolutionSpaceTooLarge`), a greedy subset is used instead: from
    each free end, in end order, follow at each intersection the cheapest (C_P) End Pair not
    yet used on that route, until a free end, an end in no pair, or a repeat; routes found
    from both ends are kept once. Closed loops are routes of their own either way.
    """
    try:
        return list(iter_routes(graph, limit=limit, max_steps=max_steps, unpaired=unpaired))
    except SolutionSpaceTooLarge:
        return _greedy_routes(skeleton, graph, pairings)


def route_cost(
    route: Route, end_colours: Mapping[Hashable, HSV], path_colours: Mapping[int, HSV]
) -> float | None:
    """C_R of Eq. 11, or ``None`` where a colour is missing (an end in no feature map).

    Parameters
    ----------
    route : Route
    end_colours : mapping of PathEnd to HSV
        ``F_color`` of each end (:attr:`EndFeature.hsv`).
    path_colours : mapping of int to HSV
        The colour of each path (:func:`path_colours`).

    Returns
    -------
    float or None
    """
    try:
        return float(
            route_consistency(route, end_colours=end_colours, path_colours=path_colours).c_r
        )
    except Exception:  # a colour missing (an end in no feature map): leave it uncosted
        return None


def path_colours(skeleton: Skeleton, img: NDArray[np.uint8]) -> dict[int, HSV]:
    """Median HSV along each path, summarised in Eq. 2's Cartesian coordinates (circular hue).

    Parameters
    ----------
    skeleton : Skeleton
        With at least one path.
    img : (H, W, 3) ndarray of uint8
        The source image, BGR.

    Returns
    -------
    dict of int to HSV
        ``(hue, sat, val)`` of each :attr:`Path.index`: hue in radians in ``[0, 2π)``.
    """
    pixels = np.concatenate([p.pixels for p in skeleton.paths])
    bgr = img[pixels[:, 0], pixels[:, 1]].reshape(-1, 1, 3)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL).reshape(-1, 3).astype(np.float64)
    hue = hsv[:, 0] * (2.0 * math.pi / 256.0)
    sat, val = hsv[:, 1] / 255.0, hsv[:, 2] / 255.0
    xyz = np.stack([val, sat * np.cos(hue), sat * np.sin(hue)], axis=1)
    out: dict[int, HSV] = {}
    start = 0
    for p in skeleton.paths:
        v, x, y = median_rows(xyz[start : start + len(p)])
        start += len(p)
        out[p.index] = (float(math.atan2(y, x) % (2 * math.pi)), float(math.hypot(x, y)), float(v))
    return out


def selected_routes(
    skeleton: Skeleton, routes: list[Route], costs: list[float | None], rule: Rule
) -> set[int]:
    """Ids (``id(route)``) of the routes Eq. 11's selection keeps.

    Parameters
    ----------
    skeleton : Skeleton
        For the path lengths (pixels).
    routes : list of Route
    costs : list of float or None
        C_R of each route; an unpriced route costs infinity.
    rule : {"per_endpoint", "exclusive"}
        As in :func:`~graphs.routes.select_routes`.

    Returns
    -------
    set of int
    """
    lengths = {p.index: float(len(p)) for p in skeleton.paths}
    priced = [math.inf if c is None else c for c in costs]
    return set(map(id, select_routes(routes, priced, rule=rule, lengths=lengths)))


def route_pixels(skeleton: Skeleton, route: Route) -> tuple[NDArray[np.intp], tuple[int, ...]]:
    """A route's pixels in walking order (bridged across junctions) and its junctions.

    Parameters
    ----------
    skeleton : Skeleton
    route : Route
        Ends :class:`PathEnd`, paths :attr:`Path.index` values.

    Returns
    -------
    pixels : (N, 2) ndarray of intp
        ``(row, col)``, read-only; a closed path alone is walked round once.
    intersections : tuple of int
        The intersections the route passes, in order.
    """
    paths = skeleton.paths
    pieces: list[NDArray[np.intp]] = []
    inters: list[int] = []
    if route.closed and not route.connections:
        pixels = np.asarray(paths[int(route.paths[0])].pixels, dtype=np.intp)  # type: ignore[call-overload]
        pixels = pixels.copy()
    else:
        prev: NDArray[np.intp] | None = None
        for k in range(len(route.paths)):
            start = route.ends[2 * k] if route.ends else None
            if isinstance(start, PathEnd):
                px = paths[start.path].pixels
                px = px if start.side == 0 else px[::-1]
                if prev is not None and start.intersection is not None:
                    inters.append(start.intersection)
            else:
                px = paths[int(route.paths[k])].pixels  # type: ignore[call-overload]
            if prev is not None:
                pieces.append(line_between(prev[-1], px[0]))
            pieces.append(px)
            prev = px
        pixels = np.concatenate(pieces) if pieces else np.empty((0, 2), np.intp)
    pixels.setflags(write=False)
    return pixels, tuple(inters)


def _greedy_routes(
    skeleton: Skeleton, graph: RouteGraph, pairings: tuple[Pairing, ...]
) -> list[Route]:
    """One route per free end: follow the cheapest unused End Pair at each intersection."""
    other: dict[PathEnd, PathEnd] = {}
    for p in skeleton.paths:
        if not p.closed:
            other[p.ends[0]], other[p.ends[1]] = p.ends[1], p.ends[0]
    by_end: dict[Hashable, list[tuple[float, int, Hashable]]] = {}
    for k, c in enumerate(graph.connections):
        by_end.setdefault(c.a, []).append((c.cost, k, c.b))
        by_end.setdefault(c.b, []).append((c.cost, k, c.a))
    for options in by_end.values():
        options.sort(key=lambda t: (t[0], t[1]))
    routes: list[Route] = []
    seen: set[tuple[Hashable, ...]] = set()
    for start in (e for e in skeleton.ends if e in graph.free_ends):
        ends: list[Hashable] = [start]
        paths: list[Hashable] = []
        conns: list[int] = []
        end: PathEnd = start
        while True:
            far = other[end]
            ends.append(far)
            paths.append(far.path)
            if far in graph.free_ends:
                break
            step = next((t for t in by_end.get(far, []) if t[1] not in conns), None)
            if step is None:
                break
            conns.append(step[1])
            nxt = step[2]
            assert isinstance(nxt, PathEnd)
            ends.append(nxt)
            end = nxt
        key, rev = tuple(ends), tuple(reversed(ends))
        if key in seen or rev in seen:
            continue
        seen.add(key)
        routes.append(Route(key, tuple(paths), tuple(conns)))
    routes.extend(Route((), (p,), ()) for p in graph.closed_paths)
    return routes
