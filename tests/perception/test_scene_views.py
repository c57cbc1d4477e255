"""The depth model of ``bench/scene_views.py``: which cable points two views fix.

The benchmark's verdict on issue 17's ``--surface none`` target rests on its depth model; these
tests check it where the answer is known: a cable across the baseline of two cameras is fixed,
one along it (in the epipolar plane) is not, and pose error widens the depth error.
"""

from __future__ import annotations

import numpy as np

from bench.scene_views import fixed_points, spline_coverage
from perception.scene import PinholeCamera, SceneView

K = np.array([[500.0, 0.0, 160.0], [0.0, 500.0, 120.0], [0.0, 0.0, 1.0]])


def _view(name: str, x: float, points: np.ndarray) -> tuple[SceneView, np.ndarray]:
    """A camera at ``(x, 0, 0)`` looking along +z whose mask holds ``points``' pixels."""
    pose = np.eye(4)
    pose[0, 3] = x
    camera = PinholeCamera(K, pose, 320, 240)
    mask = np.zeros((240, 320), bool)
    px, _ = camera.project(points)
    rc = np.rint(px[camera.sees(px)]).astype(int)
    mask[rc[:, 0], rc[:, 1]] = True
    dist = np.where(mask, 0.0, np.inf)  # seen exactly on the mask
    return SceneView(name, np.zeros((240, 320, 3), np.uint8), mask, camera), dist


def _pair(points: np.ndarray) -> tuple[list[SceneView], list[np.ndarray]]:
    a, da = _view("a", -0.2, points)
    b, db = _view("b", 0.2, points)
    return [a, b], [da, db]


def test_cable_across_the_baseline_is_fixed() -> None:
    cable = np.linspace([0.0, -0.15, 1.0], [0.0, 0.15, 1.0], 50)  # vertical, 1 m away
    views, dist = _pair(cable)
    count, sigma = fixed_points(views, dist, cable, pixel_sigma=0.5)
    assert (count == 2).all()
    # e = 1.02 m · 0.5 px / 500 px ≈ 1 mm; θ ≈ 22.6°, α = 90°: σ ≈ 2.7 mm
    assert np.allclose(sigma, 0.0027, atol=0.0004)
    assert spline_coverage(cable, sigma <= 0.02) == 1.0


def test_cable_along_the_baseline_is_not_fixed() -> None:
    cable = np.linspace([-0.1, 0.0, 1.0], [0.1, 0.0, 1.0], 50)  # in the epipolar plane
    views, dist = _pair(cable)
    count, sigma = fixed_points(views, dist, cable, pixel_sigma=0.5)
    assert (count == 2).all()
    assert (sigma > 1.0).all()
    assert spline_coverage(cable, sigma <= 0.02) == 0.0


def test_pose_error_widens_the_depth_error() -> None:
    cable = np.linspace([0.0, -0.15, 1.0], [0.0, 0.15, 1.0], 50)
    views, dist = _pair(cable)
    _, exact = fixed_points(views, dist, cable, pixel_sigma=0.5)
    _, noisy = fixed_points(views, dist, cable, 0.5, pose_sigma=(np.radians(0.5), 0.005))
    # 0.5° at 1 m is 9 mm of a ray, 5 mm more: each ray ≈ 10 mm off, σ ≈ 27 mm
    assert (noisy > 8 * exact).all()
    assert not (noisy <= 0.02).any()
