"""path3Ds by triangulation across views: without a surface, or refining one.

[CVF-DLO]_ §III-B needs cable-laying surfaces: a path pixel's 3-D point is where its ray meets
them. Without a surface (``--surface none``), or where the surfaces only approximate where the
cables lie (a primitive, a scan), the other views say where the cable is. Beyond [CVF-DLO]_,
:func:`triangulated_path3ds` does this in four steps:

1. **Candidates.** For each pixel ``p`` of a path in view *i* and each other view *j* looking
   within the field of view of *i* (the ``max_partners`` looking most alike), the epipolar
   line of ``p`` in *j* is intersected with *j*'s skeleton paths; each crossing ``q`` (where
   the path crosses the line at more than ``min_crossing``: along the line the match is
   undefined) gives the point where the rays through ``p`` and ``q`` meet — a candidate, kept
   in front of both cameras within ``depth`` and where the rays are at least ``min_angle``
   apart. The two rays always meet: ``q`` lies on the epipolar line of ``p``, so its ray lies
   in the plane of ``p``'s ray and both centres. Two views alone therefore never contradict
   each other's poses or matches (every curve meets every other on epipolar lines); only
   further views can (step 2).
2. **Evidence.** A candidate is checked in every other view that should see it: projected
   onto the background (farther than ``off_mask_px`` from the mask) it is contradicted, which
   costs ``contradiction_cost`` (m) in the choice; each further partner view that gives a
   candidate within ``agree`` of it supports it, which earns ``support_bonus`` (m). (Chain
   length alone would prefer wrong matches nearer the camera, whose chains are shorter.)
3. **Choice.** Along the path one candidate per pixel is chosen by
   :func:`~perception.scene.projection.smoothest_hits` (the continuous chain), smoothed by a
   running median of 7; the rest is as with a surface (cuts at jumps, B-spline fit:
   :func:`~perception.scene.projection.path3d_pieces`).
4. **With opaque surfaces** the path3Ds are the surface projections, as
   :func:`~perception.scene.projection.view_path3ds` makes them, so that views merge as they
   do on the surface, and triangulation *refines* them
   (:attr:`~perception.scene.path3d.Path3D.refined`): candidates farther than ``standoff``
   from the surfaces are dropped; the ray's surface hit joins as one more candidate at
   ``surface_cost`` (m) plus its contradictions (a cable standing off the surface projects,
   from the other views, beside its mask); a triangulated candidate costs ``unverified_cost``
   more where its partner's epipolar line crossed several paths and no further view supports
   it (with two views every point of the line meets the other ray: no evidence against the
   surface). Where the chain takes a triangulated point, its depth offset from the surface
   hit is kept (zero within ε: on the surface); the offsets, median-filtered over
   ``field_window`` pixels and interpolated along the path (held beyond the last
   triangulated pixel), move every surface hit along its ray. Views without a partner keep
   their surface hits.

The knobs of these steps are the fields of :class:`TriangulationParams`.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perception.dlo.skeleton import Path, Skeleton
from perception.scene.camera import PinholeCamera
from perception.scene.path3d import EPSILON, STEP, Path3D
from perception.scene.projection import PieceParams, path3d_pieces, smoothest_hits
from perception.scene.surfaces import Surfaces

__all__ = ["TriangulationParams", "ViewSkeleton", "triangulated_path3ds"]


@dataclass(frozen=True, slots=True, eq=False)
class ViewSkeleton:
    """What triangulation needs of a view: its camera, skeleton and cable mask."""

    name: str
    camera: PinholeCamera
    skeleton: Skeleton
    mask: NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class TriangulationParams:
    """The knobs of :func:`triangulated_path3ds` (see the module notes for each step)."""

    #: Partner views look within this angle of a view (radians); ``None``: the widest
    #: camera's horizontal field of view.
    fov: float | None = None
    #: Rays of a candidate must be at least this far apart in angle (radians).
    min_angle: float = math.radians(3.0)
    #: A partner's path must cross the epipolar line at more than this angle (radians).
    min_crossing: float = math.radians(20.0)
    #: Candidates lie this far in front of both cameras, (near, far) (m).
    depth: tuple[float, float] = (0.1, 5.0)
    #: A candidate projected farther than this from another view's mask (pixels) is
    #: contradicted by that view.
    off_mask_px: float = 3.0
    #: Cost of each contradicting view (m of chain length).
    contradiction_cost: float = 0.05
    #: Candidates of two partner views this close (m) support each other.
    agree: float = 0.01
    #: Bonus of each supporting partner view (m of chain length).
    support_bonus: float = 0.01
    #: Most candidates kept per pixel, over all partners.
    max_candidates: int = 16
    #: Most partner views per view (those looking most alike).
    max_partners: int = 5
    #: With surfaces: candidates farther than this from them are dropped (m).
    standoff: float = 0.3
    #: With surfaces: the cost of keeping a ray's surface hit (m of chain length).
    surface_cost: float = 0.01
    #: With surfaces: extra cost of an ambiguous candidate no other view supports (m).
    unverified_cost: float = 0.02
    #: With surfaces: median window of the depth offsets along a path (pixels).
    field_window: int = 15
    #: Sampling step of the fitted curves (m).
    step: float = STEP


def triangulated_path3ds(
    views: Sequence[ViewSkeleton],
    *,
    surfaces: Surfaces | None = None,
    params: TriangulationParams = TriangulationParams(),
) -> dict[str, tuple[list[Path3D], int, int]]:
    """path3Ds of every view from the path points that two or more views see (module notes).

    Parameters
    ----------
    views : sequence of ViewSkeleton
        Every view's camera, skeleton and cable mask.
    surfaces : Surfaces, optional
        Opaque cable-laying surfaces to refine; ``None``: the triangulated points themselves.
    params : TriangulationParams
        The knobs of the candidates, their evidence and the choice.

    Returns
    -------
    dict of view → (path3Ds, pixels, pixels with a 3-D point)
        With ``surfaces``, the third count is the pixels whose rays met a surface.

    Raises
    ------
    ValueError
        ``surfaces`` that are not opaque (design ribbons).
    """
    if surfaces is not None and not surfaces.opaque:
        raise ValueError("refining by triangulation needs opaque surfaces (first hits)")
    fov = params.fov if params.fov is not None else max(v.camera.horizontal_fov for v in views)
    cos_fov = math.cos(fov)
    ctx = _Context(
        {v.name: v.camera for v in views},
        _background_distances(views),
        _flat_skeletons(views),
        surfaces,
        params,
    )
    pieces = PieceParams(step=params.step)
    out: dict[str, tuple[list[Path3D], int, int]] = {}
    for v in views:
        partners = _partners(v, views, ctx.flat, cos_fov, params.max_partners)
        paths: list[Path3D] = []
        total = found = 0
        for path in v.skeleton.paths:
            total += len(path)
            chosen = _path_points(v, path, partners, ctx)
            if chosen is None:
                continue
            pts, fine, anchor = chosen
            found += int(np.isfinite(pts[:, 0]).sum())
            paths += path3d_pieces(v.name, path, pts, pieces, fine, anchor)
        out[v.name] = (paths, total, found)
    return out


#: A view's skeleton as one polyline: ``(u, v)`` points, whether each point and the next lie
#: on one path, and the unit tangent at each point.
_Flat = tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]


@dataclass(frozen=True, slots=True, eq=False)
class _Context:
    """What every path of every view is triangulated against."""

    cams: Mapping[str, PinholeCamera]
    far: Mapping[str, NDArray[np.float32]]  # background distance of every view (pixels)
    flat: Mapping[str, _Flat]
    surfaces: Surfaces | None
    params: TriangulationParams


def _background_distances(views: Sequence[ViewSkeleton]) -> dict[str, NDArray[np.float32]]:
    """Each view's distance (pixels) to its cable mask, for the consistency check."""
    import cv2

    return {
        v.name: np.asarray(
            cv2.distanceTransform((~v.mask).astype(np.uint8), cv2.DIST_L2, 3), np.float32
        )
        for v in views
    }


