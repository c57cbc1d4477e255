"""DLO instance segmentation: skeleton paths → End Pairs → routes → route masks (CVF-DLO §III).

:func:`segment_instances` runs the image-level pipeline of [CVF-DLO]_ end to end:

1. the mask is cleaned (:func:`perception.masks.clean_mask`, its defaults);
2. §III-A: :func:`~perception.skeleton.skeletonize_mask` gives paths, intersections and ends,
   :func:`~perception.pairing.pair_ends` the End Pairs of each intersection;
3. §III-C: a :class:`~graphs.routes.RouteGraph` is built — each open path a solid edge between
   its two :class:`~perception.skeleton.PathEnd` s, each End Pair a connection, the ends at no
   intersection free, closed paths loops — and :func:`~graphs.routes.iter_routes` enumerates
   the routes (Algorithm 1);
4. unbranched images (``branched=False``) keep, by :func:`~graphs.routes.select_routes`, the
   most consistent route of each endpoint by C_R (Eq. 11) with per-path colours (median HSV
   along the path); branched images keep every candidate (the paper's BWH protocol);
5. each route's pixels are its paths' pixels in walking order, joined across each
   intersection disc by a straight line of pixels, and its mask is drawn from them.

Route masks (the "distance-based" drawing)
------------------------------------------
One distance transform of the complement of the path pixels, with the label of the nearest
source pixel (:func:`cv2.distanceTransformWithLabels`, 5×5 chamfer L2, on the mask's bounding
box only; several times faster than :func:`scipy.ndimage.distance_transform_edt` with
indices, whose exact distances change nothing visible at cable widths) tells,
for every foreground pixel, its nearest path pixel. A route's mask is the foreground pixels
whose nearest path pixel lies on one of the route's paths and no farther from it than that
pixel's local half-width (the mask's distance transform there) + 1 px, plus, across each
intersection the route passes, a straight band from one path end to the next whose width is
twice the smaller half-width of the two ends, clipped to the foreground. This is the same as
drawing a disc of the local half-width at every route pixel, except that a foreground pixel
goes to the path it is nearest to (so two parallel touching cables split along their middle),
and it costs one EDT per image plus one table look-up per route instead of one disc per pixel.

References
----------
.. [CVF-DLO] CVF-DLO: cross-visual-field route estimation of branched DLOs (the seed paper
   ``000_960795ffa2cb823f``), §III-A, §III-C, Algorithm 1, Eq. 11.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass
from typing import Any, Final

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.routes import (
    DEFAULT_LIMIT,
    DEFAULT_MAX_STEPS,
    Connection,
    Route,
    RouteGraph,
    iter_routes,
    route_consistency,
    select_routes,
)
from perception.images import InvalidImage
from perception.masks import clean_mask
from perception.pairing import Leftover, Pairing, end_features, pair_ends
from perception.skeleton import PathEnd, Skeleton, skeletonize_mask
from schemas.errors import SolutionSpaceTooLarge
from schemas.graph import ObservedGraphSpec, ObservedNode, ObservedSegment

__all__ = ["CROSSING_MERGE", "Instances", "RouteInstance", "cable_width", "segment_instances"]

HSV = tuple[float, float, float]

#: Unbranched images: intersections closer than this many cable widths are one crossing.
#: Thinning turns a shallow crossing into two bifurcations joined by a short path, about
#: width / tan(angle / 2) apart; with no branch points in such an image, two nearby
#: intersections can only be one crossing, and pairing its four ends together resolves it
#: (CVF-DLO's fixed KS = max(W, H) // 200 only joins ones a few pixels apart).
CROSSING_MERGE: Final[float] = 2.5

#: The options :func:`segment_instances` accepts beyond its named parameters, with defaults.
OPTIONS: Final[dict[str, Any]] = {
    "clean": True,  # run clean_mask first
    "merge_dist": None,  # skeletonize_mask; None: KS, or crossing_merge × width if unbranched
    "crossing_merge": CROSSING_MERGE,  # unbranched images only (see segment_instances)
    "min_spur_length": 0,  # skeletonize_mask
    "color_samples": None,  # end_features
    "reducer": "median",  # end_features
    "leftover": None,  # pair_ends; None: "attach" when branched, else "unpaired"
    "unpaired": "dead",  # iter_routes
    "limit": DEFAULT_LIMIT,  # iter_routes
    "max_steps": DEFAULT_MAX_STEPS,  # iter_routes
    "rule": "per_endpoint",  # select_routes
    "orphans": True,  # paths on no route become routes of their own
}


@dataclass(frozen=True, slots=True)
class RouteInstance:
    """One DLO route found in an image.

    Attributes
    ----------
    pixels : (N, 2) ndarray of intp
        ``(row, col)``, ordered from one route end to the other (for a closed loop, round it);
        consecutive pixels are 8-neighbours, except where a path is met twice.
    mask : (H, W) ndarray of bool
        The route's pixels drawn with the local cable width (see the module notes).
    ends : tuple
        The route's two ends (:class:`~perception.skeleton.PathEnd`); ``()`` for a closed loop.
    intersections : tuple of int
        Indices in :attr:`Skeleton.intersections` of the intersections the route passes, in
        order (one may repeat).
    cost : float or None
        C_R of Eq. 11, where computed.
    closed : bool
        A closed loop.
    """

    pixels: NDArray[np.intp]
    mask: NDArray[np.bool_]
    ends: tuple[Any, ...]
    intersections: tuple[int, ...]
    cost: float | None
    closed: bool = False


@dataclass(frozen=True, slots=True)
class Instances:
    """Everything :func:`segment_instances` found in one image.

    Attributes
    ----------
    routes : tuple of RouteInstance
    skeleton : Skeleton
    pairings : tuple of Pairing
        The End Pairs of each intersection, in :attr:`Skeleton.intersections` order.
    graph : ObservedGraphSpec
        The observed 2-D graph in pixels (``units="px"``, ``frame="image"``): nodes are the
        free ends (``e{path}_{side}``), the intersections (``i{k}``) and one node per closed
        loop (``l{path}``, a segment from it to itself), positions ``(x, y) = (col, row)``;
        segments (``p{path}``) are the skeleton paths with their pixel length, polyline,
        diameter (twice the median half-width) and ``truncated`` where a free end touches the
        image border.
    reason : str or None
        Why there are no routes, when there are none (``"empty mask"``, ``"no skeleton"``,
        ``"no route"``).
    """

    routes: tuple[RouteInstance, ...]
    skeleton: Skeleton
    pairings: tuple[Pairing, ...]
    graph: ObservedGraphSpec
    reason: str | None = None


def cable_width(mask: NDArray[np.bool_]) -> float:
    """Typical cable width (px) of a mask: 4 × the mean distance to the background.

    For a band of half-width r the mean distance of its pixels to the edge is r / 2, so
    this is 2r; it needs no skeleton, and thin specks barely move it.
    """
    import cv2

    if not mask.any():
        return 0.0
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    return 4.0 * float(distance[mask].mean())


def segment_instances(
    image_bgr: NDArray[np.uint8],
    mask: NDArray[np.generic],
    *,
    branched: bool = True,
    window: int = 10,
    **options: Any,
) -> Instances:
    """DLO instances (routes) of one image from its cable mask ([CVF-DLO]_ §III-A, §III-C).

    Parameters
    ----------
    image_bgr : (H, W, 3) ndarray of uint8
        The source image, BGR.
    mask : (H, W) array_like
        The cable mask (non-zero = cable).
    branched : bool, optional
        A branched harness (default): keep every candidate route. ``False``: keep the most
        consistent route of each endpoint by C_R (Eq. 11), as the paper does on EWD and SBHC.
    window : int, optional
        Half-size of the end window of §III-A (:func:`~perception.pairing.end_features`).
    **options
        ``clean`` (bool, default True: :func:`~perception.masks.clean_mask` first),
        ``merge_dist``, ``min_spur_length`` (:func:`~perception.skeleton.skeletonize_mask`),
        ``crossing_merge`` (unbranched images: intersections closer than this many cable
        widths are one crossing, default :data:`CROSSING_MERGE`; 0 keeps the paper's KS),
        ``color_samples``, ``reducer`` (:func:`~perception.pairing.end_features`),
        ``leftover`` (:func:`~perception.pairing.pair_ends`; default ``"attach"`` when
        ``branched`` — so a route can go from a bifurcation's trunk into either branch —
        else ``"unpaired"``), ``unpaired``, ``limit``, ``max_steps``
        (:func:`~graphs.routes.iter_routes`), ``rule`` (:func:`~graphs.routes.select_routes`),
        ``orphans`` (default True: a path on no route — e.g. a cable that ends at a crossing,
        whose end the search treats as dead — becomes a route of its own).

    Returns
    -------
    Instances
        An empty mask or one with no skeleton gives no route and a ``reason``, never an error.

    Raises
    ------
    InvalidImage
        ``image_bgr`` is not ``(H, W, 3)`` uint8 or ``mask`` is not 2-D of the image's size
        (the message names both sizes).
    TypeError
        An unknown option.

    Notes
    -----
    Where the route search exceeds ``limit`` routes or ``max_steps`` steps
    (:class:`~schemas.errors.SolutionSpaceTooLarge`), a greedy subset is used instead: from
    each free end, in end order, follow at each intersection the cheapest (C_P) End Pair not
    yet used on that route, until a free end, an end in no pair, or a repeat; routes found
    from both ends are kept once. Closed loops are routes of their own either way.
    """
    unknown = set(options) - set(OPTIONS)
    if unknown:
        raise TypeError(f"unknown option(s) {sorted(unknown)}; known: {sorted(OPTIONS)}")
    opt = {**OPTIONS, **options}
    img = np.asarray(image_bgr)
    fg = np.asarray(mask)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InvalidImage(
            f"image must be (H, W, 3) uint8 BGR, got {img.dtype} {img.shape}", field="image"
        )
    if fg.ndim != 2 or fg.shape != img.shape[:2]:
        raise InvalidImage(
            f"mask size {tuple(fg.shape)} differs from image size {tuple(img.shape[:2])}",
            field="mask",
        )
    fg = clean_mask(fg) if opt["clean"] else fg.astype(bool)
    merge = opt["merge_dist"]
    if merge is None and not branched and opt["crossing_merge"]:
        merge = max(1, round(float(opt["crossing_merge"]) * cable_width(fg)))
    skeleton = skeletonize_mask(fg, merge_dist=merge, min_spur_length=int(opt["min_spur_length"]))
    if not fg.any():
        return Instances((), skeleton, (), _graph(skeleton), "empty mask")
    if not skeleton.paths:
        return Instances((), skeleton, (), _graph(skeleton), "no skeleton")

    features = end_features(
        skeleton,
        img,
        window=window,
        color_samples=opt["color_samples"],
        reducer=opt["reducer"],
    )
    leftover: Leftover = opt["leftover"] or ("attach" if branched else "unpaired")
    pairings = pair_ends(skeleton, img, leftover=leftover, features=features)
    graph = _route_graph(skeleton, pairings)
    try:
        routes = list(
            iter_routes(
                graph, limit=opt["limit"], max_steps=opt["max_steps"], unpaired=opt["unpaired"]
            )
        )
    except SolutionSpaceTooLarge:
        routes = _greedy_routes(skeleton, graph, pairings)

    path_colours = _path_colours(skeleton, img)
    end_colours: dict[Hashable, HSV] = {e: f.hsv for e, f in features.items()}
    costs = [_cost(r, end_colours, path_colours) for r in routes]
    if not branched and routes:
        lengths = {p.index: float(len(p)) for p in skeleton.paths}
        keep = set(
            map(
                id,
                select_routes(
                    routes,
                    [math.inf if c is None else c for c in costs],
                    rule=opt["rule"],
                    lengths=lengths,
                ),
            )
        )
        kept = [(r, c) for r, c in zip(routes, costs, strict=True) if id(r) in keep]
    else:
        kept = list(zip(routes, costs, strict=True))
    if opt["orphans"]:
        used = {p for r, _ in kept for p in r.paths}
        for path in skeleton.paths:
            if path.index not in used:
                route = (
                    Route((), (path.index,), ())
                    if path.closed
                    else Route(path.ends, (path.index,), ())
                )
                kept.append((route, _cost(route, end_colours, path_colours)))

    drawer = _Drawer(skeleton)
    instances = tuple(drawer.instance(r, c) for r, c in kept)
    reason = None if instances else "no route"
    return Instances(instances, skeleton, pairings, _graph(skeleton), reason)


# ---------------------------------------------------------------------------------------------
# graph and search


def _route_graph(skeleton: Skeleton, pairings: tuple[Pairing, ...]) -> RouteGraph:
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


def _cost(
    route: Route, end_colours: Mapping[Hashable, HSV], path_colours: Mapping[int, HSV]
) -> float | None:
    try:
        return float(
            route_consistency(route, end_colours=end_colours, path_colours=path_colours).c_r
        )
    except Exception:  # a colour missing (an end in no feature map): leave it uncosted
        return None


def _path_colours(skeleton: Skeleton, img: NDArray[np.uint8]) -> dict[int, HSV]:
    """Median HSV along each path, summarised in Eq. 2's Cartesian coordinates (circular hue)."""
    pixels = np.concatenate([p.pixels for p in skeleton.paths])
    bgr = img[pixels[:, 0], pixels[:, 1]].reshape(-1, 1, 3)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL).reshape(-1, 3).astype(np.float64)
    hue = hsv[:, 0] * (2.0 * math.pi / 256.0)
    sat, val = hsv[:, 1] / 255.0, hsv[:, 2] / 255.0
    xyz = np.stack([val, sat * np.cos(hue), sat * np.sin(hue)], axis=1)
    out: dict[int, HSV] = {}
    start = 0
    for p in skeleton.paths:
        v, x, y = np.median(xyz[start : start + len(p)], axis=0)
        start += len(p)
        out[p.index] = (float(math.atan2(y, x) % (2 * math.pi)), float(math.hypot(x, y)), float(v))
    return out


