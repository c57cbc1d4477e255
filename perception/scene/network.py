"""Many views → the scene route network → the designed cables identified (CVF-DLO §III-B/C).

:func:`extract_view` runs the image-level steps of §III-A on one view (mask clean-up,
skeleton, End Pairs — the same functions :func:`perception.instances.pipeline.segment_instances`
uses) and projects its paths onto the laying surfaces
(:func:`perception.scene.fusion.view_path3ds`). :func:`build_network` merges the path3Ds of all
views (:func:`perception.scene.fusion.merge_path3ds`), carries every view's End Pairs onto the
merged path3Ds and runs the route search of Algorithm 1 (:func:`graphs.routes.iter_routes`) over the
whole scene: the candidate routes. Nothing in these two steps sees the design.

Carrying End Pairs
------------------
A view's path end lands on a merged path3D at an arc length ``s``. Near either end of the
path3D (within ``end_tol``) it becomes that end; elsewhere it is inside the stretch — a path
end at the image border, or at a crossing that another view saw through — and is dropped,
unless it is in an End Pair: then it is a junction that another view saw *across* (that
view's path ran on from the trunk into one branch), and the path3D is split there, the two
pieces joined by a connection, so that the pair can still be made. Ends in no End Pair after
this are the scene's free ends, where routes start and stop.

Identification (beyond the paper)
---------------------------------
The paper stops at the candidates and says choosing needs more information. The design is
that information: :func:`identify` scores every (designed cable, candidate) pair by shape and
terminals and assigns one route per cable, one-to-one, with the Hungarian method
(:func:`scipy.optimize.linear_sum_assignment`) on

``cost = (1 − coverage) + (1 − precision) + min(terminal gap / 0.1 m, 1)``,

where *coverage* is the share of the designed centreline within ``tolerance`` (30 mm) of
the route, *precision* the share of the route within ``tolerance`` of the design, and the
terminal gap the mean distance from the two designed terminals to the route's two ends
(best pairing). A cable is identified when its route covers at least ``coverage_required``
(80 %) of it (and, by the assignment, no other cable has that route). Each cable gets a
deviation profile: along its design, the distance to the route, and the stretches where it
is beyond ``tolerance``.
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
from perception.scene.fusion import (
    END_TOL,
    EPSILON,
    MIN_POINTS,
    STEP,
    CarriedEnd,
    EndKey,
    Path3D,
    ViewSkeleton,
    fit_bspline,
    merge_path3ds,
    resample,
    triangulated_path3ds,
    view_path3ds,
)
from perception.scene.surfaces import Surfaces
from schemas.errors import LoomError, SolutionSpaceTooLarge
from schemas.scene import (
    BSpline,
    CableIdentification,
    CandidateRoute,
    DesignedRoute,
    DeviationProfile,
    Excursion,
    SceneEnd,
    SceneEndPair,
    SceneNetwork,
    SceneResult,
    ViewReport,
)
from schemas.scene import Path3D as Path3DModel

__all__ = [
    "COVERAGE_REQUIRED",
    "TOLERANCE",
    "Identification",
    "SceneError",
    "SceneNet",
    "SceneRoute",
    "SceneView",
    "ViewResult",
    "build_network",
    "extract_view",
    "failed_view",
    "identify",
    "route_error",
    "run_scene",
    "scene_pairs",
    "to_schema",
    "triangulate_views",
    "view_reports",
]

#: A designed cable is identified when its route lies within this distance (m) …
TOLERANCE: Final = 0.030
#: … of at least this share of its designed centreline.
COVERAGE_REQUIRED: Final = 0.80
#: Most candidate routes kept from the scene's route search.
ROUTE_LIMIT: Final = 20_000
#: End Pairs dearer than this C_P (Eq. 7) get a cheaper way out (see :func:`scene_pairs`).
PAIR_CEILING: Final = 1.0
#: Arc-length bins (m) in which triangulated points outrank offset-carried ones.
REFINE_BIN: Final = 0.02
#: Terminal gap (m) at which the terminal term of the identification cost saturates.
_TERMINAL_SCALE: Final = 0.10


class SceneError(LoomError):
    """A scene that cannot be processed at all (no usable view, no surface)."""

    status = 422
    title = "Scene cannot be processed"


@dataclass(frozen=True, slots=True, eq=False)
class SceneView:
    """One view's input: the image (BGR), its cable mask and its posed camera."""

    name: str
    image: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    camera: PinholeCamera