def _flat_skeletons(views: Sequence[ViewSkeleton]) -> dict[str, _Flat]:
    """Each view's skeleton as one polyline array with the path it belongs to."""
    flat: dict[str, _Flat] = {}
    for v in views:
        if not v.skeleton.paths:
            continue
        uv = np.concatenate([p.pixels[:, ::-1] + 0.5 for p in v.skeleton.paths]).astype(float)
        label = np.concatenate([np.full(len(p), p.index) for p in v.skeleton.paths])
        tangent = np.concatenate(
            [_tangents(p.pixels[:, ::-1].astype(float)) for p in v.skeleton.paths]
        )
        flat[v.name] = (uv, label[:-1] == label[1:], tangent)
    return flat


def _partners(
    v: ViewSkeleton,
    views: Sequence[ViewSkeleton],
    flat: Mapping[str, _Flat],
    cos_fov: float,
    max_partners: int,
) -> list[ViewSkeleton]:
    """The other views looking within the field of view of ``v``, most alike first."""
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
    return partners[:max_partners]


def _path_points(
    v: ViewSkeleton, path: Path, partners: Sequence[ViewSkeleton], ctx: _Context
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.bool_] | None] | None:
    """One 3-D point per pixel of a path (steps 1–3, or 4 with surfaces), with the refined
    points and which were triangulated (``None`` without surfaces); ``None`` when the view
    has no partner and there is no surface."""
    p = ctx.params
    n = len(path)
    cand = [
        _epipolar_candidates(
            v.camera,
            w.camera,
            path.pixels,
            *ctx.flat[w.name],
            min_angle=p.min_angle,
            min_crossing=p.min_crossing,
            depth=p.depth,
        )
        for w in partners
    ]
    if not cand and ctx.surfaces is None:
        return None
    if cand:
        hits, source = _stack_candidates(cand, p.max_candidates)
    else:
        hits, source = np.full((n, 1, 3), np.nan), np.full((n, 1), -1, np.intp)
    unary = _contradictions(hits, v.name, ctx.cams, ctx.far, p.off_mask_px) * p.contradiction_cost
    support = _support(hits, source, p.agree)
    unary -= support * p.support_bonus
    if ctx.surfaces is not None:
        return _on_surface(v, path, hits, source, unary, support, ctx)
    return _running_median(smoothest_hits(hits, unary=unary), 7), None, None