# ---------------------------------------------------------------------------------------------
# pixels and masks


class _Drawer:
    """The per-image state of the distance-based mask drawing (see the module notes)."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        h, w = skeleton.shape
        rows, cols = np.nonzero(skeleton.mask)
        self.r0, self.c0 = max(int(rows.min()) - 1, 0), max(int(cols.min()) - 1, 0)
        r1, c1 = min(int(rows.max()) + 2, h), min(int(cols.max()) + 2, w)
        fg = skeleton.mask[self.r0 : r1, self.c0 : c1]
        labels = np.full(fg.shape, -1, dtype=np.int32)
        for p in skeleton.paths:
            labels[p.pixels[:, 0] - self.r0, p.pixels[:, 1] - self.c0] = p.index
        # nearest path pixel of every pixel: OpenCV's 5×5 chamfer distance with a label per
        # source pixel (several times faster than scipy's exact EDT with indices; < 2 % error)
        src = (labels < 0).astype(np.uint8)
        dist, nearest = cv2.distanceTransformWithLabels(
            src, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
        )
        sr, sc = np.nonzero(labels >= 0)
        size = int(nearest.max()) + 1
        label_path = np.full(size, -1, dtype=np.int32)
        label_half = np.zeros(size, dtype=np.float32)
        label_path[nearest[sr, sc]] = labels[sr, sc]
        half = skeleton.distance[self.r0 : r1, self.c0 : c1]
        label_half[nearest[sr, sc]] = half[sr, sc]
        fr, fc = np.nonzero(fg)
        lab = nearest[fr, fc]
        near = dist[fr, fc] <= label_half[lab] + 1.0
        self.fg = fg
        self.fr, self.fc = fr[near], fc[near]
        self.label = label_path[lab[near]]
        self.n_paths = len(skeleton.paths)

    def instance(self, route: Route, cost: float | None) -> RouteInstance:
        sk = self.skeleton
        paths = sk.paths
        pieces: list[NDArray[np.intp]] = []
        bridges: list[tuple[tuple[int, int], tuple[int, int]]] = []  # (row, col) pairs
        inters: list[int] = []
        if route.closed:
            pixels = np.asarray(paths[int(route.paths[0])].pixels, dtype=np.intp)  # type: ignore[call-overload]
        else:
            prev: NDArray[np.intp] | None = None
            for k, pid in enumerate(route.paths):
                start = route.ends[2 * k]
                assert isinstance(start, PathEnd)
                px = paths[start.path].pixels
                px = px if start.side == 0 else px[::-1]
                if prev is not None:
                    a = (int(prev[-1, 0]), int(prev[-1, 1]))
                    b = (int(px[0, 0]), int(px[0, 1]))
                    pieces.append(_line(a, b))
                    bridges.append((a, b))
                    if start.intersection is not None:
                        inters.append(start.intersection)
                pieces.append(px)
                prev = px
                del pid
            pixels = np.concatenate(pieces) if pieces else np.empty((0, 2), np.intp)
        lut = np.zeros(self.n_paths, dtype=bool)
        lut[np.asarray(route.paths, dtype=np.intp)] = True
        crop = np.zeros(self.fg.shape, dtype=np.uint8)
        sel = lut[self.label]
        crop[self.fr[sel], self.fc[sel]] = 1
        for a, b in bridges:
            width = min(float(sk.distance[a]), float(sk.distance[b]))
            thick = max(2 * round(width), 1) + 1
            cv2.line(
                crop, (a[1] - self.c0, a[0] - self.r0), (b[1] - self.c0, b[0] - self.r0), 1, thick
            )
        out = np.zeros(sk.shape, dtype=bool)
        h, w = self.fg.shape
        out[self.r0 : self.r0 + h, self.c0 : self.c0 + w] = (crop > 0) & self.fg
        pixels.setflags(write=False)
        out.setflags(write=False)
        ends = () if route.closed else (route.ends[0], route.ends[-1])
        return RouteInstance(pixels, out, ends, tuple(inters), cost, route.closed)


def _line(a: tuple[int, int], b: tuple[int, int]) -> NDArray[np.intp]:
    """The pixels strictly between ``a`` and ``b`` on a straight 8-connected line."""
    n = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
    if n <= 1:
        return np.empty((0, 2), dtype=np.intp)
    t = np.arange(1, n) / n
    rows = np.rint(a[0] + t * (b[0] - a[0]))
    cols = np.rint(a[1] + t * (b[1] - a[1]))
    return np.stack([rows, cols], axis=1).astype(np.intp)


# ---------------------------------------------------------------------------------------------
# the observed graph


def _from(node: str) -> dict[str, Any]:
    return {"from": node}


def _graph(skeleton: Skeleton) -> ObservedGraphSpec:
    h, w = skeleton.shape
    nodes = [
        ObservedNode(id=f"i{x.index}", position=[float(x.center[1]), float(x.center[0])])
        for x in skeleton.intersections
    ]
    segments = []

    def node_of(end: PathEnd) -> str:
        if end.intersection is not None:
            return f"i{end.intersection}"
        name = f"e{end.path}_{end.side}"
        nodes.append(ObservedNode(id=name, position=[float(end.pixel[1]), float(end.pixel[0])]))
        return name

    for p in skeleton.paths:
        px = p.pixels
        if p.closed:
            a = b = f"l{p.index}"
            nodes.append(ObservedNode(id=a, position=[float(px[0, 1]), float(px[0, 0])]))
            ring = np.concatenate([px, px[:1]])
        else:
            a, b = node_of(p.ends[0]), node_of(p.ends[1])
            ring = px
        steps = np.diff(ring.astype(np.float64), axis=0)
        length = float(np.hypot(steps[:, 0], steps[:, 1]).sum()) if len(steps) else 0.0
        half = float(np.median(skeleton.distance[px[:, 0], px[:, 1]]))
        truncated = any(
            e.intersection is None and (e.pixel[0] in (0, h - 1) or e.pixel[1] in (0, w - 1))
            for e in p.ends
        )
        segments.append(
            ObservedSegment(
                id=f"p{p.index}",
                **_from(a),
                to=b,
                length=max(length, 1.0),
                polyline=ring[:, ::-1].astype(np.float64).tolist(),
                diameter=2.0 * half if half > 0 else None,
                truncated=truncated,
            )
        )
    return ObservedGraphSpec(units="px", frame="image", nodes=nodes, segments=segments)
