"""Benchmark: how much of each LABD-Syn cable its views fix in depth without a surface.

Run: ``.venv/bin/python bench/scene_views.py [--pixel-sigma PX] [--pose-sigma DEG,M]
[--depth-sigma M]``
(``LOOM_DATA``, default ``../shared/data``).

Issue 17 asks ``--surface none`` for ≥ 10 of the 14 cables identified (80 % of each designed
centreline within 30 mm of its route). This measures how much of each cable the 19 views can
fix in depth at all, using the design only to know where the cable truly is:

1. **Skeleton precision.** The median distance from each view's skeleton pixels (Loom's
   :func:`~perception.dlo.skeleton.skeletonize_mask` of its cleaned mask) to the design
   projected into that view: the pixel error triangulation starts from.
2. **Fixed points.** Each designed cable is sampled at 400 points. A point is *seen* by a view
   when it projects inside the image within 3 px of that view's mask. A pair of views that both
   see it fixes its depth with standard deviation ``σ ≈ e / (sin θ · sin α)`` to first order:
   ``e`` the lateral error of a ray (``PX`` pixels at the point's distance), ``θ`` the angle
   between the two rays, ``α`` the angle between the cable and their epipolar plane (a cable
   running along the epipolar plane has no defined match). A point is *fixed* when some pair
   gives ``σ ≤ M`` (default 20 mm; the identification tolerance is 30 mm). With
   ``--pose-sigma`` each ray's error also holds a pose's turn and shift.
3. **What a smoothness prior could reach.** A cubic spline through the *true* positions of the
   fixed points (exact anchors, interpolated across the gaps) and the share of the centreline
   within 30 mm of it. It is not a bound: points less certain than ``M`` are not lost, only
   left to averaging along the cable, so the answer is read as a function of ``M``.

No anchor: the paper used a scan as the surface. Loom's measured row is ``bench/scene.py``'s
``none`` (0/14).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from perception.dlo.skeleton import skeletonize_mask  # noqa: E402
from perception.image.masks import clean_mask  # noqa: E402
from perception.scene import SceneView, read_design_dir  # noqa: E402
from perception.scene.identify import COVERAGE_REQUIRED, TOLERANCE  # noqa: E402
from perception.scene.path3d import resample  # noqa: E402
from service.cli.eval.scene import read_labd_views  # noqa: E402

SAMPLES = 400
SEEN_PX = 3.0


def _centreline(polyline: list[list[float]], n: int) -> np.ndarray:
    """``n`` points evenly spaced along a designed cable's polyline."""
    p = np.asarray(polyline, dtype=np.float64)
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    return resample(p, length / (n - 1.5))  # ceil(length / step) = n − 1 intervals


def skeleton_offset_px(views: list[SceneView], polylines: list[list[list[float]]]) -> float:
    """Median distance (px) of skeleton pixels to the projected design (those within 4 px).

    The design is sampled every 0.25 mm (about 0.15 px at the cabin's distance), so that the
    nearest sample stands for the nearest point of the projected centreline.
    """
    from scipy.spatial import cKDTree

    cables = [resample(p, 0.00025) for p in polylines]
    out = []
    for v in views:
        sk = skeletonize_mask(clean_mask(v.mask))
        pix = np.concatenate([p.pixels for p in sk.paths]).astype(np.float64)
        proj = []
        for c in cables:
            px, _ = v.camera.project(c)
            proj.append(px[v.camera.sees(px)])
        d, _ = cKDTree(np.concatenate(proj)).query(pix)
        out.append(d[d < 4.0])
    return float(np.median(np.concatenate(out)))


