"""DLO instance segmentation: skeleton paths → End Pairs → routes → route masks (CVF-DLO §III).

:func:`segment_instances` runs the image-level pipeline of [CVF-DLO]_ end to end:

1. the mask is cleaned (:func:`perception.image.masks.clean_mask`, its defaults);
2. §III-A: :func:`~perception.dlo.skeleton.skeletonize_mask` gives paths, intersections and ends,
   :func:`~perception.dlo.pairing.pair_ends` the End Pairs of each intersection;
3. §III-C: a :class:`~graphs.routes.RouteGraph` is built — each open path a solid edge between
   its two :class:`~perception.dlo.skeleton.PathEnd` s, each End Pair a connection, the ends at no
   intersection free, closed paths loops — and :func:`~graphs.routes.iter_routes` enumerates
   the routes (Algorithm 1);
4. unbranched images (``branched=False``) keep, by :func:`~graphs.routes.select_routes`, the
   most consistent route of each endpoint by C_R (Eq. 11) with per-path colours (median HSV
   along the path); branched images keep every candidate (the paper's BWH protocol);
5. each route's pixels are its paths' pixels in walking order, joined across each
   intersection disc by a straight line of pixels, and its mask is drawn from them.

That is ``method="faithful"``. ``method="loom"`` (the default, :data:`LOOM_OPTIONS`; lengths in
cable widths, the same for every data set) keeps steps 1, 3 and 4 and changes the rest: spurs
and false junctions are resolved (:func:`~perception.instances.cleanup.simplify_skeleton`); free
ends facing each other across a gap of the mask, or facing a junction just beyond, are joined
(:func:`~perception.instances.cleanup.bridge_gaps`); End Pairs are the minimum-cost matching of each
junction's ends with a turn limit, leftovers attached
(:func:`~perception.instances.cleanup.match_ends`); in branched images the candidates that swap
between two cables running together are dropped where colour decides it
(:func:`~graphs.route_swaps.drop_swapped_routes`); chains of paths on no route (loops, knots closed
through junctions) become routes; route masks come from the mask itself
(:class:`~perception.instances.route_masks.ElementMasks`), and in unbranched images the pixels of a
crossing go to the cable whose colour they show. The observed graph is built on first access
of :attr:`Instances.graph`.

Route masks (the faithful, "distance-based" drawing)
----------------------------------------------------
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
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.route_swaps import drop_swapped_routes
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
from perception.dlo.pairing import Leftover, Pairing, end_features, pair_ends
from perception.dlo.skeleton import PathEnd, Skeleton, skeletonize_mask
from perception.image.clean import clean_mask_fast
from perception.image.io import InvalidImage
from perception.instances.cleanup import (
    bridge_gaps,
    end_directions,
    fast_end_features,
    line_between,
    match_ends,
    median_rows,
    simplify_skeleton,
)
from perception.instances.fork_lanes import split_fork_lanes
from perception.instances.route_masks import ElementMasks
from schemas.errors import SolutionSpaceTooLarge
from schemas.graph import ObservedGraphSpec, ObservedNode, ObservedSegment

__all__ = [
    "CROSSING_MERGE",
    "LOOM_OPTIONS",
    "METHODS",
    "Instances",
    "RouteInstance",
    "cable_width",
    "segment_instances",
]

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

Method = Literal["faithful", "loom"]
#: ``method=`` choices of :func:`segment_instances`.
METHODS: Final = ("faithful", "loom")

#: The options of ``method="loom"`` (lengths in cable widths, :func:`cable_width`), shared by
#: every data set; see :mod:`perception.instances.cleanup` and
#: :mod:`perception.instances.route_masks`.
LOOM_OPTIONS: Final[dict[str, Any]] = {
    "clean": True,  # run clean_mask first
    "crossing_merge": CROSSING_MERGE,  # unbranched images: junctions this close are one
    "spur_length": 1.0,  # spurs shorter than this are dropped
    "select_branched": False,  # branched: per-endpoint choice by C_R, + same-end routes
    "swap_ratio": 0.6,  # branched: drop swaps between cables running together (0: keep all)
    "single_width": 1.5,  # an end this much wider than the narrowest end is a bundle
    "fork_lanes": True,  # branched: near a fork each route keeps its own side of the trunk
    "max_gap": 8.0,  # free ends facing each other this close are joined (0: never)
    "top_contrast": 20.0,  # unbranched: a crossing goes to the cable on top if colours differ
    "junction_gap": 1.0,  # a free end this close to a junction's disc, facing it, joins it
    "gap_turn": 30.0,  # degrees: how far each path may turn from the chord across a gap
    "direction_length": 1.5,  # arc length of the end-direction window (at least `window`)
    "max_turn": 90.0,  # degrees: the sharpest turn an End Pair may make
    "unmatched_cost": 0.6,  # cost of leaving an end out of every pair
    "hue_weight": 1.0,  # weight of C_H in a pair's cost
    "leftover": "attach",  # an end left over also pairs with its best partner
    "limit": DEFAULT_LIMIT,  # iter_routes
    "max_steps": DEFAULT_MAX_STEPS,  # iter_routes
    "rule": "per_endpoint",  # select_routes (unbranched)
    "route_cost": "cr",  # unbranched: "cr" (Eq. 11) or "pairs" (sum of the End Pairs' costs)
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
        The route's two ends (:class:`~perception.dlo.skeleton.PathEnd`); ``()`` for a closed loop.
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
    graph_spec: ObservedGraphSpec | None = field(default=None, repr=False, compare=False)
    reason: str | None = None

    @property
    def graph(self) -> ObservedGraphSpec:
        """The observed 2-D graph, built from :attr:`skeleton` on first access.

        Built lazily because its polylines (every skeleton pixel as a list of floats) cost
        more than the route search on large images, and the routes do not need it.
        """
        if self.graph_spec is None:
            object.__setattr__(self, "graph_spec", _graph(self.skeleton))
        assert self.graph_spec is not None
        return self.graph_spec


def cable_width(mask: NDArray[np.bool_]) -> float:
    """Typical cable width (px) of a mask: 4 × the mean distance to the background.

    For a band of half-width r the mean distance of its pixels to the edge is r / 2, so
    this is 2r; it needs no skeleton, and thin specks barely move it.
    """
    import cv2

    box = _box(mask)
    if box is None:
        return 0.0
    sub = mask[box]  # the bounding box + 1 px of background: the same distances, cheaper
    distance = cv2.distanceTransform(sub.astype(np.uint8), cv2.DIST_L2, 5)
    return 4.0 * float(distance[sub].mean())


def _box(mask: NDArray[np.generic]) -> tuple[slice, slice] | None:
    """The mask's bounding box with a one-pixel margin (clipped to the image), or None."""
    fg: NDArray[np.generic]
    if mask.dtype == np.bool_ or mask.dtype == np.uint8:
        fg = mask.view(np.uint8)  # no copy: bool is one byte
    else:
        fg = (mask != 0).view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(np.ascontiguousarray(fg))
    if bw == 0:
        return None
    h, w = mask.shape
    return slice(max(y - 1, 0), min(y + bh + 1, h)), slice(max(x - 1, 0), min(x + bw + 1, w))


