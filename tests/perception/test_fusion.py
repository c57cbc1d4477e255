"""path3Ds: B-spline fit (Eq. 9), adjacency runs (Eq. 10), cross-view merging, the choice
among ray hits, and triangulation without a surface (perception.scene.path3d, projection, merge)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from perception.scene.merge import find_overlap, merge_path3ds
from perception.scene.path3d import (
    STEP,
    CarriedEnd,
    Path3D,
    control_count,
    fit_bspline,
    locate,
    resample,
)
from perception.scene.projection import smoothest_hits


def _curve(n: int = 400, length: float = 1.0) -> np.ndarray:
    s = np.linspace(0.0, length, n)
    return np.column_stack([s, 0.08 * np.sin(4 * s), 1.0 + 0.05 * np.cos(3 * s)])


def _single(name: str, view: str, points: np.ndarray) -> Path3D:
    u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    carried = (
        CarriedEnd((view, 0, 0), 0.0, 1, tuple(points[0])),
        CarriedEnd((view, 0, 1), float(u[-1]), -1, tuple(points[-1])),
    )
    return Path3D(
        name, (view,), points, u, points, fit_bspline(points, parameter=u), carried, (name,)
    )


@pytest.mark.parametrize(("n", "controls"), [(10, 7), (640, 7), (660, 8), (1000, 11), (2600, 27)])
def test_control_points_follow_eq_9(n: int, controls: int) -> None:
    assert control_count(n) == controls  # m + 1, m = max(round(N / 100), 6)


def test_fit_is_a_clamped_quasi_uniform_cubic_that_smooths_noise() -> None:
    truth = _curve(900)
    rng = np.random.default_rng(0)
    noisy = truth + rng.normal(scale=0.002, size=truth.shape)
    curve = fit_bspline(noisy)
    spline = curve.spline
    assert spline.k == 3 and len(spline.c) == control_count(900)
    knots = spline.t
    assert np.all(knots[:4] == 0) and np.all(knots[-4:] == 1)
    assert np.allclose(np.diff(knots[3:-3]), np.diff(knots[3:-3])[0])  # uniform interior
    err = cKDTree(resample(truth, 0.0005)).query(curve.samples)[0]
    assert np.median(err) < 0.0015  # below the 2 mm noise
    steps = np.linalg.norm(np.diff(curve.samples, axis=0), axis=1)
    assert np.allclose(steps, STEP, rtol=0.05) and curve.length == pytest.approx(
        steps.sum(), rel=1e-3
    )


def test_fit_handles_few_points_and_refuses_none() -> None:
    line = fit_bspline(np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]]))
    assert line.spline.k == 1 and line.length == pytest.approx(0.2, abs=1e-6)
    with pytest.raises(ValueError):
        fit_bspline(np.zeros((1, 3)))
    with pytest.raises(ValueError):
        fit_bspline(np.zeros((5, 3)))


def test_overlapping_views_of_one_stretch_are_adjacent() -> None:
    pts = resample(_curve(), STEP)
    a, b = pts[:130], pts[90:]
    ov = find_overlap(a, b)
    assert ov is not None and not ov.reversed and ov.length == pytest.approx(0.2, abs=0.02)
    back = find_overlap(a, b[::-1])
    assert back is not None and back.reversed
    inside = find_overlap(pts, pts[40:80])  # one view sees a part of the other's stretch
    assert inside is not None


def test_parallel_cables_and_diverging_branches_are_not_merged() -> None:
    pts = resample(_curve(), STEP)
    assert find_overlap(pts, pts + np.array([0.0, 0.02, 0.0])) is None  # 20 mm apart > ε
    # two branches leaving one junction at 15°: close for a few cm, then apart
    s = np.linspace(0, 0.5, 101)[:, None]
    up = np.hstack([s, s * math.tan(math.radians(7.5)), np.ones_like(s)])
    down = np.hstack([s, -s * math.tan(math.radians(7.5)), np.ones_like(s)])
    assert find_overlap(up, down) is None


def test_merge_joins_three_views_of_one_cable_and_carries_the_outer_ends() -> None:
    truth = _curve(1200, 1.5)
    rng = np.random.default_rng(1)
    parts = [(0, 500), (420, 900), (820, 1200)]
    singles = [
        _single(f"v{k}/p0", f"v{k}", truth[a:b] + rng.normal(scale=0.001, size=(b - a, 3)))
        for k, (a, b) in enumerate(parts)
    ]
    forward = {f"v{k}": np.array([0.0, 0.0, 1.0]) for k in range(3)}
    merged, pairs = merge_path3ds(singles, directions=forward, fov=math.radians(60))
    assert len(merged) == 1 and len(pairs) == 2
    (m,) = merged
    true_length = np.linalg.norm(np.diff(truth, axis=0), axis=1).sum()
    assert m.views == ("v0", "v1", "v2") and m.length == pytest.approx(true_length, abs=0.02)
    assert cKDTree(truth).query(m.curve.samples)[0].max() < 0.004
    ends = {c.key: c.s for c in m.carried}
    outer = sorted([ends[("v0", 0, 0)], ends[("v2", 0, 1)]])
    assert outer[0] < 0.01 and outer[1] > m.length - 0.01
    # views looking apart by more than the field of view are never compared
    apart = {"v0": np.array([0, 0, 1.0]), "v1": np.array([1.0, 0, 0]), "v2": np.array([0, 0, -1.0])}
    separate, _ = merge_path3ds(singles, directions=apart, fov=math.radians(60))
    assert len(separate) == 3


def test_locate_gives_arc_length_and_distance() -> None:
    line = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])
    s, d = locate(line, [[0.5, 0.1, 0], [1.1, 0.5, 0]])
    assert np.allclose(s, [0.5, 1.5], atol=0.002) and np.allclose(d, [0.1, 0.1], atol=0.002)


def test_smoothest_hits_follows_the_continuous_chain() -> None:
    n = 60
    true = np.column_stack([np.linspace(0, 0.12, n), np.zeros(n), np.full(n, 1.2)])
    front = true.copy()
    front[:, 2] = 1.05  # a surface in front, crossed by rays 20..39
    hits = np.full((n, 2, 3), np.nan)
    hits[:, 0] = true
    hits[20:40, 0] = front[20:40]
    hits[20:40, 1] = true[20:40]
    hits[5, :] = np.nan  # a ray that meets nothing
    chosen = smoothest_hits(hits)
    ok = np.isfinite(chosen[:, 0])
    assert not ok[5] and np.allclose(chosen[ok], true[ok])
