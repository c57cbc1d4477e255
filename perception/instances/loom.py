"""``method="loom"``: Loom's route estimation, measured better than the paper's on every set.

It keeps the frame of [CVF-DLO]_ §III-A, §III-C — skeleton, End Pairs, the route search of
Algorithm 1, C_R of Eq. 11 — and changes the steps where the faithful method
(:mod:`perception.instances.faithful`) loses routes, each a function of its own below. What a
junction is decides how steps 3 and 4 treat it: with ``branched="auto"`` (the default) each
junction is judged from the image a *crossing* of cables or a *bifurcation* of a harness
(:func:`~perception.instances.junctions.judge_junctions`), ``True`` makes every junction a
bifurcation and ``False`` every one a crossing, as the paper's one switch per data set did.

1. :func:`_skeleton`: one distance transform gives the cable width (every length of
   :class:`~perception.instances.options.LoomOptions` is in widths) and the skeleton; spurs and
   false junctions are resolved (:func:`~perception.instances.cleanup.simplify_skeleton`).
   With ``branched=False`` junctions closer than ``crossing_merge`` widths are one crossing;
2. :func:`_bridged`, :func:`_end_pairs`: free ends facing each other across a gap of the mask,
   or facing a junction just beyond, are joined (:func:`~perception.instances.cleanup.bridge_gaps`);
   with ``"auto"`` the junctions are judged here, the crossings that thinning split in two
   merged; End Pairs are the minimum-cost matching of each junction's ends with a turn limit,
   leftovers attached (:func:`~perception.instances.end_matching.match_ends`);
3. :func:`_kept_routes`: a route through crossings only is kept by Eq. 11's selection (or the
   cheapest sums of End Pair costs), the most consistent route of each end; a route through a
   bifurcation by the branched rule, every candidate but those that swap between two cables
   running together where colour decides it (:func:`~graphs.route_swaps.drop_swapped_routes`);
   chains of paths on no route (loops, knots closed through junctions) become routes; a
   route shorter than ``min_route_length`` widths (half that where it reaches the image
   border) is a speck of false cable, not a cable, and is dropped (:func:`_long_enough`);
4. :func:`_route_instances`: route masks come from the mask itself
   (:class:`~perception.instances.route_masks.ElementMasks`); the pixels of a crossing go to the
   cable whose colour they show, and near a bifurcation each route keeps its own lane
   (:func:`~perception.instances.fork_lanes.split_fork_lanes`).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.route_swaps import drop_swapped_routes
from graphs.routes import HSV, Route, RouteGraph
from perception.dlo.features import EndFeature
from perception.dlo.pairing import Pairing
from perception.dlo.skeleton import PathEnd, Skeleton, skeletonize_mask
from perception.instances.cleanup import bridge_gaps, simplify_skeleton
from perception.instances.end_matching import end_directions, fast_end_features, match_ends
from perception.instances.fork_lanes import split_fork_lanes
from perception.instances.junctions import JunctionKind, crossing_settings, judge_junctions
from perception.instances.options import LoomOptions
from perception.instances.prepare import mask_box
from perception.instances.result import Instances, RouteInstance
from perception.instances.route_masks import ElementMasks
from perception.instances.routes import (
    candidate_routes,
    path_colours,
    route_cost,
    route_graph,
    route_pixels,
    selected_routes,
)

__all__ = ["segment_loom"]

#: A priced route: the route and its cost (C_R or the sum of its End Pairs'), or ``None``.
Priced = tuple[Route, float | None]
#: ``branched=`` of :func:`segment_loom`: ``"auto"`` or an override for every junction.
Branched = bool | Literal["auto"]


def segment_loom(
    img: NDArray[np.uint8],
    fg: NDArray[np.bool_],
    *,
    branched: Branched,
    window: int,
    options: LoomOptions,
) -> Instances:
    """Routes of one image by Loom's method (see the module notes).

    Parameters
    ----------
    img : (H, W, 3) ndarray of uint8
        The source image, BGR.
    fg : (H, W) ndarray of bool
        The cable mask, already cleaned where ``options.clean`` asks for it.
    branched : bool or "auto"
        ``"auto"``: each junction is judged a crossing or a bifurcation
        (:func:`~perception.instances.junctions.judge_junctions`) and treated as one.
        ``True``: every junction a bifurcation (every candidate route but the swaps, instead
        of Eq. 11's selection); ``False``: every junction a crossing.
    window : int
        Half-size of the end window of §III-A, px (the least direction window).
    options : LoomOptions

    Returns
    -------
    Instances
        An empty mask or one with no skeleton gives no route and a ``reason``;
        :attr:`Instances.junctions` holds what each junction was taken for.
    """
    skeleton, width, reason = _skeleton(fg, merge=branched is False, options=options)
    if reason is not None:
        return Instances((), skeleton, (), None, reason)
    skeleton, directions = _bridged(skeleton, window, width, options)
    if branched == "auto":
        judged, kinds = judge_junctions(skeleton, directions, width, **crossing_settings(options))
        if judged is not skeleton:
            skeleton, directions = judged, end_directions(judged, _length(window, width, options))
    else:
        kind: JunctionKind = "bifurcation" if branched else "crossing"
        kinds = (kind,) * len(skeleton.intersections)
    features, pairings = _end_pairs(skeleton, img, directions, window, options)
    forks = frozenset(k for k, c in enumerate(kinds) if c == "bifurcation")
    graph = route_graph(skeleton, pairings)
    routes = candidate_routes(
        skeleton, graph, pairings, limit=options.limit, max_steps=options.max_steps
    )
    costs = _route_costs(skeleton, img, graph, routes, features, options)
    kept = _kept_routes(
        skeleton, graph, routes, costs, forks=forks, branched=branched is True, options=options
    )
    kept += [(r, None) for r in _chains(skeleton, graph, {p for r, _ in kept for p in r.paths})]
    lines = [route_pixels(skeleton, route) for route, _ in kept]  # once: filter and instances
    long = _long_enough(skeleton.shape, [px for px, _ in lines], width, options.min_route_length)
    kept = [k for k, ok in zip(kept, long, strict=True) if ok]
    lines = [c for c, ok in zip(lines, long, strict=True) if ok]
    instances = _route_instances(
        img, skeleton, graph, pairings, kept, lines, width, forks=forks, options=options
    )
    reason = None if instances else "no route"
    return Instances(instances, skeleton, pairings, None, reason, kinds)


def _skeleton(
    fg: NDArray[np.bool_], *, merge: bool, options: LoomOptions
) -> tuple[Skeleton, float, str | None]:
    """Step 1: the simplified skeleton, the cable width (px) and why there is none, if so.

    ``merge``: junctions closer than ``crossing_merge`` widths are one (every junction a
    crossing, ``branched=False``).
    """
    distance = np.zeros(fg.shape, dtype=np.float32)
    box = mask_box(fg)
    if box is not None:  # one distance transform for the width and the skeleton
        distance[box] = cv2.distanceTransform(fg[box].astype(np.uint8), cv2.DIST_L2, 5)
    width = 4.0 * float(distance[fg].mean()) if box is not None else 0.0  # = cable_width
    merge_dist = None
    if merge and options.crossing_merge:
        merge_dist = max(1, round(float(options.crossing_merge) * width))
    skeleton = skeletonize_mask(fg, merge_dist=merge_dist, distance=distance)
    if not fg.any():
        return skeleton, width, "empty mask"
    skeleton = simplify_skeleton(skeleton, spur_length=float(options.spur_length) * width)
    if not skeleton.paths:
        return skeleton, width, "no skeleton"
    return skeleton, width, None


def _length(window: int, width: float, options: LoomOptions) -> int:
    """Arc length of the end-direction window, px."""
    return max(window, round(float(options.direction_length) * width))


def _bridged(
    skeleton: Skeleton, window: int, width: float, options: LoomOptions
) -> tuple[Skeleton, dict[PathEnd, tuple[float, float]]]:
    """Step 2a: free ends facing each other across a gap, or a junction just beyond, joined."""
    length = _length(window, width, options)
    directions = end_directions(skeleton, length)
    if options.max_gap or options.junction_gap:
        skeleton = bridge_gaps(
            skeleton,
            directions,
            max_gap=float(options.max_gap) * width,
            max_turn=float(options.gap_turn),
            junction_gap=float(options.junction_gap) * width,
        )
        directions = end_directions(skeleton, length)
    return skeleton, directions


def _end_pairs(
    skeleton: Skeleton,
    img: NDArray[np.uint8],
    directions: dict[PathEnd, tuple[float, float]],
    window: int,
    options: LoomOptions,
) -> tuple[dict[PathEnd, EndFeature], tuple[Pairing, ...]]:
    """Step 2b: the end features and the End Pairs by matching."""
    features = fast_end_features(skeleton, img, directions, window=window)
    pairings = match_ends(
        skeleton,
        features,
        img,
        max_turn=float(options.max_turn),
        unmatched_cost=float(options.unmatched_cost),
        hue_weight=float(options.hue_weight),
        attach=options.leftover == "attach",
    )
    return features, pairings


def _route_costs(
    skeleton: Skeleton,
    img: NDArray[np.uint8],
    graph: RouteGraph,
    routes: list[Route],
    features: dict[PathEnd, EndFeature],
    options: LoomOptions,
) -> list[float | None]:
    """Each route's cost: C_R (Eq. 11) or, with ``route_cost="pairs"``, its End Pairs' sum."""
    colours = path_colours(skeleton, img)
    end_colours: dict[Hashable, HSV] = {e: f.hsv for e, f in features.items()}
    if options.route_cost == "pairs":
        conn_cost = [c.cost for c in graph.connections]
        return [sum(conn_cost[k] for k in r.connections) for r in routes]
    return [route_cost(r, end_colours, colours) for r in routes]


def _kept_routes(
    skeleton: Skeleton,
    graph: RouteGraph,
    routes: list[Route],
    costs: list[float | None],
    *,
    forks: frozenset[int],
    branched: bool,
    options: LoomOptions,
) -> list[Priced]:
    """Step 3: the candidates kept, in search order, with their costs.

    Where no junction is a bifurcation (``forks``), Eq. 11's selection; where every one is
    (or ``branched`` says so), the branched rule (:func:`_branched_routes`); in between, a
    route that passes a bifurcation is kept by the branched rule and one that does not by the
    selection.
    """
    if not routes:
        return []
    if branched or (forks and len(forks) == len(skeleton.intersections)):
        return _branched_routes(skeleton, routes, costs, options)
    keep = selected_routes(skeleton, routes, costs, options.rule)
    if forks:
        at = [c.a.intersection for c in graph.connections]  # type: ignore[attr-defined]
        forked = {id(r) for r in routes if any(at[k] in forks for k in r.connections)}
        keep = {k for k in keep if k not in forked}
        keep |= {id(r) for r, _ in _branched_routes(skeleton, routes, costs, options)} & forked
    return [(r, c) for r, c in zip(routes, costs, strict=True) if id(r) in keep]


def _branched_routes(
    skeleton: Skeleton, routes: list[Route], costs: list[float | None], options: LoomOptions
) -> list[Priced]:
    """The routes a branched harness keeps: every candidate but the swaps (or, with
    ``select_branched``, Eq. 11's selection and the routes between the same ends)."""
    if options.select_branched:
        keep = selected_routes(skeleton, routes, costs, options.rule)
        pairs = {frozenset((r.start, r.stop)) for r in routes if id(r) in keep}
        keep |= {id(r) for r in routes if frozenset((r.start, r.stop)) in pairs}
        keep |= _cover(routes, costs, keep)
        return [(r, c) for r, c in zip(routes, costs, strict=True) if id(r) in keep]
    if options.swap_ratio:
        single = _single_cable_ends(skeleton, routes, float(options.single_width))
        chosen = drop_swapped_routes(routes, costs, single, ratio=float(options.swap_ratio))
        return [(routes[i], costs[i]) for i in chosen]
    return list(zip(routes, costs, strict=True))  # every candidate (the paper's)


def _long_enough(
    shape: tuple[int, int], centrelines: list[NDArray[np.intp]], width: float, min_length: float
) -> list[bool]:
    """Step 3b: which routes are long enough to be cables (``min_length`` widths).

    A speck of false cable in a network's mask (a reflection, a printed stroke) is a route of
    its own; measured on every set's masks (docs/BENCHMARKS.md), a route shorter than three
    widths away from the border is one, never a cable — a cable that short is only seen where
    it leaves the picture (its skeleton then ends within half a width of the border), and
    there half the length is asked for. ``min_length`` 0 keeps every route.
    """
    h, w = shape
    margin = width / 2 + 2
    long = []
    for pixels in centrelines:
        low, high = pixels.min(axis=0), pixels.max(axis=0)
        border = min(low[0], low[1], h - 1 - high[0], w - 1 - high[1]) <= margin
        long.append(len(pixels) >= (min_length / 2 if border else min_length) * width)
    return long


def _route_instances(
    img: NDArray[np.uint8],
    skeleton: Skeleton,
    graph: RouteGraph,
    pairings: tuple[Pairing, ...],
    kept: list[Priced],
    centrelines: list[tuple[NDArray[np.intp], tuple[int, ...]]],
    width: float,
    *,
    forks: frozenset[int],
    options: LoomOptions,
) -> tuple[RouteInstance, ...]:
    """Step 4: each kept route with its centreline (``route_pixels``) and its mask taken from
    the mask itself.

    The pixels of a crossing go to the cable whose colour they show; near a bifurcation each
    route keeps its own lane (``forks``: the bifurcations).
    """
    elements = ElementMasks(skeleton, [(c.a, c.b) for c in graph.connections])
    n = len(skeleton.paths)
    ids = [
        [int(p) for p in route.paths] + [n + k for k in route.connections]  # type: ignore[call-overload]
        for route, _ in kept
    ]
    crossings = len(forks) < len(skeleton.intersections)
    if crossings and options.top_contrast is not None:
        elements.give_crossings_to_top(
            img,
            _crossings(pairings, graph, kept, n, forks),
            min_contrast=float(options.top_contrast),
        )
    masks = [elements.mask(e) for e in ids]
    if forks and options.fork_lanes:
        masks = split_fork_lanes(
            skeleton, [r for r, _ in kept], masks, elements.pixels, width, at=forks
        )
    instances = []
    for (route, cost), out, (pixels, inters) in zip(kept, masks, centrelines, strict=True):
        out.setflags(write=False)
        ends = () if route.closed else (route.ends[0], route.ends[-1])
        instances.append(RouteInstance(pixels, out, ends, inters, cost, route.closed))
    return tuple(instances)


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
    forks: frozenset[int],
) -> list[tuple[int, int, list[int], list[int]]]:
    """The crossings of an image, for :meth:`ElementMasks.give_crossings_to_top`.

    A junction not in ``forks`` whose ends form exactly two End Pairs, each on a kept route:
    the two bridges (elements) and the paths of each pair's route (the cable's colour).
    """
    index = {frozenset((c.a, c.b)): k for k, c in enumerate(graph.connections)}
    route_of: dict[int, Route] = {}
    for route, _ in kept:
        for k in route.connections:
            route_of.setdefault(k, route)
    out = []
    for pairing in pairings:
        if len(pairing.pairs) != 2 or pairing.unpaired or pairing.intersection in forks:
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