@dataclass(frozen=True, slots=True, eq=False)
class ViewResult:
    """One view after §III-A and the projection of §III-B.

    ``problem`` says why the view contributes nothing (then ``path3ds`` is empty).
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
    """A candidate route: ``paths[k]`` walked backwards where ``reversed[k]``."""

    id: str
    ends: tuple[str, str]
    paths: tuple[str, ...]
    reversed: tuple[bool, ...]
    polyline: NDArray[np.float64] = field(compare=False)

    @property
    def length(self) -> float:
        """Arc length of the polyline (m)."""
        return float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())


@dataclass(frozen=True, slots=True, eq=False)
class SceneNet:
    """The scene route network.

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
        Pairs of single-view path3Ds found adjacent (Eq. 10).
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
        """The path3D with id ``pid``."""
        for p in self.paths:
            if p.id == pid:
                return p
        raise KeyError(pid)


@dataclass(frozen=True, slots=True)
class Identification:
    """The candidate route of one designed cable and how far it is from its design."""

    cable: str
    route: str | None
    identified: bool
    coverage: float
    terminal_distance: tuple[float, ...]
    error: NDArray[np.float64] | None = field(compare=False)
    profile_s: NDArray[np.float64] | None = field(compare=False)
    profile_d: NDArray[np.float64] | None = field(compare=False)
    excursions: tuple[tuple[float, float, float], ...] = ()


# ---------------------------------------------------------------------------------------------
# per view


def extract_view(
    name: str,
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    camera: PinholeCamera,
    surfaces: Surfaces | None,
    *,
    step: float = STEP,
) -> ViewResult:
    """§III-A and the projection of §III-B for one view (no projection when ``surfaces``
    is ``None``: :func:`triangulate_views` makes the path3Ds from all views together).

    The skeleton and End Pairs are those of the branched-harness pipeline
    (:func:`~perception.instances.pipeline.segment_instances` with ``branched=True``): the mask
    cleaned by :func:`~perception.image.masks.clean_mask`,
    :func:`~perception.dlo.skeleton.skeletonize_mask` with its defaults,
    :func:`~perception.dlo.pairing.pair_ends` with ``leftover="attach"`` (so a route can go from a
    bifurcation's trunk into either branch).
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
    path3ds, pixels, hits = view_path3ds(name, camera, skeleton, surfaces, step=step)
    problem = None
    if pixels and not hits:
        problem = "no ray of the view's cable pixels meets a laying surface"
    elif pixels and not path3ds:
        problem = "too few cable pixels on a laying surface to make a path3D"
    return ViewResult(name, camera, skeleton, pairings, tuple(path3ds), pixels, hits, problem)


def failed_view(name: str, problem: str) -> ViewResult:
    """A view that contributes nothing, and why (a bad pose, an unreadable image…)."""
    return ViewResult(name, None, None, (), (), problem=problem)


# ---------------------------------------------------------------------------------------------
# the network


def build_network(
    views: Sequence[ViewResult],
    *,
    eps: float = EPSILON,
    end_tol: float = END_TOL,
    step: float = STEP,
    limit: int = ROUTE_LIMIT,
) -> SceneNet:
    """Merge the views' path3Ds, carry their End Pairs, search the routes (§III-B, §III-C).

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
    paths, joins = _split_at_junctions(merged, paired_keys, end_tol=end_tol, step=step)
    paths = [_refined(p, step=step) for p in paths]
    where, end_views = _place_ends(paths, end_tol=end_tol)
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


