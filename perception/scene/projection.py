"""path3Ds from one view: its skeleton paths projected onto the cable-laying surfaces.

[CVF-DLO]_ §III-B: the ray from the optical centre through each pixel of a skeleton path meets
the cable-laying surfaces (:mod:`perception.scene.surfaces`); the hits, in the path's order,
are the path's *path3D*, fitted with a B-spline (:func:`~perception.scene.path3d.fit_bspline`,
Eq. 9). [CVF-DLO]_ leaves out what a projection that goes wrong looks like; two cases cut a
path here, because merging across views (:mod:`perception.scene.merge`) expects one path3D to
be one continuous stretch:

* rays that miss every surface, more than ``max_gap`` pixels in a row;
* jumps where consecutive hits land more than ``max_jump`` apart (a depth discontinuity: the
  ray slipped onto another surface).

A piece keeps a path end (:class:`~perception.scene.path3d.CarriedEnd`) only where it reaches
it, so that End Pairs are carried only from ends that are really there; a short piece cut off
at a path's end is the ray slipping onto a surface in front near an intersection, and is
dropped (:class:`PieceParams`).

Surfaces that are not opaque (design ribbons) offer several hits per ray; the chain of hits
with the least 3-D length is taken (:func:`smoothest_hits`, a Viterbi pass), which
triangulation (:mod:`perception.scene.triangulation`) reuses for its candidates.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.dlo.skeleton import Path, Skeleton
from perception.scene.camera import PinholeCamera
from perception.scene.path3d import STEP, CarriedEnd, Path3D, fit_bspline
from perception.scene.surfaces import Surfaces

__all__ = [
    "END_SLACK",
    "MAX_GAP",
    "MAX_JUMP",
    "MIN_POINTS",
    "PieceParams",
    "path3d_pieces",
    "smoothest_hits",
    "view_path3ds",
]

#: Consecutive hits farther apart than this (m) are a depth discontinuity.
MAX_JUMP: Final = 0.05
#: More missed pixels than this in a row cut a path.
MAX_GAP: Final = 25
#: Pieces with fewer projected points are dropped.
MIN_POINTS: Final = 8
#: A piece keeps its path's end when it starts (stops) within this many pixels of it; a
#: shorter piece cut off at a path's end is dropped.
END_SLACK: Final = 30


@dataclass(frozen=True, slots=True)
class PieceParams:
    """How a path's 3-D points are cut into path3D pieces and fitted (see the module notes)."""

    #: Consecutive hits farther apart than this (m) are a depth discontinuity: a cut.
    max_jump: float = MAX_JUMP
    #: More missed pixels than this in a row cut a path.
    max_gap: int = MAX_GAP
    #: Pieces with fewer projected points are dropped.
    min_points: int = MIN_POINTS
    #: A piece keeps its path's end when it starts (stops) within this many pixels of it.
    end_slack: int = END_SLACK
    #: Sampling step of the fitted curves (m).
    step: float = STEP


def view_path3ds(
    view: str,
    camera: PinholeCamera,
    skeleton: Skeleton,
    surfaces: Surfaces,
    *,
    params: PieceParams = PieceParams(),
) -> tuple[list[Path3D], int, int]:
    """The path3Ds of one view: its skeleton paths projected onto the surfaces.

    [CVF-DLO]_ §III-B: one batch of rays for the whole view, first hits on opaque surfaces,
    :func:`smoothest_hits` among all hits on the others, then :func:`path3d_pieces`.

    Parameters
    ----------
    view : str
        The view's name (the prefix of the path3D ids).
    camera : PinholeCamera
        Its posed camera.
    skeleton : Skeleton
        Its skeleton paths (:func:`~perception.dlo.skeleton.skeletonize_mask`).
    surfaces : Surfaces
        The cable-laying surfaces.
    params : PieceParams
        Where paths are cut and how the pieces are fitted.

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
        out += path3d_pieces(view, path, pts, params)
    return out, total, hits


def path3d_pieces(
    view: str,
    path: Path,
    pts: NDArray[np.float64],
    params: PieceParams = PieceParams(),
    refined: NDArray[np.float64] | None = None,
    anchored: NDArray[np.bool_] | None = None,
) -> list[Path3D]:
    """A path's 3-D points → its path3D pieces, with the path ends they reach carried.

    Parameters
    ----------
    view : str
        The view's name.
    path : Path
        The skeleton path the points belong to (its index names the pieces; an open path
        has ends to carry).
    pts : (N, 3) ndarray
        One 3-D point per path pixel (m), NaN where unknown.
    params : PieceParams
        Where to cut, which pieces to keep, the fitting step.
    refined : (N, 3) ndarray, optional
        Points refined by triangulation, per pixel, cut along with ``pts``.
    anchored : (N,) ndarray of bool, optional
        Which of them were triangulated themselves, cut along likewise.

    Returns
    -------
    list of Path3D
        Ids ``{view}/p{path}`` (``.{k}`` appended when the path is cut into pieces).
    """
    end_slack, step = params.end_slack, params.step
    n = len(pts)
    ok = np.isfinite(pts[:, 0])
    runs = _runs(
        pts, ok, max_jump=params.max_jump, max_gap=params.max_gap, min_points=params.min_points
    )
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

    Not in [CVF-DLO]_, which stops each ray at its first hit: for surfaces that are not
    opaque, and for triangulation's candidates, the choice among several.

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


def _tuple(p: NDArray[np.float64]) -> tuple[float, float, float]:
    """A point as three floats (the form a :class:`CarriedEnd` keeps)."""
    return (float(p[0]), float(p[1]), float(p[2]))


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