def _clean(mask: NDArray[np.generic]) -> NDArray[np.bool_]:
    """:func:`~perception.image.masks.clean_mask` on the bounding box only: the same result.

    Outside the box everything is background and reaches the image border, so the holes and
    specks :func:`clean_mask` finds are the same in the box with its one-pixel margin (which
    is background and touches the box's border) as in the whole image. The box is cleaned by
    :func:`~perception.image.clean.clean_mask_fast` (capped flood fills, the same pixels).
    """
    out = np.zeros(mask.shape, dtype=bool)
    box = _box(mask)
    if box is not None:
        out[box] = clean_mask_fast(mask[box])
    return out


def segment_instances(
    image_bgr: NDArray[np.uint8],
    mask: NDArray[np.generic],
    *,
    branched: bool = True,
    window: int = 10,
    method: Method = "loom",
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
        Half-size of the end window of §III-A (:func:`~perception.dlo.pairing.end_features`).
    method : {"faithful", "loom"}, optional
        ``"loom"`` (default, measured better on every set: ``docs/BENCHMARKS.md``): spurs
        dropped and false junctions resolved
        (:func:`~perception.instances.cleanup.simplify_skeleton`), End Pairs by minimum-cost
        matching with width-scaled directions (:func:`~perception.instances.cleanup.match_ends`),
        chains of paths on no route kept as routes (loops and knots), and route masks from the mask
        itself (:mod:`perception.instances.route_masks`); its options are :data:`LOOM_OPTIONS`.
        ``"faithful"``: the paper's pipeline as described here, options :data:`OPTIONS`.
    **options
        ``clean`` (bool, default True: :func:`~perception.image.masks.clean_mask` first),
        ``merge_dist``, ``min_spur_length`` (:func:`~perception.dlo.skeleton.skeletonize_mask`),
        ``crossing_merge`` (unbranched images: intersections closer than this many cable
        widths are one crossing, default :data:`CROSSING_MERGE`; 0 keeps the paper's KS),
        ``color_samples``, ``reducer`` (:func:`~perception.dlo.pairing.end_features`),
        ``leftover`` (:func:`~perception.dlo.pairing.pair_ends`; default ``"attach"`` when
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
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    known = OPTIONS if method == "faithful" else LOOM_OPTIONS
    unknown = set(options) - set(known)
    if unknown:
        raise TypeError(f"unknown option(s) {sorted(unknown)}; known: {sorted(known)}")
    opt = {**known, **options}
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
    fg = _clean(fg) if opt["clean"] else fg.astype(bool)
    if method == "loom":
        return _segment_loom(img, fg, branched=branched, window=window, opt=opt)
    merge = opt["merge_dist"]
    if merge is None and not branched and opt["crossing_merge"]:
        merge = max(1, round(float(opt["crossing_merge"]) * cable_width(fg)))
    skeleton = skeletonize_mask(fg, merge_dist=merge, min_spur_length=int(opt["min_spur_length"]))
    if not fg.any():
        return Instances((), skeleton, (), None, "empty mask")
    if not skeleton.paths:
        return Instances((), skeleton, (), None, "no skeleton")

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
        keep = _selected(skeleton, routes, costs, opt["rule"])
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
    return Instances(instances, skeleton, pairings, None, reason)


# ---------------------------------------------------------------------------------------------
# the loom method


def _segment_loom(
    img: NDArray[np.uint8],
    fg: NDArray[np.bool_],
    *,
    branched: bool,
    window: int,
    opt: Mapping[str, Any],
) -> Instances:
    """``method="loom"`` (see :func:`segment_instances`); ``fg`` is already cleaned."""
    distance = np.zeros(fg.shape, dtype=np.float32)
    box = _box(fg)
    if box is not None:  # one distance transform for the width and the skeleton
        distance[box] = cv2.distanceTransform(fg[box].astype(np.uint8), cv2.DIST_L2, 5)
    width = 4.0 * float(distance[fg].mean()) if box is not None else 0.0  # = cable_width
    merge = None
    if not branched and opt["crossing_merge"]:
        merge = max(1, round(float(opt["crossing_merge"]) * width))
    skeleton = skeletonize_mask(fg, merge_dist=merge, distance=distance)
    if not fg.any():
        return Instances((), skeleton, (), None, "empty mask")
    skeleton = simplify_skeleton(skeleton, spur_length=float(opt["spur_length"]) * width)
    if not skeleton.paths:
        return Instances((), skeleton, (), None, "no skeleton")
    length = max(window, round(float(opt["direction_length"]) * width))
    directions = end_directions(skeleton, length)
    if opt["max_gap"] or opt["junction_gap"]:
        skeleton = bridge_gaps(
            skeleton,
            directions,
            max_gap=float(opt["max_gap"]) * width,
            max_turn=float(opt["gap_turn"]),
            junction_gap=float(opt["junction_gap"]) * width,
        )
        directions = end_directions(skeleton, length)
    features = fast_end_features(skeleton, img, directions, window=window)
    leftover = opt["leftover"]
    pairings = match_ends(
        skeleton,
        features,
        img,
        max_turn=float(opt["max_turn"]),
        unmatched_cost=float(opt["unmatched_cost"]),
        hue_weight=float(opt["hue_weight"]),
        attach=leftover == "attach",
    )
    graph = _route_graph(skeleton, pairings)
    try:
        routes = list(iter_routes(graph, limit=opt["limit"], max_steps=opt["max_steps"]))
    except SolutionSpaceTooLarge:
        routes = _greedy_routes(skeleton, graph, pairings)
    path_colours = _path_colours(skeleton, img)
    end_colours: dict[Hashable, HSV] = {e: f.hsv for e, f in features.items()}
    if opt["route_cost"] == "pairs":
        conn_cost = [c.cost for c in graph.connections]
        costs: list[float | None] = [sum(conn_cost[k] for k in r.connections) for r in routes]
    else:
        costs = [_cost(r, end_colours, path_colours) for r in routes]
    elements = ElementMasks(skeleton, [(c.a, c.b) for c in graph.connections])
    if (not branched or opt["select_branched"]) and routes:
        keep = _selected(skeleton, routes, costs, opt["rule"])
        if branched:  # also every route between the same two ends as a chosen one
            pairs = {frozenset((r.start, r.stop)) for r in routes if id(r) in keep}
            keep |= {id(r) for r in routes if frozenset((r.start, r.stop)) in pairs}
            keep |= _cover(routes, costs, keep)
        kept = [(r, c) for r, c in zip(routes, costs, strict=True) if id(r) in keep]
    elif opt["swap_ratio"] and routes:  # branched: every candidate but the swaps
        single = _single_cable_ends(skeleton, routes, float(opt["single_width"]))
        chosen = drop_swapped_routes(routes, costs, single, ratio=float(opt["swap_ratio"]))
        kept = [(routes[i], costs[i]) for i in chosen]
    else:  # branched: every candidate (the paper's protocol)
        kept = list(zip(routes, costs, strict=True))
    kept += [(r, None) for r in _chains(skeleton, graph, {p for r, _ in kept for p in r.paths})]
    n = len(skeleton.paths)
    instances = []
    ids = [
        [int(p) for p in route.paths] + [n + k for k in route.connections]  # type: ignore[call-overload]
        for route, _ in kept
    ]
    if not branched and opt["top_contrast"] is not None:
        elements.give_crossings_to_top(
            img, _crossings(pairings, graph, kept, n), min_contrast=float(opt["top_contrast"])
        )
    masks = [elements.mask(e) for e in ids]
    if branched and opt["fork_lanes"]:
        masks = split_fork_lanes(skeleton, [r for r, _ in kept], masks, elements.pixels, width)
    for (route, cost), out in zip(kept, masks, strict=True):
        pixels, inters = _route_pixels(skeleton, route)
        out.setflags(write=False)
        ends = () if route.closed else (route.ends[0], route.ends[-1])
        instances.append(RouteInstance(pixels, out, ends, inters, cost, route.closed))
    reason = None if instances else "no route"
    return Instances(tuple(instances), skeleton, pairings, None, reason)


def _single_cable_ends(
    skeleton: Skeleton, routes: list[Route], single_width: float
) -> dict[Hashable, bool]:
    """Whether each route end carries one cable: its width is within ``single_width`` times
    the narrowest route end's (width: twice the median distance to the background over the
    third of its path next to the end)."""
    widths: dict[Hashable, float] = {}
    for route in routes:
        for end in () if route.closed else (route.start, route.stop):
            if end not in widths:
                assert isinstance(end, PathEnd)
                pixels = skeleton.paths[end.path].pixels
                span = max(3, len(pixels) // 3)
                near = pixels[:span] if end.side == 0 else pixels[-span:]
                widths[end] = 2.0 * float(np.median(skeleton.distance[near[:, 0], near[:, 1]]))
    if not widths:
        return {}
    narrowest = min(widths.values())
    return {end: w <= single_width * narrowest for end, w in widths.items()}


def _selected(
    skeleton: Skeleton, routes: list[Route], costs: list[float | None], rule: Any
) -> set[int]:
    """Ids of the routes Eq. 11's selection keeps (an unpriced route costs infinity)."""
    lengths = {p.index: float(len(p)) for p in skeleton.paths}
    priced = [math.inf if c is None else c for c in costs]
    return set(map(id, select_routes(routes, priced, rule=rule, lengths=lengths)))


def _chains(skeleton: Skeleton, graph: RouteGraph, used: set[Hashable]) -> list[Route]:
    """Routes for the paths on no route: chains of them joined by connections.

    A cable that closes on itself through junctions (a loop, a knot whose every end is
    paired) has no free end, so the route search never starts on it; neither does a chain
    whose ends are dead (an end in no pair). Each such chain, followed through the
    connections among the unused paths, is one route: closed where it comes back to its
    start. Closed paths not yet on a route are routes of their own.
    """
    by_end: dict[Hashable, list[tuple[int, Hashable]]] = {}
    for k, c in enumerate(graph.connections):
        if c.a.path not in used and c.b.path not in used:  # type: ignore[attr-defined]
            by_end.setdefault(c.a, []).append((k, c.b))
            by_end.setdefault(c.b, []).append((k, c.a))
    other: dict[PathEnd, PathEnd] = {}
    for p in skeleton.paths:
        if not p.closed:
            other[p.ends[0]], other[p.ends[1]] = p.ends[1], p.ends[0]
    done: set[int] = set(int(p) for p in used)  # type: ignore[call-overload]
    out: list[Route] = []
    for p in skeleton.paths:
        if p.index in done:
            continue
        if p.closed:
            done.add(p.index)
            out.append(Route((), (p.index,), ()))
            continue
        # walk back from p.ends[0] to the chain's start (or round to p: a closed chain)
        start, back, closed = p.ends[0], set(), False
        while True:
            step = next((t for t in by_end.get(start, []) if t[0] not in back), None)
            if step is None:
                break
            back.add(step[0])
            if step[1].path == p.index:  # type: ignore[attr-defined]
                closed, start = True, p.ends[0]
                break
            start = other[step[1]]  # type: ignore[index]
        ends: list[Hashable] = []
        paths: list[Hashable] = []
        conns: list[int] = []
        end: PathEnd = start
        while True:
            far = other[end]
            ends += [end, far]
            paths.append(far.path)
            done.add(far.path)
            step = next((t for t in by_end.get(far, []) if t[0] not in conns), None)
            if step is None:
                break
            nxt = step[1]
            assert isinstance(nxt, PathEnd)
            if nxt == start and closed:
                conns.append(step[0])
                break
            if nxt.path in done:
                break
            conns.append(step[0])
            end = nxt
        if closed:
            out.append(Route((), tuple(paths), tuple(conns)))
        else:
            out.append(Route(tuple(ends), tuple(paths), tuple(conns)))
    return out


def _cover(routes: list[Route], costs: list[float | None], keep: set[int]) -> set[int]:
    """Routes to add so that every path of a candidate route is on a chosen one.

    Greedy set cover: the candidate with the most paths on no chosen route, the cheapest of
    those (C_R) on ties, until none is left.
    """
    covered = {p for r in routes if id(r) in keep for p in r.paths}
    added: set[int] = set()
    while True:
        best, best_key = None, None
        for r, c in zip(routes, costs, strict=True):
            if id(r) in keep or id(r) in added:
                continue
            new = len(set(r.paths) - covered)
            if new == 0:
                continue
            key = (-new, math.inf if c is None else c)
            if best_key is None or key < best_key:
                best, best_key = r, key
        if best is None:
            return added
        added.add(id(best))
        covered |= set(best.paths)


def _crossings(
    pairings: tuple[Pairing, ...],
    graph: RouteGraph,
    kept: list[tuple[Route, float | None]],
    n_paths: int,
) -> list[tuple[int, int, list[int], list[int]]]:
    """The crossings of an unbranched image, for :meth:`ElementMasks.give_crossings_to_top`.

    A junction whose ends form exactly two End Pairs, each on a kept route: the two bridges
    (elements) and the paths of each pair's route (the cable's colour).
    """
    index = {frozenset((c.a, c.b)): k for k, c in enumerate(graph.connections)}
    route_of: dict[int, Route] = {}
    for route, _ in kept:
        for k in route.connections:
            route_of.setdefault(k, route)
    out = []
    for pairing in pairings:
        if len(pairing.pairs) != 2 or pairing.unpaired:
            continue
        ks = [index.get(frozenset((p.end_a, p.end_b))) for p in pairing.pairs]
        if any(k is None or k not in route_of for k in ks):
            continue
        ka, kb = ks
        assert ka is not None and kb is not None
        ra, rb = route_of[ka], route_of[kb]
        if ra is rb:  # a loop crossing itself: one colour
            continue
        out.append(
            (n_paths + ka, n_paths + kb, [int(p) for p in ra.paths], [int(p) for p in rb.paths])  # type: ignore[call-overload]
        )
    return out


def _route_pixels(skeleton: Skeleton, route: Route) -> tuple[NDArray[np.intp], tuple[int, ...]]:
    """A route's pixels in walking order (bridged across junctions) and its junctions."""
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
        v, x, y = median_rows(xyz[start : start + len(p)])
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
                    pieces.append(line_between(np.asarray(a), np.asarray(b)))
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


def _from(node: str) -> dict[str, Any]:
    return {"from": node}


def _graph(skeleton: Skeleton) -> ObservedGraphSpec:
    """The observed 2-D graph (see :class:`Instances`).

    Built with pydantic's ``model_construct``: every value is made here and meets the schema
    (non-empty ids, lengths ≥ 1, diameters > 0 or None), and validating the polylines of a
    large skeleton cost up to 5 ms an image; ``tests/perception/test_loom.py`` checks that
    validating the result changes nothing.
    """
    h, w = skeleton.shape
    nodes = [
        ObservedNode.model_construct(
            id=f"i{x.index}", position=[float(x.center[1]), float(x.center[0])]
        )
        for x in skeleton.intersections
    ]
    segments = []

    def node_of(end: PathEnd) -> str:
        if end.intersection is not None:
            return f"i{end.intersection}"
        name = f"e{end.path}_{end.side}"
        nodes.append(
            ObservedNode.model_construct(
                id=name, position=[float(end.pixel[1]), float(end.pixel[0])]
            )
        )
        return name

    for p in skeleton.paths:
        px = p.pixels
        if p.closed:
            a = b = f"l{p.index}"
            nodes.append(
                ObservedNode.model_construct(id=a, position=[float(px[0, 1]), float(px[0, 0])])
            )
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
            ObservedSegment.model_construct(
                id=f"p{p.index}",
                from_=a,
                to=b,
                length=max(length, 1.0),
                polyline=ring[:, ::-1].astype(np.float64).tolist(),
                diameter=2.0 * half if half > 0 else None,
                color=None,
                truncated=truncated,
                features={},
            )
        )
    return ObservedGraphSpec.model_construct(
        units="px", frame="image", nodes=nodes, segments=segments
    )