def scene_pairs(pairing: Pairing, *, ceiling: float = PAIR_CEILING) -> list[tuple[int, int, float]]:
    """End Pairs of one intersection for the scene: Fig. 3's pairs, plus a way out of U-turns.

    The paper's rule pairs the cheapest two ends, removes them and repeats, so at a junction
    where a trunk splits into three branches (four ends) the two branches left after the
    trunk's best pair are paired with each other — a U-turn no cable makes (C_D ≈ 1) — and
    neither can reach the trunk. Every pair of :attr:`Pairing.pairs` is kept; where one
    costs more than ``ceiling``, each of its two ends is also paired with its cheapest
    partner, if that is cheaper. Returns ``(i, j, C_P)`` over :attr:`Pairing.ends`.
    """
    index = {e: k for k, e in enumerate(pairing.ends)}
    costs = np.asarray(pairing.costs, dtype=np.float64)
    out: dict[tuple[int, int], float] = {}
    for pair in pairing.pairs:
        i, j = sorted((index[pair.end_a], index[pair.end_b]))
        out[(i, j)] = float(pair.cost)
        if pair.cost <= ceiling:
            continue
        for k in (i, j):
            row = np.where(np.isfinite(costs[k]), costs[k], np.inf)
            m = int(np.argmin(row))
            if row[m] < pair.cost:
                out.setdefault((min(k, m), max(k, m)), float(row[m]))
    return [(i, j, c) for (i, j), c in out.items()]


def _end_pairs(views: Sequence[ViewResult]) -> list[tuple[EndKey, EndKey, float, str]]:
    out: list[tuple[EndKey, EndKey, float, str]] = []
    for v in views:
        for pairing in v.pairings:
            for i, j, cost in scene_pairs(pairing):
                a, b = pairing.ends[i], pairing.ends[j]
                if a == b:
                    continue
                out.append(((v.name, a.path, a.side), (v.name, b.path, b.side), cost, v.name))
    return out


def _split_at_junctions(
    paths: Sequence[Path3D], paired: set[EndKey], *, end_tol: float, step: float
) -> tuple[list[Path3D], list[tuple[str, str]]]:
    """Split path3Ds where a paired view end lies inside them (a junction seen across)."""
    out: list[Path3D] = []
    joins: list[tuple[str, str]] = []
    for p in paths:
        lo, hi = float(p.s[0]), float(p.s[-1])
        cuts = sorted(
            c.s for c in p.carried if c.key in paired and lo + end_tol < c.s < hi - end_tol
        )
        merged_cuts: list[float] = []
        for c in cuts:
            if not merged_cuts or c - merged_cuts[-1] > end_tol:
                merged_cuts.append(c)
        if not merged_cuts:
            out.append(p)
            continue
        bounds = [lo, *merged_cuts, hi]
        owner = [_piece_of(c, bounds, end_tol) for c in p.carried]
        pieces: list[Path3D] = []
        for k in range(len(bounds) - 1):
            a, b = bounds[k], bounds[k + 1]
            sel = (p.s >= a) & (p.s <= b)
            if sel.sum() < MIN_POINTS:
                pieces = []
                break
            carried = tuple(c for c, o in zip(p.carried, owner, strict=True) if o == k)
            ref = _sub_polyline(p.reference, a, b)
            curve = fit_bspline(p.points[sel], parameter=p.s[sel], step=step)
            fine, anchor = p.subset(sel)
            pieces.append(
                Path3D(
                    f"{p.id}.{k}",
                    p.views,
                    p.points[sel],
                    p.s[sel],
                    ref,
                    curve,
                    carried,
                    p.members,
                    fine,
                    anchor,
                )
            )
        if not pieces:
            out.append(p)
            continue
        out.extend(pieces)
        joins += [(f"{pieces[k].id}:1", f"{pieces[k + 1].id}:0") for k in range(len(pieces) - 1)]
    return out, joins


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


def _piece_of(c: CarriedEnd, bounds: Sequence[float], end_tol: float) -> int:
    """Which piece of a split path3D a carried end goes to: at a cut, the side its path
    lies on; elsewhere the piece it lies in."""
    for j in range(1, len(bounds) - 1):
        if abs(c.s - bounds[j]) <= end_tol:
            return j if c.inward > 0 else j - 1
    inner = int(np.searchsorted(np.asarray(bounds[1:-1]), c.s, side="right"))
    return min(inner, len(bounds) - 2)