def _on_surface(
    v: ViewSkeleton,
    path: Path,
    hits: NDArray[np.float64],
    source: NDArray[np.intp],
    unary: NDArray[np.float64],
    support: NDArray[np.float64],
    ctx: _Context,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Step 4: the surface hits of a path, and their refinement by the candidates."""
    p = ctx.params
    assert ctx.surfaces is not None
    # a partner whose epipolar line crossed several paths left the match open
    rivals = (source[:, :, None] == source[:, None, :]) & (source[:, :, None] >= 0)
    ambiguous = rivals.sum(axis=2) > 1
    unary += np.where((support > 0) | ~ambiguous, 0.0, p.unverified_cost)
    hits, unary = _with_surface(
        v.camera, path.pixels, hits, unary, ctx.surfaces, standoff=p.standoff
    )
    seen = _contradictions(hits[:, -1:], v.name, ctx.cams, ctx.far, p.off_mask_px)
    unary[:, -1] = p.surface_cost + seen[:, 0] * p.contradiction_cost
    chosen = smoothest_hits(hits, unary=unary)
    pts = hits[:, -1]
    fine, anchor = _offset_field(v.camera, path.pixels, chosen, pts, p.field_window)
    return pts, fine, anchor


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
    keep = (
        (crossing >= math.sin(min_crossing))
        & (denom >= math.sin(min_angle) ** 2)
        & (ta > depth[0])
        & (ta < depth[1])
        & (tb > depth[0])
        & (tb < depth[1])
    )
    return _by_pixel(rows[keep], 0.5 * (xa[keep] + xb[keep]), n)


def _by_pixel(rows: NDArray[np.intp], x: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Candidates ``x`` of pixels ``rows`` as an (n, K, 3) array, NaN-padded, in the order
    they came per pixel."""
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