def fixed_points(
    views: list[SceneView],
    dist_to_mask: list[np.ndarray],
    q: np.ndarray,
    pixel_sigma: float,
    pose_sigma: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Per point of a cable: how many views see it, and the best pair's depth σ (m).

    ``pose_sigma`` (radians, m) widens each ray's lateral error by a pose's turn at the
    point's distance and its shift.
    """
    seen, rays, lateral = [], [], []
    for v, dt in zip(views, dist_to_mask, strict=True):
        px, _ = v.camera.project(q)
        inside = v.camera.sees(px)
        rc = np.where(inside[:, None], np.rint(np.nan_to_num(px)), 0).astype(int)
        rc[:, 0] = rc[:, 0].clip(0, dt.shape[0] - 1)
        rc[:, 1] = rc[:, 1].clip(0, dt.shape[1] - 1)
        seen.append(inside & (dt[rc[:, 0], rc[:, 1]] <= SEEN_PX))
        d = q - v.camera.center
        r = np.linalg.norm(d, axis=1)
        rays.append(d / r[:, None])
        pixel = r * pixel_sigma / v.camera.K[0, 0]
        lateral.append(np.sqrt(pixel**2 + (r * pose_sigma[0]) ** 2 + pose_sigma[1] ** 2))
    tangent = np.gradient(q, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    best = np.full(len(q), np.inf)
    for i in range(len(views)):
        for j in range(i + 1, len(views)):
            both = seen[i] & seen[j]
            if not both.any():
                continue
            normal = np.cross(rays[i], rays[j])
            sin_theta = np.linalg.norm(normal, axis=1)
            sin_alpha = np.abs(np.sum(tangent * normal, axis=1)) / np.maximum(sin_theta, 1e-12)
            with np.errstate(divide="ignore"):
                sigma = np.maximum(lateral[i], lateral[j]) / (sin_theta * sin_alpha)
            best = np.where(both, np.minimum(best, sigma), best)
    return np.sum(seen, axis=0), best


def spline_coverage(q: np.ndarray, fixed: np.ndarray) -> float:
    """Share of the centreline within the tolerance of a spline through its fixed points."""
    from scipy.interpolate import CubicSpline
    from scipy.spatial import cKDTree

    idx = np.flatnonzero(fixed)
    if len(idx) < 2:
        return 0.0
    t = np.linspace(0.0, 1.0, len(q))
    fill = CubicSpline(t[idx], q[idx])(np.linspace(t[idx[0]], t[idx[-1]], 10 * len(q)))
    d, _ = cKDTree(fill).query(q)
    return float(np.mean(d <= TOLERANCE))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--pixel-sigma", type=float, help="ray error (px); default: from the skeletons' offset"
    )
    parser.add_argument(
        "--pose-sigma", default="0,0", help="DEG,M: each pose's turn and shift (default exact)"
    )
    parser.add_argument("--depth-sigma", type=float, default=0.02, help="fixed below (m)")
    args = parser.parse_args()
    try:
        degrees, metres = (float(x) for x in args.pose_sigma.split(","))
    except ValueError:
        parser.error(f"--pose-sigma wants DEG,M, got {args.pose_sigma!r}")
    pose_sigma = (np.radians(degrees), metres)
    data = Path(os.environ.get("LOOM_DATA", REPO.parent / "shared" / "data"))
    root = data / "cvf-dlo" / "LABD_Syn"
    if not root.is_dir():
        sys.exit(f"LABD-Syn not found at {root}: set LOOM_DATA")
    from scipy import ndimage

    views = [v for v in read_labd_views(root) if isinstance(v, SceneView)]
    design = read_design_dir(data / "cvf-dlo" / "LABD_design_cables")
    cables = [_centreline(c.polyline, SAMPLES) for c in design]
    dist_to_mask = [ndimage.distance_transform_edt(~(v.mask > 0)) for v in views]
    offset = skeleton_offset_px(views, [c.polyline for c in design])
    # the median of |x| is 0.674 σ for a normal x
    pixel_sigma = args.pixel_sigma if args.pixel_sigma is not None else offset / 0.6745
    print(
        f"LABD-Syn, {len(views)} views: skeleton pixels lie a median {offset:.2f} px from the "
        f"projected design (sigma {offset / 0.6745:.2f} px if normal)"
    )
    print(
        f"a point is fixed where two views give a depth sigma <= {1000 * args.depth_sigma:.0f} mm"
        f" with rays {pixel_sigma:.2f} px off, poses {degrees} deg / {1000 * metres:.0f} mm off\n"
    )
    print(
        f"{'cable':<7} {'length':>7} {'>=1 view':>9} {'>=2 views':>10} {'fixed':>6} {'spline':>7}"
    )
    reached = 0
    for cab, q in zip(design, cables, strict=True):
        count, sigma = fixed_points(views, dist_to_mask, q, pixel_sigma, pose_sigma)
        cover = spline_coverage(q, sigma <= args.depth_sigma)
        reached += cover >= COVERAGE_REQUIRED
        length = float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1)))
        print(
            f"{cab.id:<7} {length:>6.2f}m {np.mean(count >= 1):>9.2f} "
            f"{np.mean(count >= 2):>10.2f} {np.mean(sigma <= args.depth_sigma):>6.2f} "
            f"{cover:>7.2f}"
        )
    print(
        f"\ncables a spline through the exact fixed points brings to 80 %: {reached}/{len(design)} "
        f"(issue 17's target for --surface none: >= 10; Loom measured: bench/scene.py)"
    )


if __name__ == "__main__":
    main()