def _place_ends(
    paths: Sequence[Path3D], *, end_tol: float
) -> tuple[dict[EndKey, str], dict[str, tuple[str, ...]]]:
    """Which path3D end each carried view end became (ends inside a stretch are dropped)."""
    where: dict[EndKey, str] = {}
    views: dict[str, list[str]] = {}
    for p in paths:
        lo, hi = float(p.s[0]), float(p.s[-1])
        for c in p.carried:
            side = _side(c, lo, hi, end_tol)
            if side is None:
                continue
            end = f"{p.id}:{side}"
            where[c.key] = end
            views.setdefault(end, []).append(c.key[0])
    return where, {e: tuple(dict.fromkeys(v)) for e, v in views.items()}


def _side(c: CarriedEnd, lo: float, hi: float, end_tol: float) -> int | None:
    if c.s - lo <= end_tol and (c.inward > 0 or hi - lo <= 2 * end_tol):
        return 0
    if hi - c.s <= end_tol and (c.inward < 0 or hi - lo <= 2 * end_tol):
        return 1
    if c.s - lo <= end_tol:
        return 0
    if hi - c.s <= end_tol:
        return 1
    return None


def _sub_polyline(ref: NDArray[np.float64], a: float, b: float) -> NDArray[np.float64]:
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))]
    inner = ref[(s > a) & (s < b)]
    pa = np.array([np.interp(a, s, ref[:, k]) for k in range(3)])
    pb = np.array([np.interp(b, s, ref[:, k]) for k in range(3)])
    return np.vstack([pa, inner, pb])


def _scene_route(rid: str, route: Route, paths: Mapping[str, Path3D]) -> SceneRoute:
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


def triangulate_views(
    views: Sequence[ViewResult],
    masks: Mapping[str, NDArray[np.bool_]],
    surfaces: Surfaces | None = None,
) -> list[ViewResult]:
    """path3Ds of every view by triangulation across views: without ``surfaces`` the
    triangulated points themselves; with opaque ``surfaces`` the projections, refined where
    triangulated (see :func:`perception.scene.fusion.triangulated_path3ds`)."""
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


def run_scene(
    views: Sequence[SceneView | ViewResult],
    surfaces: Surfaces | None,
    *,
    designed: Sequence[DesignedRoute] | None = None,
    eps: float = EPSILON,
    refine: bool = True,
) -> tuple[SceneNet, list[Identification] | None]:
    """Views → scene route network → (with a design) the cables identified.

    ``views`` may mix inputs (:class:`SceneView`) and views that already failed
    (:func:`failed_view`): those are reported, and the rest of the scene is still processed.
    ``surfaces=None`` triangulates across views instead of projecting (``--surface none``).
    Opaque surfaces (primitives, scans: approximations of where cables lie) are refined by
    triangulation where ``refine``; design ribbons, which lie on the designed centrelines,
    are projected onto alone.
    """
    across = surfaces is None or (refine and surfaces.opaque)
    results = [
        v
        if isinstance(v, ViewResult)
        else extract_view(v.name, v.image, v.mask, v.camera, None if across else surfaces)
        for v in views
    ]
    if across:
        masks = {v.name: clean_mask(v.mask) for v in views if isinstance(v, SceneView)}
        results = triangulate_views(results, masks, surfaces)
    net = build_network(results, eps=eps)
    return net, (identify(net, designed) if designed else None)


# ---------------------------------------------------------------------------------------------
# identification


