"""``method="faithful"``: the image-level pipeline of [CVF-DLO]_ §III-A, §III-C as published.

1. §III-A: :func:`~perception.dlo.skeleton.skeletonize_mask` gives paths, intersections and ends
   (in unbranched images, intersections closer than
   :data:`~perception.instances.options.CROSSING_MERGE` cable widths are one crossing),
   :func:`~perception.dlo.features.end_features` and :func:`~perception.dlo.pairing.pair_ends`
   the End Pairs of each intersection (greedy, Fig. 3);
2. §III-C: the route graph and its routes (Algorithm 1,
   :func:`~perception.instances.routes.candidate_routes`), each priced by C_R (Eq. 11);
3. unbranched images keep, by :func:`~graphs.routes.select_routes`, the most consistent route
   of each endpoint with per-path colours (median HSV along the path); branched images keep
   every candidate (the paper's BWH protocol); paths on no route become routes of their own
   (``orphans``);
4. each route's pixels are its paths' pixels in walking order, joined across each intersection
   disc by a straight line of pixels, and its mask is drawn from them (below).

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
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from graphs.routes import HSV, Route
from perception.dlo.features import end_features
from perception.dlo.pairing import Leftover, pair_ends
from perception.dlo.skeleton import PathEnd, Skeleton, skeletonize_mask
from perception.instances.cleanup import line_between, simplify_skeleton
from perception.instances.end_matching import end_directions
from perception.instances.junctions import JunctionKind, crossing_settings, judge_junctions
from perception.instances.options import FaithfulOptions
from perception.instances.prepare import cable_width
from perception.instances.result import Instances, RouteInstance
from perception.instances.routes import (
    candidate_routes,
    path_colours,
    route_cost,
    route_graph,
    selected_routes,
)

__all__ = ["segment_faithful"]


def segment_faithful(
    img: NDArray[np.uint8],
    fg: NDArray[np.bool_],
    *,
    branched: bool | Literal["auto"],
    window: int,
    options: FaithfulOptions,
) -> Instances:
    """Routes of one image by the paper's pipeline (see the module notes).

    Parameters
    ----------
    img : (H, W, 3) ndarray of uint8
        The source image, BGR.
    fg : (H, W) ndarray of bool
        The cable mask, already cleaned where ``options.clean`` asks for it.
    branched : bool or "auto"
        Keep every candidate route (a branched harness) instead of Eq. 11's selection;
        ``"auto"``: branched where any junction is judged a bifurcation (:func:`_judged`).
    window : int
        Half-size of the end window of §III-A, px.
    options : FaithfulOptions

    Returns
    -------
    Instances
        An empty mask or one with no skeleton gives no route and a ``reason``;
        :attr:`Instances.junctions` gives every junction the image's kind.
    """
    skeleton = None
    if branched == "auto":
        skeleton, branched = _judged(fg, window, options)
    merge = options.merge_dist
    if merge is None and not branched and options.crossing_merge:
        merge = max(1, round(float(options.crossing_merge) * cable_width(fg)))
        skeleton = None
    if skeleton is None:
        skeleton = skeletonize_mask(
            fg, merge_dist=merge, min_spur_length=int(options.min_spur_length)
        )
    if not fg.any():
        return Instances((), skeleton, (), None, "empty mask")
    if not skeleton.paths:
        return Instances((), skeleton, (), None, "no skeleton")
    kind: JunctionKind = "bifurcation" if branched else "crossing"
    kinds = (kind,) * len(skeleton.intersections)

    features = end_features(
        skeleton,
        img,
        window=window,
        color_samples=options.color_samples,
        reducer=options.reducer,
    )
    leftover: Leftover = options.leftover or ("attach" if branched else "unpaired")
    pairings = pair_ends(skeleton, img, leftover=leftover, features=features)
    graph = route_graph(skeleton, pairings)
    routes = candidate_routes(
        skeleton,
        graph,
        pairings,
        limit=options.limit,
        max_steps=options.max_steps,
        unpaired=options.unpaired,
    )

    colours = path_colours(skeleton, img)
    end_colours: dict[Hashable, HSV] = {e: f.hsv for e, f in features.items()}
    costs = [route_cost(r, end_colours, colours) for r in routes]
    if not branched and routes:
        keep = selected_routes(skeleton, routes, costs, options.rule)
        kept = [(r, c) for r, c in zip(routes, costs, strict=True) if id(r) in keep]
    else:
        kept = list(zip(routes, costs, strict=True))
    if options.orphans:
        used = {p for r, _ in kept for p in r.paths}
        for path in skeleton.paths:
            if path.index not in used:
                route = (
                    Route((), (path.index,), ())
                    if path.closed
                    else Route(path.ends, (path.index,), ())
                )
                kept.append((route, route_cost(route, end_colours, colours)))

    drawer = _Drawer(skeleton)
    instances = tuple(drawer.instance(r, c) for r, c in kept)
    reason = None if instances else "no route"
    return Instances(instances, skeleton, pairings, None, reason, kinds)


def _judged(fg: NDArray[np.bool_], window: int, options: FaithfulOptions) -> tuple[Skeleton, bool]:
    """The paper's skeleton of ``fg`` and whether any of its junctions is a bifurcation.

    The paper's pipeline has one switch per image, so ``branched="auto"`` sets it from the
    junctions: they are judged (:func:`~perception.instances.junctions.judge_junctions`) on
    the skeleton with its spurs dropped (thinning's stubs would each look like a Y) and with
    Loom's width-scaled end directions (1.5 widths, at least ``window`` px).
    """
    skeleton = skeletonize_mask(
        fg, merge_dist=options.merge_dist, min_spur_length=int(options.min_spur_length)
    )
    if not skeleton.intersections:
        return skeleton, False
    width = cable_width(fg)
    simple = simplify_skeleton(skeleton, spur_length=width)
    directions = end_directions(simple, max(window, round(1.5 * width)))
    _, kinds = judge_junctions(simple, directions, width, **crossing_settings(options))
    return skeleton, "bifurcation" in kinds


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
        dist, found = cv2.distanceTransformWithLabels(
            src, cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
        )
        nearest = np.asarray(found, dtype=np.int32)  # OpenCV's labels (typed as any Mat)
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
        """The route's pixels in walking order and its mask, drawn as the module notes say."""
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
