"""Many views → the scene route network: the candidate routes, before any design is seen.

[CVF-DLO]_ §III-A to §III-C over a whole scene. :func:`extract_view` runs the image-level
steps of §III-A on one view (mask clean-up, skeleton, End Pairs — the same functions the
instance pipeline uses) and projects its paths onto the laying surfaces
(:func:`~perception.scene.projection.view_path3ds`); :func:`triangulate_views` makes them
from all views together instead where there is no surface, or refines approximate ones
(:mod:`perception.scene.triangulation`). :func:`build_network` merges the path3Ds of all views
(:func:`~perception.scene.merge.merge_path3ds`, §III-B), carries every view's End Pairs onto
the merged path3Ds (:mod:`perception.scene.carry`) and runs the route search of Algorithm 1
(:func:`graphs.routes.iter_routes`, §III-C) over the whole scene: the candidate routes.
Nothing here sees the design; :mod:`perception.scene.identify` does, and
:func:`perception.scene.pipeline.run_scene` runs both.

The values a view and the network come out as (:class:`ViewResult`, :class:`SceneNet`,
:class:`SceneRoute`) are defined here, with the one input type (:class:`SceneView`).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from graphs.routes import Connection, Route, RouteGraph, iter_routes
from perception.dlo.pairing import Pairing, pair_ends
from perception.dlo.skeleton import Skeleton, skeletonize_mask
from perception.image.masks import clean_mask
from perception.scene.camera import PinholeCamera
from perception.scene.carry import place_ends, scene_pairs, split_at_junctions
from perception.scene.merge import END_TOL, merge_path3ds
from perception.scene.path3d import EPSILON, STEP, EndKey, Path3D, fit_bspline
from perception.scene.projection import PieceParams, view_path3ds
from perception.scene.surfaces import Surfaces
from perception.scene.triangulation import ViewSkeleton, triangulated_path3ds
from schemas.errors import LoomError, SolutionSpaceTooLarge

__all__ = [
    "ROUTE_LIMIT",
    "SceneError",
    "SceneNet",
    "SceneRoute",
    "SceneView",
    "ViewResult",
    "build_network",
    "extract_view",
    "failed_view",
    "triangulate_views",
]

#: Most candidate routes kept from the scene's route search.
ROUTE_LIMIT: Final = 20_000
#: Arc-length bins (m) in which triangulated points outrank offset-carried ones.
REFINE_BIN: Final = 0.02


class SceneError(LoomError):
    """A scene that cannot be processed at all (no usable view, no surface)."""

    status = 422
    title = "Scene cannot be processed"


@dataclass(frozen=True, slots=True, eq=False)
class SceneView:
    """One view's input: the image, its cable mask and its posed camera.

    Attributes
    ----------
    name : str
        The view's name (unique in the scene).
    image : (H, W, 3) ndarray of uint8
        BGR, as OpenCV reads it (the colours of the End Pairs' C_H).
    mask : (H, W) ndarray of bool
        The cable pixels.
    camera : PinholeCamera
        Intrinsics and camera-to-world pose, ``width × height`` = ``W × H``.
    """

    name: str
    image: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    camera: PinholeCamera


@dataclass(frozen=True, slots=True, eq=False)
class ViewResult:
    """One view after [CVF-DLO]_ §III-A and the projection (or triangulation) of §III-B.

    Attributes
    ----------
    name : str
    camera : PinholeCamera or None
        ``None`` for a view that failed before its pose was read.
    skeleton : Skeleton or None
        Its skeleton paths (``None`` without a cable or a readable image).
    pairings : tuple of Pairing
        The End Pairs of each of its intersections.
    path3ds : tuple of Path3D
        Its single-view path3Ds.
    pixels, hits : int
        Path pixels cast, and how many got a 3-D point.
    problem : str or None
        Why the view contributes nothing (then ``path3ds`` is empty).
    """

    name: str
    camera: PinholeCamera | None
    skeleton: Skeleton | None
    pairings: tuple[Pairing, ...]
    path3ds: tuple[Path3D, ...]
    pixels: int = 0
    hits: int = 0
    problem: str | None = None


@dataclass(frozen=True, slots=True)
class SceneRoute:
    """A candidate route: ``paths[k]`` walked backwards where ``reversed[k]``.

    Attributes
    ----------
    id : str
        ``r{k}``, in the order of the route search.
    ends : (str, str)
        The free path3D ends ``{path}:{side}`` it starts and stops at.
    paths : tuple of str
        The path3Ds it runs along, in order.
    reversed : tuple of bool
        Which of them it walks from end 1 to end 0.
    polyline : (K, 3) ndarray
        The path3Ds' curve samples joined in route order (m).
    """

    id: str
    ends: tuple[str, str]
    paths: tuple[str, ...]
    reversed: tuple[bool, ...]
    polyline: NDArray[np.float64] = field(compare=False)

    @property
    def length(self) -> float:
        """Arc length of the polyline.

        Returns
        -------
        float
            Metres.
        """
        return float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())


@dataclass(frozen=True, slots=True, eq=False)
class SceneNet:
    """The scene route network ([CVF-DLO]_ §III-C over the whole scene).

    Attributes
    ----------
    views : tuple of ViewResult
    paths : tuple of Path3D
        Merged (and, at junctions seen across, split) path3Ds; ends ``{id}:0``, ``{id}:1``.
    connections : dict of (end, end) → (cost, views)
        The End Pairs carried onto the path3Ds (``a < b``).
    free : frozenset of str
        Ends in no End Pair.
    end_views : dict of end → tuple of views
        The views whose path ends were carried to each end.
    routes : tuple of SceneRoute
    truncated : bool
        The route search exceeded its limit; the routes are a greedy subset.
    overlaps : tuple of (str, str)
        Pairs of single-view path3Ds found adjacent ([CVF-DLO]_ Eq. 10).
    """

    views: tuple[ViewResult, ...]
    paths: tuple[Path3D, ...]
    connections: dict[tuple[str, str], tuple[float, tuple[str, ...]]]
    free: frozenset[str]
    end_views: dict[str, tuple[str, ...]]
    routes: tuple[SceneRoute, ...]
    truncated: bool = False
    overlaps: tuple[tuple[str, str], ...] = ()

    def path(self, pid: str) -> Path3D:
        """The path3D with an id.

        Parameters
        ----------
        pid : str
            A path3D id (``s{k}`` or ``s{k}.{j}``).

        Returns
        -------
        Path3D

        Raises
        ------
        KeyError
            No path3D has that id.
        """
        for p in self.paths:
            if p.id == pid:
                return p
        raise KeyError(pid)


def extract_view(
    name: str,
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    camera: PinholeCamera,
    surfaces: Surfaces | None,
    *,
    step: float = STEP,
) -> ViewResult:
    """[CVF-DLO]_ §III-A and the projection of §III-B for one view.

    The skeleton and End Pairs are those of the branched-harness pipeline
    (:func:`~perception.instances.segment_instances` with ``branched=True``): the mask cleaned
    by :func:`~perception.image.masks.clean_mask`,
    :func:`~perception.dlo.skeleton.skeletonize_mask` with its defaults,
    :func:`~perception.dlo.pairing.pair_ends` with ``leftover="attach"`` (so a route can go
    from a bifurcation's trunk into either branch).

    Parameters
    ----------
    name : str
        The view's name.
    image : (H, W, 3) ndarray of uint8
        BGR image.
    mask : (H, W) ndarray of bool
        Cable pixels (cleaned here).
    camera : PinholeCamera
        The view's posed camera, ``W × H``.
    surfaces : Surfaces or None
        The laying surfaces to project onto; ``None``: no projection
        (:func:`triangulate_views` makes the path3Ds from all views together).
    step : float
        Sampling step of the path3Ds' curves (m).

    Returns
    -------
    ViewResult
        With ``problem`` set where the sizes disagree, the mask is empty, or no path pixel
        got a 3-D point.
    """
    fg = clean_mask(mask)
    if image.shape[:2] != fg.shape:
        return failed_view(name, f"mask {fg.shape} and image {image.shape[:2]} differ in size")
    if (camera.height, camera.width) != fg.shape:
        return failed_view(
            name,
            f"the image is {fg.shape[1]}×{fg.shape[0]} but the camera is "
            f"{camera.width}×{camera.height}",
        )
    if not fg.any():
        return ViewResult(name, camera, None, (), (), problem="empty mask: no cable in view")
    skeleton = skeletonize_mask(fg)
    pairings = pair_ends(skeleton, image, leftover="attach") if skeleton.intersections else ()
    if surfaces is None:  # triangulation: the projection waits for the other views
        return ViewResult(name, camera, skeleton, pairings, ())
    path3ds, pixels, hits = view_path3ds(
        name, camera, skeleton, surfaces, params=PieceParams(step=step)
    )
    problem = None
    if pixels and not hits:
        problem = "no ray of the view's cable pixels meets a laying surface"
    elif pixels and not path3ds:
        problem = "too few cable pixels on a laying surface to make a path3D"
    return ViewResult(name, camera, skeleton, pairings, tuple(path3ds), pixels, hits, problem)


def failed_view(name: str, problem: str) -> ViewResult:
    """A view that contributes nothing, and why (a bad pose, an unreadable image…).

    Parameters
    ----------
    name : str
        The view's name.
    problem : str
        Why it is left out (shown in the view reports).

    Returns
    -------
    ViewResult
        Without camera, skeleton or path3Ds.
    """
    return ViewResult(name, None, None, (), (), problem=problem)


def triangulate_views(
    views: Sequence[ViewResult],
    masks: Mapping[str, NDArray[np.bool_]],
    surfaces: Surfaces | None = None,
) -> list[ViewResult]:
    """path3Ds of every view by triangulation across views.

    Without ``surfaces`` the triangulated points themselves; with opaque ``surfaces`` the
    projections, refined where triangulated
    (:func:`~perception.scene.triangulation.triangulated_path3ds`).

    Parameters
    ----------
    views : sequence of ViewResult
        Views from :func:`extract_view` with ``surfaces=None`` (or failed ones).
    masks : mapping of str → (H, W) ndarray of bool
        The cleaned cable mask of every view that has a skeleton.
    surfaces : Surfaces, optional
        Opaque surfaces to refine.

    Returns
    -------
    list of ViewResult
        In the order of ``views``, with their path3Ds, or a ``problem`` saying why none.
    """
    ready = [
        ViewSkeleton(v.name, v.camera, v.skeleton, masks[v.name])
        for v in views
        if v.problem is None and v.camera is not None and v.skeleton is not None
    ]
    enough = len(ready) > 1 or (surfaces is not None and ready)
    found = triangulated_path3ds(ready, surfaces=surfaces) if enough else {}
    out = []
    for v in views:
        if v.name not in found:
            problem = v.problem or ("no other view to triangulate with" if v.skeleton else None)
            out.append(ViewResult(v.name, v.camera, v.skeleton, v.pairings, (), problem=problem))
            continue
        paths, pixels, hits = found[v.name]
        problem = None
        if pixels and not hits:
            problem = (
                "no cable pixel of the view was matched in another view"
                if surfaces is None
                else "no ray of the view's cable pixels meets a laying surface"
            )
        elif pixels and not paths:
            problem = (
                "too few triangulated points to make a path3D"
                if surfaces is None
                else "too few cable pixels on a laying surface to make a path3D"
            )
        out.append(
            ViewResult(
                v.name, v.camera, v.skeleton, v.pairings, tuple(paths), pixels, hits, problem
            )
        )
    return out


def build_network(
    views: Sequence[ViewResult],
    *,
    eps: float = EPSILON,
    end_tol: float = END_TOL,
    step: float = STEP,
    limit: int = ROUTE_LIMIT,
) -> SceneNet:
    """Merge the views' path3Ds, carry their End Pairs, search the routes.

    [CVF-DLO]_ §III-B (merging, Eq. 10; End Pairs carried: :mod:`perception.scene.carry`) and
    §III-C (Algorithm 1 over the whole scene). Where the route search would pass ``limit``
    routes, one greedy route per free end is taken instead (:attr:`SceneNet.truncated`).

    Parameters
    ----------
    views : sequence of ViewResult
        Every view, with or without path3Ds (all are kept in :attr:`SceneNet.views`).
    eps : float
        Adjacency distance ε of Eq. 10 (m).
    end_tol : float
        How close to a curve's end an overlap or a carried end must be to reach it (m).
    step : float
        Sampling step of the curves (m).
    limit : int
        Most candidate routes searched.

    Returns
    -------
    SceneNet

    Raises
    ------
    SceneError
        No view produced a path3D.
    """
    usable = [v for v in views if v.path3ds]
    if not usable:
        reasons = "; ".join(f"{v.name}: {v.problem}" for v in views if v.problem) or "no views"
        raise SceneError(f"no view gave a path3D ({reasons})", field="views")
    singles = [p for v in usable for p in v.path3ds]
    directions = {v.name: v.camera.forward for v in usable if v.camera is not None}
    fov = max(v.camera.horizontal_fov for v in usable if v.camera is not None)
    merged, overlaps = merge_path3ds(
        singles, directions=directions, fov=fov, eps=eps, end_tol=end_tol, step=step
    )
    pairs = _end_pairs(usable)
    paired_keys = {k for a, b, _, _ in pairs for k in (a, b)}
    paths, joins = split_at_junctions(merged, paired_keys, end_tol=end_tol, step=step)
    paths = [_refined(p, step=step) for p in paths]
    where, end_views = place_ends(paths, end_tol=end_tol)
    connections = _connections(pairs, where, joins)
    ends = [f"{p.id}:{side}" for p in paths for side in (0, 1)]
    linked = {e for key in connections for e in key}
    free = frozenset(e for e in ends if e not in linked)
    graph = RouteGraph(
        {p.id: (f"{p.id}:0", f"{p.id}:1") for p in paths},
        tuple(Connection(a, b, c) for (a, b), (c, _) in connections.items()),
        free,
    )
    truncated = False
    try:
        found = list(iter_routes(graph, limit=limit))
    except SolutionSpaceTooLarge:
        found, truncated = _greedy(graph), True
    by_id = {p.id: p for p in paths}
    routes = tuple(_scene_route(f"r{k}", r, by_id) for k, r in enumerate(found) if r.ends)
    return SceneNet(
        tuple(views),
        tuple(paths),
        connections,
        free,
        end_views,
        routes,
        truncated,
        tuple(overlaps),
    )


def _connections(
    pairs: Sequence[tuple[EndKey, EndKey, float, str]],
    where: Mapping[EndKey, str],
    joins: Sequence[tuple[str, str]],
) -> dict[tuple[str, str], tuple[float, tuple[str, ...]]]:
    """The End Pairs whose two ends were placed, and the joins of split path3Ds, as
    connections between path3D ends: the cheapest C_P of each, and the views that saw it."""
    connections: dict[tuple[str, str], tuple[float, tuple[str, ...]]] = {}

    def connect(a: str, b: str, cost: float, views_: tuple[str, ...]) -> None:
        if a == b or a.rsplit(":", 1)[0] == b.rsplit(":", 1)[0]:
            return  # a loop through one path3D
        key = (a, b) if a < b else (b, a)
        old = connections.get(key)
        if old is None:
            connections[key] = (cost, views_)
        else:
            connections[key] = (min(old[0], cost), tuple(dict.fromkeys(old[1] + views_)))

    for ka, kb, cost, view in pairs:
        a, b = where.get(ka), where.get(kb)
        if a is not None and b is not None:
            connect(a, b, cost, (view,))
    for a, b in joins:
        connect(a, b, 0.0, ())
    return connections


def _end_pairs(views: Sequence[ViewResult]) -> list[tuple[EndKey, EndKey, float, str]]:
    """Every view's End Pairs (:func:`~perception.scene.carry.scene_pairs`) as pairs of
    view path ends, with their C_P and view."""
    out: list[tuple[EndKey, EndKey, float, str]] = []
    for v in views:
        for pairing in v.pairings:
            for i, j, cost in scene_pairs(pairing):
                a, b = pairing.ends[i], pairing.ends[j]
                if a == b:
                    continue
                out.append(((v.name, a.path, a.side), (v.name, b.path, b.side), cost, v.name))
    return out


def _refined(p: Path3D, *, step: float, bin_: float = REFINE_BIN) -> Path3D:
    """The path3D's curve refitted through its triangulation-refined points.

    Where one view triangulated a stretch (every ``bin_`` of arc length) and another only
    carried an offset from farther along, the triangulated points alone count.
    """
    if p.refined is None or p.anchored is None:
        return p
    keep = np.ones(len(p.s), bool)
    if p.anchored.any():
        b = np.floor((p.s - p.s[0]) / bin_).astype(int)
        has = np.zeros(b.max() + 1, bool)
        has[b[p.anchored]] = True
        keep = p.anchored | ~has[b]
    if keep.sum() < 2 or p.s[keep][-1] <= p.s[keep][0]:
        return p
    curve = fit_bspline(p.refined[keep], parameter=p.s[keep], step=step)
    return Path3D(
        p.id,
        p.views,
        p.points,
        p.s,
        p.reference,
        curve,
        p.carried,
        p.members,
        p.refined,
        p.anchored,
    )


def _scene_route(rid: str, route: Route, paths: Mapping[str, Path3D]) -> SceneRoute:
    """A route of the search as a :class:`SceneRoute`: its path3Ds' samples joined."""
    ends = route.ends
    pieces = []
    flips = []
    for k, pid in enumerate(route.paths):
        start = str(ends[2 * k])
        flip = start.endswith(":1")
        pts = paths[str(pid)].curve.samples
        pieces.append(pts[::-1] if flip else pts)
        flips.append(flip)
    return SceneRoute(
        rid,
        (str(ends[0]), str(ends[-1])),
        tuple(str(p) for p in route.paths),
        tuple(flips),
        np.vstack(pieces),
    )


def _greedy(graph: RouteGraph) -> list[Route]:
    """One route per free end: the cheapest unused connection at each end (search too big)."""
    other = {}
    for pid, (a, b) in graph.paths.items():
        other[a], other[b] = (b, pid), (a, pid)
    options: dict[Hashable, list[tuple[float, int, Hashable]]] = {}
    for k, c in enumerate(graph.connections):
        options.setdefault(c.a, []).append((c.cost, k, c.b))
        options.setdefault(c.b, []).append((c.cost, k, c.a))
    for v in options.values():
        v.sort(key=lambda t: (t[0], t[1]))
    seen = set()
    out = []
    for start in sorted(graph.free_ends, key=str):
        ends: list[Hashable] = [start]
        paths: list[Hashable] = []
        conns: list[int] = []
        end = start
        while True:
            far, pid = other[end]
            ends.append(far)
            paths.append(pid)
            if far in graph.free_ends:
                break
            step = next((t for t in options.get(far, []) if t[1] not in conns), None)
            if step is None or len(conns) > 4 * len(graph.paths):
                break
            conns.append(step[1])
            ends.append(step[2])
            end = step[2]
        key = tuple(ends)
        if key in seen or key[::-1] in seen:
            continue
        seen.add(key)
        out.append(Route(key, tuple(paths), tuple(conns)))
    return out
