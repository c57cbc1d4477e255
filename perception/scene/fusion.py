"""path3Ds: projection onto the laying surfaces, B-spline fit and cross-view merging.

CVF-DLO §III-B, in three steps:

1. **Projection** (:func:`view_path3ds`). The ray from the optical centre through each
   pixel of a skeleton path meets the cable-laying surfaces (:mod:`perception.scene.surfaces`);
   the hits, in the path's order, are the path's *path3D*. Rays that miss, and jumps where
   consecutive hits land far apart (a depth discontinuity: the ray slipped onto another
   surface), cut a path into pieces; a piece keeps a path end only where it reaches it.
2. **Fit** (:func:`fit_bspline`). Each path3D is fitted with a quasi-uniform (clamped,
   uniform interior knots) cubic B-spline with ``m + 1`` control points,
   ``m = max(round(N / 100), 6)`` for ``N`` points (Eq. 9), by least squares over the
   chord-length parameter (:func:`scipy.interpolate.make_lsq_spline`).
3. **Merge** (:func:`merge_path3ds`). Path3Ds of two views whose viewing directions differ
   by less than the horizontal field of view are compared: both curves are discretised
   every ``step`` (5 mm), a KD-tree of one gives each point of the other its nearest
   neighbour, pairs closer than ``ε`` = 15 mm are adjacent (Eq. 10), and the two are one
   cable stretch when the adjacent pairs form one continuous run at least ``min_overlap``
   long. Beyond the paper, the run must also be *end-consistent*: at each end of the run
   one of the two curves ends (within ``end_tol``), as two views' coverage of one stretch
   must; two branches that leave a bifurcation side by side are close for a few
   centimetres and then part, and are not merged. Overlapping path3Ds are merged
   progressively (the longest first, then each one overlapping what is merged so far, as
   in the paper's Fig. 4b): a reference polyline grows by the parts of each newcomer
   beyond its ends, every member's points are placed on it by their arc length ``s`` and
   the union is refitted. Each member's path ends are carried, with their ``s``, so that
   the End Pairs of every view can be moved onto the merged path3Ds
   (:mod:`perception.scene.network`).

References
----------
.. [CVF-DLO] the seed paper ``000_960795ffa2cb823f``, §III-B, Eqs. 9–10, Fig. 4.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from perception.dlo.skeleton import Skeleton
from perception.scene.camera import PinholeCamera
from perception.scene.surfaces import Surfaces

__all__ = [
    "EPSILON",
    "STEP",
    "CarriedEnd",
    "Curve",
    "EndKey",
    "Overlap",
    "Path3D",
    "ViewSkeleton",
    "control_count",
    "find_overlap",
    "fit_bspline",
    "locate",
    "merge_path3ds",
    "resample",
    "smoothest_hits",
    "triangulated_path3ds",
    "view_path3ds",
]

#: ε of Eq. 10 (m): path3Ds closer than this are adjacent.
EPSILON: Final = 0.015
#: Discretisation step of the curves (m).
STEP: Final = 0.005
#: An adjacent run must be this long (m), or cover this share of the shorter curve.
MIN_OVERLAP: Final = 0.05
MIN_OVERLAP_SHARE: Final = 0.6
#: A run "reaches" a curve's end when it stops this close to it (m).
END_TOL: Final = 0.04
#: Consecutive hits farther apart than this (m) are a depth discontinuity.
MAX_JUMP: Final = 0.05
#: More missed pixels than this in a row cut a path.
MAX_GAP: Final = 25
#: Pieces with fewer projected points are dropped.
MIN_POINTS: Final = 8
#: A piece keeps its path's end when it starts (stops) within this many pixels of it; a
#: shorter piece cut off at a path's end is dropped.
END_SLACK: Final = 30

#: A path end of one view: ``(view, path index, side)``.
EndKey = tuple[str, int, int]


@dataclass(frozen=True, slots=True, eq=False)
class Curve:
    """A fitted B-spline and its samples every :data:`STEP` along the arc.

    Attributes
    ----------
    spline : scipy.interpolate.BSpline
        ``C(u)`` for ``u`` in ``[0, 1]``; 3-D values.
    samples : (K, 3) ndarray
        Points every ``step`` of arc length, both ends included.
    length : float
        Arc length (m).
    """

    spline: Any
    samples: NDArray[np.float64]
    length: float


@dataclass(frozen=True, slots=True)
class CarriedEnd:
    """A view's path end carried onto a path3D.

    ``s`` is where it sits (arc length along the path3D's reference, m); ``inward`` is +1
    where the member path lies at larger ``s`` than the end, −1 where at smaller ``s``.
    """

    key: EndKey
    s: float
    inward: int
    point: tuple[float, float, float]


@dataclass(frozen=True, slots=True, eq=False)
class Path3D:
    """A cable stretch on the laying surfaces, seen in one view or merged from several.

    Attributes
    ----------
    id : str
    views : tuple of str
        The views whose paths it holds.
    points : (N, 3) ndarray
        The projected points, ordered along the stretch.
    s : (N,) ndarray
        Arc length of each point along :attr:`reference` (non-decreasing).
    reference : (R, 3) ndarray
        The polyline ``s`` is measured on (the points themselves for a single view).
    curve : Curve
    carried : tuple of CarriedEnd
        The path ends of the views that lie on this path3D.
    members : tuple of str
        Ids of the single-view path3Ds merged into it (itself for a single view).
    refined : (N, 3) ndarray, optional
        Where triangulation across views corrected the surface hits (:func:`triangulated_path3ds`
        with surfaces):
        each point moved along its ray to the cable; ``None`` when nothing was triangulated.
    anchored : (N,) ndarray of bool, optional
        Which refined points were triangulated themselves (the others carry the offset of
        the nearest triangulated ones).
    """

    id: str
    views: tuple[str, ...]
    points: NDArray[np.float64]
    s: NDArray[np.float64]
    reference: NDArray[np.float64]
    curve: Curve
    carried: tuple[CarriedEnd, ...]
    members: tuple[str, ...]
    refined: NDArray[np.float64] | None = None
    anchored: NDArray[np.bool_] | None = None

    def subset(self, sel: NDArray[np.bool_]) -> tuple[Any, Any]:
        """``refined`` and ``anchored`` of the points ``sel`` (``None`` stays ``None``)."""
        if self.refined is None or self.anchored is None:
            return None, None
        return self.refined[sel], self.anchored[sel]

    @property
    def length(self) -> float:
        """Reference length (m): the ``s`` range the ends are placed on."""
        return float(self.s[-1] - self.s[0]) if len(self.s) else 0.0


@dataclass(frozen=True, slots=True)
class Overlap:
    """An end-consistent run of adjacent points of two discretised curves (Eq. 10).

    ``a_run`` and ``b_run`` are index ranges (inclusive) into the two sample arrays;
    ``reversed`` says the second curve runs against the first.
    """

    a_run: tuple[int, int]
    b_run: tuple[int, int]
    length: float
    reversed: bool


# ---------------------------------------------------------------------------------------------
# fit


def control_count(n_points: int) -> int:
    """``m + 1`` control points for ``N`` path points, ``m = max(round(N / 100), 6)`` (Eq. 9)."""
    return max(round(n_points / 100), 6) + 1


def fit_bspline(
    points: ArrayLike,
    *,
    parameter: ArrayLike | None = None,
    controls: int | None = None,
    step: float = STEP,
) -> Curve:
    """Least-squares quasi-uniform cubic B-spline through ordered points (Eq. 9).

    Parameters
    ----------
    points : (N, 3) array_like
        Ordered points, N ≥ 2.
    parameter : (N,) array_like, optional
        Non-decreasing curve parameter of each point (default: chord length).
    controls : int, optional
        Number of control points (default :func:`control_count` of N), reduced where too
        few distinct parameters support it; fewer than 4 distinct parameters give a
        polyline of degree 1.
    step : float
        Sampling step of :attr:`Curve.samples` (m).

    Raises
    ------
    ValueError
        Fewer than two points, or a parameter of another length or decreasing.
    """
    from scipy.interpolate import make_lsq_spline

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        raise ValueError(f"a curve needs at least two points, got {len(p)}")
    if parameter is None:
        u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    else:
        u = np.asarray(parameter, dtype=np.float64).reshape(-1)
        if len(u) != len(p) or np.any(np.diff(u) < 0):
            raise ValueError("parameter must be non-decreasing, one value per point")
    span = u[-1] - u[0]
    if span <= 0:
        raise ValueError("the points do not spread along the curve (zero length)")
    x = (u - u[0]) / span
    distinct = len(np.unique(np.round(x, 9)))
    n = min(controls or control_count(len(p)), distinct)
    degree = 3 if n >= 4 else 1
    n = max(n, degree + 1)
    spline = None
    while spline is None:
        knots = np.r_[
            np.zeros(degree + 1), np.linspace(0, 1, n - degree + 1)[1:-1], np.ones(degree + 1)
        ]
        try:
            spline = make_lsq_spline(x, p, knots, k=degree)
            if not np.all(np.isfinite(spline.c)):
                spline = None
                raise ValueError("singular least-squares system")
        except (ValueError, np.linalg.LinAlgError):  # Schoenberg–Whitney fails: coarser
            if n <= degree + 1:
                if degree == 1:
                    raise
                degree, n = 1, 2
            else:
                n = max(degree + 1, n // 2)
    samples, length = _sample(spline, step)
    return Curve(spline, samples, length)


def resample(polyline: ArrayLike, step: float) -> NDArray[np.float64]:
    """Points every ``step`` of arc length along a polyline (both ends kept)."""
    p = np.asarray(polyline, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        return p.copy()
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    if s[-1] <= 0:
        return p[:1].copy()
    n = max(math.ceil(s[-1] / step), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def locate(
    polyline: ArrayLike, points: ArrayLike, *, step: float = 0.002
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Arc length of the nearest point of ``polyline`` to each point, and the distance.

    The polyline is resampled every ``step`` (m) and searched with a KD-tree, so ``s`` and
    the distance are within ``step / 2`` of exact.
    """
    from scipy.spatial import cKDTree

    dense = resample(polyline, step)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    d, i = cKDTree(dense).query(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    return s[i], d


# ---------------------------------------------------------------------------------------------
# projection


def view_path3ds(
    view: str,
    camera: PinholeCamera,
    skeleton: Skeleton,
    surfaces: Surfaces,
    *,
    max_jump: float = MAX_JUMP,
    max_gap: int = MAX_GAP,
    min_points: int = MIN_POINTS,
    end_slack: int = END_SLACK,
    step: float = STEP,
) -> tuple[list[Path3D], int, int]:
    """The path3Ds of one view: its skeleton paths projected onto the surfaces (§III-B).

    Returns
    -------
    paths : list of Path3D
        Ids ``{view}/p{path}`` (``.{k}`` appended when a path is cut into pieces).
    pixels, hits : int
        Path pixels cast, and how many met a surface.
    """
    out: list[Path3D] = []
    total = hits = 0
    if not skeleton.paths:
        return out, 0, 0
    # one batch of rays for the whole view
    pixels = np.concatenate([p.pixels for p in skeleton.paths]).astype(np.float64)
    origin, dirs = camera.rays(pixels)
    if surfaces.opaque:
        first = surfaces.cast(origin, dirs).points
    else:
        every, _ = surfaces.cast_all(origin, dirs)
    start = 0
    for path in skeleton.paths:
        n = len(path)
        chunk = slice(start, start + n)
        pts = first[chunk] if surfaces.opaque else smoothest_hits(every[chunk])
        start += n
        total += n
        hits += int(np.isfinite(pts[:, 0]).sum())
        out += _pieces(view, path, pts, max_jump, max_gap, min_points, end_slack, step)
    return out, total, hits


def _pieces(
    view: str,
    path: Any,
    pts: NDArray[np.float64],
    max_jump: float,
    max_gap: int,
    min_points: int,
    end_slack: int,
    step: float,
    refined: NDArray[np.float64] | None = None,
    anchored: NDArray[np.bool_] | None = None,
) -> list[Path3D]:
    """A path's 3-D points (NaN where unknown) → its path3D pieces, ends carried
    (``refined`` / ``anchored``, per pixel, are cut along)."""
    n = len(pts)
    ok = np.isfinite(pts[:, 0])
    runs = _runs(pts, ok, max_jump=max_jump, max_gap=max_gap, min_points=min_points)
    # a short run cut off at a path's end is the ray slipping onto a surface in front
    # near an intersection: drop it, and let the next run keep the path's end
    while len(runs) > 1 and len(runs[0]) < end_slack and runs[1][0] <= 2 * end_slack:
        runs = runs[1:]
    while len(runs) > 1 and len(runs[-1]) < end_slack and runs[-2][-1] >= n - 1 - 2 * end_slack:
        runs = runs[:-1]
    out = []
    for k, idx in enumerate(runs):
        piece = pts[idx]
        carried: list[CarriedEnd] = []
        u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(piece, axis=0), axis=1))]
        if u[-1] <= 0:
            continue
        if not path.closed and idx[0] <= end_slack:
            carried.append(CarriedEnd((view, path.index, 0), 0.0, 1, _tuple(piece[0])))
        if not path.closed and idx[-1] >= n - 1 - end_slack:
            carried.append(CarriedEnd((view, path.index, 1), float(u[-1]), -1, _tuple(piece[-1])))
        name = f"{view}/p{path.index}" + (f".{k}" if len(runs) > 1 else "")
        curve = fit_bspline(piece, parameter=u, step=step)
        fine = None if refined is None else refined[idx]
        anchor = None if anchored is None else anchored[idx]
        out.append(
            Path3D(name, (view,), piece, u, piece, curve, tuple(carried), (name,), fine, anchor)
        )
    return out