def identify(
    net: SceneNet,
    designed: Sequence[DesignedRoute],
    *,
    tolerance: float = TOLERANCE,
    coverage_required: float = COVERAGE_REQUIRED,
    samples: int = 200,
) -> list[Identification]:
    """Assign one candidate route to each designed cable, one-to-one (see the module notes).

    Returns
    -------
    list of Identification
        In the order of ``designed``; ``route`` is ``None`` where there are fewer candidates
        than cables.
    """
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial import cKDTree

    if not designed:
        return []
    design = [(d.id, resample(np.asarray(d.polyline, float), STEP), d) for d in designed]
    routes = [(r, resample(r.polyline, STEP)) for r in net.routes]
    n_c, n_r = len(design), len(routes)
    cost = np.full((n_c, max(n_r, 1)), 10.0)
    cover = np.zeros((n_c, max(n_r, 1)))
    term = np.full((n_c, max(n_r, 1), 2), np.inf)
    trees = [cKDTree(pts) for _, pts, _ in design]
    boxes = [(pts.min(0) - tolerance, pts.max(0) + tolerance) for _, pts, _ in design]
    for j, (_, pts) in enumerate(routes):
        rtree = cKDTree(pts)
        lo_r, hi_r = pts.min(0), pts.max(0)
        for i, (_, dpts, d) in enumerate(design):
            lo, hi = boxes[i]
            if np.any(hi < lo_r) or np.any(hi_r < lo):
                continue
            cov = float(np.mean(rtree.query(dpts, distance_upper_bound=tolerance)[0] <= tolerance))
            prec = float(
                np.mean(trees[i].query(pts, distance_upper_bound=tolerance)[0] <= tolerance)
            )
            gaps = _terminal_gaps(d, pts)
            gap = float(np.mean(gaps)) if len(gaps) else 0.0
            cover[i, j] = cov
            term[i, j, : len(gaps)] = gaps
            cost[i, j] = (1.0 - cov) + (1.0 - prec) + min(gap / _TERMINAL_SCALE, 1.0)
    rows, cols = (
        linear_sum_assignment(cost[:, :n_r]) if n_r else (np.array([], int), np.array([], int))
    )
    chosen = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    out = []
    for i, (cid, dpts, d) in enumerate(design):
        pick = chosen.get(i)
        if pick is None or cost[i, pick] >= 10.0:
            out.append(Identification(cid, None, False, 0.0, (), None, None, None))
            continue
        route, rpts = routes[pick]
        cov = float(cover[i, pick])
        err = route_error(route.polyline, np.asarray(d.polyline, float), samples=samples)
        prof_s, prof_d = _profile(dpts, rpts)
        out.append(
            Identification(
                cid,
                route.id,
                cov >= coverage_required,
                cov,
                tuple(float(x) for x in term[i, pick] if np.isfinite(x)),
                err,
                prof_s,
                prof_d,
                _excursions(prof_s, prof_d, tolerance),
            )
        )
    return out


def route_error(
    route: NDArray[np.float64], design: NDArray[np.float64], *, samples: int = 200
) -> NDArray[np.float64]:
    """Fig. 8's error: ``samples`` points spread evenly along the route, each one's distance
    to the nearest point of the designed centreline (resampled every 1 mm)."""
    from scipy.spatial import cKDTree

    r = np.asarray(route, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))]
    t = np.linspace(0.0, s[-1], samples)
    pts = np.stack([np.interp(t, s, r[:, k]) for k in range(3)], axis=1)
    return cKDTree(resample(design, 0.001)).query(pts)[0]


def _terminal_gaps(d: DesignedRoute, route: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each designed terminal to the route end it pairs with (best pairing)."""
    t = np.asarray(d.terminals, float).reshape(-1, 3)
    if len(t) == 0:
        return np.empty(0)
    ends = route[[0, -1]]
    dist = np.linalg.norm(t[:, None, :] - ends[None, :, :], axis=2)
    if len(t) == 1:
        return np.array([dist[0].min()])
    straight = dist[0, 0] + dist[1, 1]
    crossed = dist[0, 1] + dist[1, 0]
    return np.array([dist[0, 0], dist[1, 1]] if straight <= crossed else [dist[0, 1], dist[1, 0]])


def _profile(
    design: NDArray[np.float64], route: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    from scipy.spatial import cKDTree

    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(design, axis=0), axis=1))]
    d = cKDTree(resample(route, 0.002)).query(design)[0]
    return s, d


def _excursions(
    s: NDArray[np.float64], d: NDArray[np.float64], tolerance: float
) -> tuple[tuple[float, float, float], ...]:
    far = np.r_[False, d > tolerance, False].astype(np.int8)
    change = np.flatnonzero(np.diff(far))
    return tuple(
        (float(s[a]), float(s[b - 1]), float(d[a:b].max()))
        for a, b in zip(change[::2], change[1::2], strict=True)
    )


# ---------------------------------------------------------------------------------------------
# wire form


def view_reports(net: SceneNet) -> list[ViewReport]:
    """What became of each view, with why it was left out or stands alone."""
    merged_views = {v for p in net.paths if len(p.views) > 1 for v in p.views}
    usable = sum(1 for v in net.views if v.path3ds)
    reports = []
    for v in net.views:
        problem = v.problem
        if problem is None and v.path3ds and v.name not in merged_views and usable > 1:
            problem = "no overlap with another view: its path3Ds stand alone"
        reports.append(
            ViewReport(
                name=v.name,
                paths=len(v.skeleton.paths) if v.skeleton is not None else 0,
                path3ds=len(v.path3ds),
                hit_fraction=v.hits / v.pixels if v.pixels else 0.0,
                problem=problem,
            )
        )
    return reports


def to_schema(
    net: SceneNet,
    identification: Sequence[Identification] | None,
    *,
    surface: str,
    tolerance: float = TOLERANCE,
) -> SceneResult:
    """The network (and identification) as ``schemas.scene`` models."""
    reports = view_reports(net)
    ends = []
    for p in net.paths:
        for side in (0, 1):
            eid = f"{p.id}:{side}"
            pos = p.curve.samples[0 if side == 0 else -1]
            ends.append(
                SceneEnd(
                    id=eid,
                    path=p.id,
                    side=side,
                    position=_pt(pos),
                    free=eid in net.free,
                    views=list(net.end_views.get(eid, ())),
                )
            )
    paths = [
        Path3DModel(
            id=p.id,
            views=list(p.views),
            length=p.curve.length,
            polyline=[_pt(x) for x in p.curve.samples],
            spline=BSpline(
                degree=int(p.curve.spline.k),
                knots=[float(x) for x in p.curve.spline.t],
                control_points=[_pt(x) for x in p.curve.spline.c],
            ),
            ends=[f"{p.id}:0", f"{p.id}:1"],
        )
        for p in net.paths
    ]
    pairs = [
        SceneEndPair(a=a, b=b, cost=c, views=list(v)) for (a, b), (c, v) in net.connections.items()
    ]
    routes = [
        CandidateRoute(
            id=r.id,
            ends=list(r.ends),
            paths=list(r.paths),
            reversed=list(r.reversed),
            length=r.length,
            polyline=[_pt(x) for x in resample(r.polyline, 0.01)],
        )
        for r in net.routes
    ]
    network = SceneNetwork(
        views=reports,
        surface=surface,
        path3ds=paths,
        ends=ends,
        end_pairs=pairs,
        routes=routes,
        truncated=net.truncated,
    )
    if identification is None:
        return SceneResult(network=network)
    cables = []
    for c in identification:
        profile = None
        if c.profile_s is not None and c.profile_d is not None:
            every = max(1, len(c.profile_s) // 400)
            profile = DeviationProfile(
                s=[float(x) for x in c.profile_s[::every]],
                distance=[float(x) for x in c.profile_d[::every]],
                tolerance=tolerance,
                excursions=[Excursion(start=a, stop=b, max_distance=m) for a, b, m in c.excursions],
            )
        cables.append(
            CableIdentification(
                cable=c.cable,
                route=c.route,
                identified=c.identified,
                coverage=c.coverage,
                terminal_distance=list(c.terminal_distance),
                error_median=float(np.median(c.error)) if c.error is not None else None,
                error_p90=float(np.percentile(c.error, 90)) if c.error is not None else None,
                deviation=profile,
            )
        )
    return SceneResult(
        network=network,
        identification=cables,
        cables_designed=len(cables),
        cables_identified=sum(c.identified for c in cables),
    )


def _pt(x: NDArray[np.float64]) -> list[float]:
    return [float(x[0]), float(x[1]), float(x[2])]