def smoothest_hits(
    hits: NDArray[np.float64],
    *,
    rank_penalty: float = 0.001,
    unary: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """One hit per ray along a path: the choice with the least total 3-D length (Viterbi).

    Parameters
    ----------
    hits : (N, K, 3) ndarray
        Candidate hits of each of the path's rays, nearest first, NaN-padded
        (:meth:`~perception.scene.surfaces.Surfaces.cast_all`).
    rank_penalty : float
        Added per rank (m), so that among equally smooth choices the nearer hit wins.
    unary : (N, K) ndarray, optional
        A cost (m) of each candidate of its own (instead of the rank penalty).

    Returns
    -------
    (N, 3) ndarray
        NaN where a ray met nothing.

    Notes
    -----
    Consecutive skeleton pixels are neighbours on the cable, so their points should be
    millimetres apart; a ray that also crosses a surface in front (a ribbon of a cable
    hanging before the wall) offers a hit centimetres away. Dynamic programming over the
    rays — cost of a hit = least cost of a hit of the previous ray plus the distance between
    them — picks the continuous chain. Rays with no hit are skipped; a single-hit path costs
    nothing extra.
    """
    n, k = hits.shape[:2]
    out = np.full((n, 3), np.nan)
    valid = np.isfinite(hits[:, :, 0])
    rows = np.flatnonzero(valid.any(axis=1))
    if len(rows) == 0:
        return out
    if unary is None:
        if k == 1 or not valid[:, 1:].any():
            out[rows] = hits[rows, 0]
            return out
        unary = np.broadcast_to(rank_penalty * np.arange(k), (n, k))
    cost = np.where(valid[rows[0]], unary[rows[0]], np.inf)
    back = np.zeros((len(rows), k), dtype=np.intp)
    for m in range(1, len(rows)):
        prev, cur = hits[rows[m - 1]], hits[rows[m]]
        step = np.linalg.norm(cur[:, None, :] - prev[None, :, :], axis=2)  # (cur, prev)
        total = np.where(np.isfinite(step), step, np.inf) + cost[None, :]
        back[m] = np.argmin(total, axis=1)
        cost = np.where(valid[rows[m]], total[np.arange(k), back[m]] + unary[rows[m]], np.inf)
    j = int(np.argmin(cost))
    for m in range(len(rows) - 1, -1, -1):
        out[rows[m]] = hits[rows[m], j]
        j = int(back[m, j])
    return out


# ---------------------------------------------------------------------------------------------
# triangulation (no surface)


@dataclass(frozen=True, slots=True, eq=False)
class ViewSkeleton:
    """What triangulation needs of a view: its camera, skeleton and cable mask."""

    name: str
    camera: PinholeCamera
    skeleton: Skeleton
    mask: NDArray[np.bool_]


def triangulated_path3ds(
    views: Sequence[ViewSkeleton],
    *,
    fov: float | None = None,
    min_angle: float = math.radians(3.0),
    min_crossing: float = math.radians(20.0),
    max_gap: float = 0.01,
    depth: tuple[float, float] = (0.1, 5.0),
    off_mask_px: float = 3.0,
    contradiction_cost: float = 0.05,
    agree: float = 0.01,
    support_bonus: float = 0.01,
    max_candidates: int = 16,
    max_partners: int = 5,
    surfaces: Surfaces | None = None,
    standoff: float = 0.3,
    surface_cost: float = 0.01,
    unverified_cost: float = 0.02,
    field_window: int = 15,
    step: float = STEP,
) -> dict[str, tuple[list[Path3D], int, int]]:
    """path3Ds without a surface: path points seen in two or more views, triangulated.

    For each pixel ``p`` of a path in view *i* and each other view *j* looking within the
    field of view of *i* (the ``max_partners`` looking most alike), the epipolar line of
    ``p`` in *j* is intersected with *j*'s skeleton paths; each crossing ``q`` (where the
    path crosses the line at more than ``min_crossing``: along the line the match is
    undefined) gives the closest points of the rays through ``p`` and ``q`` — a candidate,
    kept when the rays nearly meet
    (``max_gap``), in front of both cameras within ``depth`` and at least ``min_angle``
    apart. A candidate is checked in every other view that should see it: projected onto
    the background (farther than ``off_mask_px`` from the mask) it is contradicted, which
    costs ``contradiction_cost`` (m) in the choice; each further partner view that gives a
    candidate within ``agree`` of it supports it, which earns ``support_bonus`` (m). (Chain
    length alone would prefer wrong matches nearer the camera, whose chains are shorter.)
    Along the path one candidate per pixel is chosen by :func:`smoothest_hits` (the
    continuous chain), smoothed by a running median of 7; the rest is as with a surface
    (cuts at jumps, B-spline fit).

    **With opaque** ``surfaces`` (a primitive or scan that only approximates where the
    cables lie) the path3Ds are the surface projections, as :func:`view_path3ds` makes them,
    so that views merge as they do on the surface, and triangulation *refines* them
    (:attr:`Path3D.refined`): candidates farther than ``standoff`` from the surfaces are
    dropped; the ray's surface hit joins as one more candidate at ``surface_cost`` (m) plus
    its contradictions (a cable standing off the surface projects, from the other views,
    beside its mask); a triangulated candidate costs ``unverified_cost`` more where its
    partner's epipolar line crossed several paths and no further view supports it (with two
    views every point of the line meets the other ray: no evidence against the surface).
    Where the chain takes a triangulated point, its depth offset from the surface hit is
    kept (zero within ε: on the surface); the offsets, median-filtered over
    ``field_window`` pixels and interpolated along the path (held beyond the last
    triangulated pixel), move every surface hit along its ray.
    Views without a partner keep their surface hits.

    Returns
    -------
    dict of view → (path3Ds, pixels, pixels with a 3-D point)
        With ``surfaces``, the third count is the pixels whose rays met a surface.
    """
    if surfaces is not None and not surfaces.opaque:
        raise ValueError("refining by triangulation needs opaque surfaces (first hits)")
    import cv2

    cams = {v.name: v.camera for v in views}
    far: dict[str, NDArray[np.float32]]
    fov = fov if fov is not None else max(v.camera.horizontal_fov for v in views)
    cos_fov = math.cos(fov)
    # background distance of every view, for the consistency check
    far = {
        v.name: np.asarray(
            cv2.distanceTransform((~v.mask).astype(np.uint8), cv2.DIST_L2, 3), np.float32
        )
        for v in views
    }
    # each view's skeleton as one polyline array with the path it belongs to
    flat: dict[str, tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]] = {}
    for v in views:
        if not v.skeleton.paths:
            continue
        uv = np.concatenate([p.pixels[:, ::-1] + 0.5 for p in v.skeleton.paths]).astype(float)
        label = np.concatenate([np.full(len(p), p.index) for p in v.skeleton.paths])
        tangent = np.concatenate(
            [_tangents(p.pixels[:, ::-1].astype(float)) for p in v.skeleton.paths]
        )
        flat[v.name] = (uv, label[:-1] == label[1:], tangent)
    out: dict[str, tuple[list[Path3D], int, int]] = {}
    for v in views:
        partners = [
            w
            for w in views
            if w.name != v.name
            and w.name in flat
            and float(np.dot(v.camera.forward, w.camera.forward)) >= cos_fov
            and np.linalg.norm(v.camera.center - w.camera.center) > 1e-3
        ]
        # the views looking most alike see most of the same cables
        partners.sort(key=lambda w: -float(np.dot(v.camera.forward, w.camera.forward)))
        partners = partners[:max_partners]
        paths: list[Path3D] = []
        total = found = 0
        for path in v.skeleton.paths:
            n = len(path)
            total += n
            cand: list[NDArray[np.float64]] = []
            for w in partners:
                cand.append(
                    _epipolar_candidates(
                        v.camera,
                        w.camera,
                        path.pixels,
                        *flat[w.name],
                        min_angle=min_angle,
                        min_crossing=min_crossing,
                        max_gap=max_gap,
                        depth=depth,
                    )
                )
            if not cand and surfaces is None:
                continue
            if cand:
                hits, source = _stack_candidates(cand, max_candidates)
            else:
                hits, source = np.full((n, 1, 3), np.nan), np.full((n, 1), -1, np.intp)
            unary = _contradictions(hits, v.name, cams, far, off_mask_px) * contradiction_cost
            support = _support(hits, source, agree)
            unary -= support * support_bonus
            if surfaces is not None:
                # a partner whose epipolar line crossed several paths left the match open
                rivals = (source[:, :, None] == source[:, None, :]) & (source[:, :, None] >= 0)
                ambiguous = rivals.sum(axis=2) > 1
                unary += np.where((support > 0) | ~ambiguous, 0.0, unverified_cost)
                hits, unary = _with_surface(
                    v.camera, path.pixels, hits, unary, surfaces, standoff=standoff
                )
                seen = _contradictions(hits[:, -1:], v.name, cams, far, off_mask_px)
                unary[:, -1] = surface_cost + seen[:, 0] * contradiction_cost
                chosen = smoothest_hits(hits, unary=unary)
                pts = hits[:, -1]
                fine, anchor = _offset_field(v.camera, path.pixels, chosen, pts, field_window)
                found += int(np.isfinite(pts[:, 0]).sum())
                paths += _pieces(
                    v.name, path, pts, MAX_JUMP, MAX_GAP, MIN_POINTS, END_SLACK, step, fine, anchor
                )
                continue
            pts = _running_median(smoothest_hits(hits, unary=unary), 7)
            found += int(np.isfinite(pts[:, 0]).sum())
            paths += _pieces(v.name, path, pts, MAX_JUMP, MAX_GAP, MIN_POINTS, END_SLACK, step)
        out[v.name] = (paths, total, found)
    return out


def _with_surface(
    camera: PinholeCamera,
    pixels: NDArray[np.intp],
    hits: NDArray[np.float64],
    unary: NDArray[np.float64],
    surfaces: Surfaces,
    *,
    standoff: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Triangulated candidates farther than ``standoff`` from the surfaces dropped, and the
    ray's surface hit appended as the last candidate (its cost is set by the caller)."""
    n, k = hits.shape[:2]
    near = surfaces.distance(hits.reshape(-1, 3)).reshape(n, k) <= standoff
    hits = np.where(near[:, :, None], hits, np.nan)
    unary = np.where(near, unary, 0.0)
    origin, dirs = camera.rays(pixels)
    on = surfaces.cast(origin, dirs).points
    return np.concatenate([hits, on[:, None, :]], axis=1), np.c_[unary, np.zeros(n)]


def _offset_field(
    camera: PinholeCamera,
    pixels: NDArray[np.intp],
    chosen: NDArray[np.float64],
    on: NDArray[np.float64],
    window: int,
    on_surface: float = EPSILON,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Every surface hit moved along its ray by the depth offset of the triangulated points
    (see :func:`triangulated_path3ds`); also which pixels were triangulated themselves."""
    origin, dirs = camera.rays(pixels)
    origin = np.broadcast_to(origin, dirs.shape)
    t_on = np.einsum("ij,ij->i", on - origin, dirs)
    t_ch = np.einsum("ij,ij->i", chosen - origin, dirs)
    tri = np.isfinite(t_on) & np.isfinite(t_ch) & (np.linalg.norm(chosen - on, axis=1) > 1e-9)
    idx = np.flatnonzero(tri)
    out = on.copy()
    if len(idx) == 0:
        return out, tri
    off = t_ch[idx] - t_on[idx]
    off[np.abs(off) <= on_surface] = 0.0  # within triangulation's error: on the surface
    if len(idx) >= window:
        from scipy.ndimage import median_filter

        off = median_filter(off, size=window, mode="nearest")
    allx = np.arange(len(pixels))
    field_ = np.interp(allx, idx, off)
    ok = np.isfinite(t_on)
    out[ok] = origin[ok] + dirs[ok] * (t_on[ok] + field_[ok])[:, None]
    return out, tri


def _epipolar_candidates(
    a: PinholeCamera,
    b: PinholeCamera,
    pixels: NDArray[np.intp],
    uv_b: NDArray[np.float64],
    same: NDArray[np.bool_],
    tangent_b: NDArray[np.float64],
    *,
    min_angle: float,
    min_crossing: float,
    max_gap: float,
    depth: tuple[float, float],
) -> NDArray[np.float64]:
    """(N, K, 3) triangulated candidates of path pixels of camera ``a`` against ``b``."""
    n = len(pixels)
    origin_a, dir_a = a.rays(pixels)
    # epipolar line in b of each pixel: through the images of two points of its ray
    near, _ = b.project(origin_a + dir_a * depth[0])
    farp, _ = b.project(origin_a + dir_a * depth[1])
    p0 = np.stack([near[:, 1] + 0.5, near[:, 0] + 0.5, np.ones(n)], axis=1)
    p1 = np.stack([farp[:, 1] + 0.5, farp[:, 0] + 0.5, np.ones(n)], axis=1)
    lines = np.cross(p0, p1)
    norm = np.linalg.norm(lines[:, :2], axis=1)
    ok_line = np.isfinite(norm) & (norm > 0)
    lines[~ok_line] = 0.0
    lines /= np.where(ok_line, norm, 1.0)[:, None]
    # strategy: rows = pixels of a, columns = skeleton pixels of b; a sign change of the
    # signed distance between two consecutive pixels of one path of b is a crossing
    signed = lines[:, :2] @ uv_b.T + lines[:, 2:3]
    change = (signed[:, :-1] * signed[:, 1:] <= 0) & same[None, :] & ok_line[:, None]
    rows, cols = np.nonzero(change)
    if len(rows) == 0:
        return np.full((n, 0, 3), np.nan)
    s0, s1 = signed[rows, cols], signed[rows, cols + 1]
    f = np.where(s0 != s1, s0 / np.where(s0 != s1, s0 - s1, 1.0), 0.5)
    q = uv_b[cols] + f[:, None] * (uv_b[cols + 1] - uv_b[cols])
    tangent = tangent_b[cols]
    along = np.stack([-lines[rows, 1], lines[rows, 0]], axis=1)
    crossing = np.abs(tangent[:, 0] * along[:, 1] - tangent[:, 1] * along[:, 0])
    origin_b, dir_b = b.rays(np.stack([q[:, 1] - 0.5, q[:, 0] - 0.5], axis=1))
    da, db = dir_a[rows], dir_b
    w0 = origin_a - origin_b
    bb = np.sum(da * db, axis=1)
    d_, e_ = da @ w0, db @ w0
    denom = 1.0 - bb**2
    # parallel rays (denom 0) give inf/NaN here; the angle test below drops them
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (bb * e_ - d_) / denom
        tb = (e_ - bb * d_) / denom
        xa = origin_a + da * ta[:, None]
        xb = origin_b + db * tb[:, None]
        gap = np.linalg.norm(xa - xb, axis=1)
    keep = (
        (crossing >= math.sin(min_crossing))
        & (denom >= math.sin(min_angle) ** 2)
        & (ta > depth[0])
        & (ta < depth[1])
        & (tb > depth[0])
        & (tb < depth[1])
        & (gap <= max_gap)
    )
    rows, x = rows[keep], 0.5 * (xa[keep] + xb[keep])
    k = np.bincount(rows, minlength=n).max() if len(rows) else 0
    out = np.full((n, max(k, 0), 3), np.nan)
    if len(rows):
        order = np.argsort(rows, kind="stable")
        rows, x = rows[order], x[order]
        first = np.r_[0, np.flatnonzero(np.diff(rows)) + 1]
        rank = np.arange(len(rows)) - np.repeat(first, np.diff(np.r_[first, len(rows)]))
        out[rows, rank] = x
    return out


def _tangents(uv: NDArray[np.float64], half: int = 4) -> NDArray[np.float64]:
    """Unit tangent of a pixel path over ±``half`` pixels (8-connected steps alone only
    give eight directions)."""
    n = len(uv)
    i = np.arange(n)
    d = uv[np.minimum(i + half, n - 1)] - uv[np.maximum(i - half, 0)]
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)


def _stack_candidates(
    cands: list[NDArray[np.float64]], max_candidates: int
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Candidates of several partner views side by side (valid first, at most
    ``max_candidates``), and the partner each came from (−1 for padding)."""
    n = cands[0].shape[0]
    parts = [c for c in cands if c.shape[1]]
    if not parts:
        return np.full((n, 1, 3), np.nan), np.full((n, 1), -1, np.intp)
    allc = np.concatenate(parts, axis=1)
    src = np.concatenate(
        [np.full(c.shape[:2], j, np.intp) for j, c in enumerate(cands) if c.shape[1]], axis=1
    )
    valid = np.isfinite(allc[:, :, 0])
    src[~valid] = -1
    order = np.argsort(~valid, axis=1, kind="stable")  # valid first
    allc = np.take_along_axis(allc, order[:, :, None], axis=1)[:, :max_candidates]
    src = np.take_along_axis(src, order, axis=1)[:, :max_candidates]
    return allc, src


def _support(
    hits: NDArray[np.float64], source: NDArray[np.intp], agree: float
) -> NDArray[np.float64]:
    """How many other partner views give a candidate within ``agree`` of each candidate."""
    n, k = source.shape
    dist = np.linalg.norm(hits[:, :, None, :] - hits[:, None, :, :], axis=3)  # (n, k, k)
    close = (dist <= agree) & (source[:, :, None] != source[:, None, :])
    close &= (source[:, None, :] >= 0) & (source[:, :, None] >= 0)
    count = np.zeros((n, k))
    for j in range(int(source.max()) + 1 if source.size else 0):  # distinct partner views
        count += np.any(close & (source[:, None, :] == j), axis=2)
    return count


def _running_median(points: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """Running median of the valid points (NaN rows kept), per coordinate."""
    ok = np.flatnonzero(np.isfinite(points[:, 0]))
    if len(ok) < window:
        return points
    from scipy.ndimage import median_filter

    out = points.copy()
    out[ok] = median_filter(points[ok], size=(window, 1), mode="nearest")
    return out


def _contradictions(
    hits: NDArray[np.float64],
    view: str,
    cams: Mapping[str, PinholeCamera],
    far: Mapping[str, NDArray[np.float32]],
    off_mask_px: float,
) -> NDArray[np.float64]:
    """How many other views see each candidate on their background."""
    n, k = hits.shape[:2]
    flat = hits.reshape(-1, 3)
    valid = np.isfinite(flat[:, 0])
    count = np.zeros(len(flat))
    for name, cam in cams.items():
        if name == view:
            continue
        px, _ = cam.project(np.where(valid[:, None], flat, 0.0))
        inside = valid & cam.sees(px) & np.isfinite(px[:, 0])
        margin = 5.0
        inside &= (px[:, 0] > margin) & (px[:, 0] < cam.height - 1 - margin)
        inside &= (px[:, 1] > margin) & (px[:, 1] < cam.width - 1 - margin)
        r = np.clip(np.rint(px[inside, 0]).astype(int), 0, cam.height - 1)
        c = np.clip(np.rint(px[inside, 1]).astype(int), 0, cam.width - 1)
        count[np.flatnonzero(inside)] += far[name][r, c] > off_mask_px
    return count.reshape(n, k)


# ---------------------------------------------------------------------------------------------
# merge


def find_overlap(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    *,
    eps: float = EPSILON,
    min_overlap: float = MIN_OVERLAP,
    min_share: float = MIN_OVERLAP_SHARE,
    end_tol: float = END_TOL,
    step: float = STEP,
) -> Overlap | None:
    """The end-consistent adjacent run of two discretised curves, if there is one (Eq. 10).

    Parameters
    ----------
    a, b : (K, 3), (L, 3) ndarray
        Curves sampled every ``step``.
    eps : float
        Adjacency distance ε (m).
    min_overlap, min_share : float
        The run must be at least ``min(min_overlap, min_share × shorter length)`` long.
    end_tol : float
        How close to a curve's end a run must stop to count as reaching it.
    """
    from scipy.spatial import cKDTree

    if len(a) < 2 or len(b) < 2:
        return None
    d, j = cKDTree(b).query(a, distance_upper_bound=eps)
    close = np.isfinite(d)
    if not close.any():
        return None
    i0, i1 = _longest_run(close)
    len_a, len_b = (len(a) - 1) * step, (len(b) - 1) * step
    run = (i1 - i0) * step
    if run < min(min_overlap, min_share * min(len_a, len_b)):
        return None
    j0, j1 = int(j[i0]), int(j[i1])
    rev = j1 < j0
    tol = round(end_tol / step)
    # at each end of the run, one of the two curves must end
    a_start, a_stop = i0 <= tol, i1 >= len(a) - 1 - tol
    b_lo, b_hi = min(j0, j1) <= tol, max(j0, j1) >= len(b) - 1 - tol
    b_at_a_start = b_hi if rev else b_lo
    b_at_a_stop = b_lo if rev else b_hi
    if not (a_start or b_at_a_start) or not (a_stop or b_at_a_stop):
        return None
    return Overlap((i0, i1), (j0, j1), run, rev)


def merge_path3ds(
    paths: Sequence[Path3D],
    *,
    directions: Mapping[str, NDArray[np.float64]],
    fov: float,
    eps: float = EPSILON,
    min_overlap: float = MIN_OVERLAP,
    end_tol: float = END_TOL,
    step: float = STEP,
) -> tuple[list[Path3D], list[tuple[str, str]]]:
    """Merge the path3Ds of overlapping views (§III-B, Fig. 4b).

    Parameters
    ----------
    paths : sequence of Path3D
        Single-view path3Ds (:func:`view_path3ds`).
    directions : mapping of view → (3,) ndarray
        Unit viewing direction of each view.
    fov : float
        Horizontal field of view (radians): only views closer in direction are compared.

    Returns
    -------
    merged : list of Path3D
        Ids ``s{k}``, in order of their first member; single path3Ds keep their members.
    overlaps : list of (str, str)
        The pairs of path3D ids found adjacent.
    """
    n = len(paths)
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    cos_fov = math.cos(fov)
    edges: dict[int, list[int]] = {i: [] for i in range(n)}
    pairs: list[tuple[str, str]] = []
    for i in range(n):
        for j in range(i + 1, n):
            vi, vj = paths[i].views[0], paths[j].views[0]
            if vi == vj or float(np.dot(directions[vi], directions[vj])) < cos_fov:
                continue
            if not _boxes_meet(paths[i].curve.samples, paths[j].curve.samples, eps):
                continue
            ov = find_overlap(
                paths[i].curve.samples,
                paths[j].curve.samples,
                eps=eps,
                min_overlap=min_overlap,
                end_tol=end_tol,
                step=step,
            )
            if ov is None:
                continue
            edges[i].append(j)
            edges[j].append(i)
            pairs.append((paths[i].id, paths[j].id))
            parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    merged: list[Path3D] = []
    for members in sorted(groups.values(), key=min):
        group = [paths[i] for i in members]
        merged += _merge_group(group, edges, members, eps, min_overlap, end_tol, step)
    return [_renamed(p, f"s{k}") for k, p in enumerate(merged)], pairs


# ---------------------------------------------------------------------------------------------
# private


def _tuple(p: NDArray[np.float64]) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def _sample(spline: Any, step: float) -> tuple[NDArray[np.float64], float]:
    """Points every ``step`` of arc length along a spline on [0, 1]."""
    dense_u = np.linspace(0.0, 1.0, 1024)
    dense = spline(dense_u)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    length = float(s[-1])
    if length <= 0:
        return dense[:1], 0.0
    k = max(math.ceil(length / step), 1)
    u = np.interp(np.linspace(0.0, length, k + 1), s, dense_u)
    return spline(u), length


def _runs(
    pts: NDArray[np.float64],
    ok: NDArray[np.bool_],
    *,
    max_jump: float,
    max_gap: int,
    min_points: int,
) -> list[NDArray[np.intp]]:
    """Indices of each continuous run of hits (cut at long misses and depth jumps)."""
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return []
    step = np.linalg.norm(np.diff(pts[idx], axis=0), axis=1)
    cut = (np.diff(idx) > max_gap + 1) | (step > max_jump)
    bounds = np.r_[0, np.flatnonzero(cut) + 1, len(idx)]
    return [idx[a:b] for a, b in itertools.pairwise(bounds) if b - a >= min_points]


def _longest_run(flags: NDArray[np.bool_]) -> tuple[int, int]:
    """``(first, last)`` index of the longest run of True."""
    padded = np.r_[False, flags, False].astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    starts, stops = change[::2], change[1::2] - 1
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def _boxes_meet(a: NDArray[np.float64], b: NDArray[np.float64], eps: float) -> bool:
    return bool(np.all(a.min(0) - eps <= b.max(0)) and np.all(b.min(0) - eps <= a.max(0)))


def _merge_group(
    group: list[Path3D],
    edges: Mapping[int, list[int]],
    ids: list[int],
    eps: float,
    min_overlap: float,
    end_tol: float,
    step: float,
) -> list[Path3D]:
    """Progressively merge one group of overlapping path3Ds; leftovers stay as they are."""
    if len(group) == 1:
        return group
    by_id = dict(zip(ids, group, strict=True))
    order = sorted(ids, key=lambda i: -by_id[i].curve.length)
    first = order[0]
    ref = by_id[first].curve.samples
    done = [first]
    todo = order[1:]
    progress = True
    while todo and progress:
        progress = False
        for i in list(todo):
            if not any(j in done for j in edges[i]):
                continue
            b = by_id[i].curve.samples
            ov = find_overlap(ref, b, eps=eps, min_overlap=min_overlap, end_tol=end_tol, step=step)
            if ov is None:
                continue
            ref = _extend(ref, b, ov, end_tol, step)
            done.append(i)
            todo.remove(i)
            progress = True
    out = [_combine([by_id[i] for i in done], ref, eps, step)]
    if todo:  # members that fit no longer once the rest was merged: merge among themselves
        out += _merge_group([by_id[i] for i in todo], edges, todo, eps, min_overlap, end_tol, step)
    return out


def _extend(
    ref: NDArray[np.float64],
    b: NDArray[np.float64],
    ov: Overlap,
    end_tol: float,
    step: float,
) -> NDArray[np.float64]:
    """The reference grown by the parts of ``b`` beyond its ends."""
    if ov.reversed:
        b = b[::-1]
        j0, j1 = len(b) - 1 - ov.b_run[0], len(b) - 1 - ov.b_run[1]
    else:
        j0, j1 = ov.b_run
    i0, i1 = ov.a_run
    tol = round(end_tol / step)
    grow_head = i0 <= tol and j0 > 0
    grow_tail = i1 >= len(ref) - 1 - tol and j1 < len(b) - 1
    head = b[:j0] if grow_head else b[:0]
    tail = b[j1 + 1 :] if grow_tail else b[:0]
    core = ref[(i0 if grow_head else 0) : (i1 + 1 if grow_tail else len(ref))]
    return resample(np.vstack([head, core, tail]), step)


def _combine(members: list[Path3D], ref: NDArray[np.float64], eps: float, step: float) -> Path3D:
    """All members' points placed on the reference by arc length, refitted as one curve."""
    if len(members) == 1:
        return members[0]
    pts = np.vstack([m.points for m in members])
    s, d = locate(ref, pts)
    keep = d <= 2.0 * eps
    order = np.argsort(s[keep], kind="stable")
    pts_k, s_k = pts[keep][order], s[keep][order]
    carried = []
    for m in members:
        for c in m.carried:
            (sc,), _ = locate(ref, np.asarray(c.point))
            inner = m.points[len(m.points) // 2]
            (si,), _ = locate(ref, inner)
            carried.append(CarriedEnd(c.key, float(sc), 1 if si >= sc else -1, c.point))
    curve = fit_bspline(pts_k, parameter=s_k, step=step)
    views = tuple(dict.fromkeys(v for m in members for v in m.views))
    names = tuple(n for m in members for n in m.members)
    fine = anchor = None
    if any(m.refined is not None for m in members):
        fine = np.vstack([m.points if m.refined is None else m.refined for m in members])
        anchor = np.concatenate(
            [np.zeros(len(m.points), bool) if m.anchored is None else m.anchored for m in members]
        )
        fine, anchor = fine[keep][order], anchor[keep][order]
    return Path3D("", views, pts_k, s_k, ref, curve, tuple(carried), names, fine, anchor)


def _renamed(p: Path3D, name: str) -> Path3D:
    return Path3D(
        name,
        p.views,
        p.points,
        p.s,
        p.reference,
        p.curve,
        p.carried,
        p.members,
        p.refined,
        p.anchored,
    )
