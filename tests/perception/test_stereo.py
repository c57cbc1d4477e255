"""Stereo sample → observed graph in metres: constructed scenes and synthesized samples."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphs.topology import build_topology
from perception.stereo import (
    InvalidDisparity,
    StereoSample,
    farthest_point_length,
    judge,
    match_overlay,
    match_sample,
    polyline_length,
    stereo_graph,
    true_segments,
)
from perception.synthetic import SynthKnobs, synthesize
from schemas.sample import StereoCalibration
from tests.factories import paper_harness

H, W, FX, B = 600, 800, 1400.0, 0.25
CAL = StereoCalibration(width=W, height=H, fx=FX, fy=FX, cx=W / 2, cy=H / 2, baseline_m=B)


def _scene(arms, *, z=1.0, noise=0.25, width=12, hole=None, seed=0):
    """A star of cables on a fronto-parallel plane at depth ``z`` (m); arm (deg, px)."""
    bg = np.full((H, W, 3), 200, np.uint8)
    img = bg.copy()
    c = (400, 300)
    for ang, length in arms:
        a = np.deg2rad(ang)
        tip = (round(c[0] + length * np.cos(a)), round(c[1] + length * np.sin(a)))
        cv2.line(img, c, tip, (30, 60, 200), width)
    rng = np.random.default_rng(seed)
    disp = np.full((H, W), FX * B / z, np.float32) + rng.normal(0, noise, (H, W)).astype(np.float32)
    if hole is not None:
        disp[hole] = np.nan
    return StereoSample(image=img, disparity=disp, calibration=CAL, background=bg)


def _arm_m(length_px: float, z: float = 1.0, cap_px: float = 6.0) -> float:
    """True length of an arm from the centre to its rounded tip, in metres."""
    return (length_px + cap_px) * z / FX


def test_lengths_in_metres_with_a_hole_in_the_disparity() -> None:
    arms = [(0, 300), (120, 250), (240, 200)]
    sample = _scene(arms, hole=(slice(290, 310), slice(500, 560)))
    graph = stereo_graph(sample, expected_leaves=3)
    assert graph.spec.units == "m" and graph.spec.frame == "camera"
    assert len(graph.spec.segments) == 3
    got = sorted(s.length for s in graph.spec.segments)
    want = sorted(_arm_m(length) for _, length in arms)
    for g, w in zip(got, want, strict=True):
        assert abs(g - w) < 0.02 * w + 0.002, (got, want)
    # depth of every point is the plane's: the hole was bridged, not put at infinity
    for pts in graph.polylines_m.values():
        assert np.all(np.abs(pts[:, 2] - 1.0) < 0.01)


def test_a_short_spur_is_pruned_to_the_designs_leaf_count() -> None:
    sample = _scene([(0, 300), (120, 250), (240, 200), (60, 60)])
    three = stereo_graph(sample, expected_leaves=3)
    assert len(three.tree.leaves) == 3 and len(three.spec.segments) == 3
    # without a design, only leaves shorter than min_leaf_m (25 mm) go: the 60 px arm is 47 mm
    free = stereo_graph(sample)
    assert len(free.tree.leaves) == 4


def test_fewer_leaves_than_the_design_is_reported() -> None:
    graph = stereo_graph(_scene([(0, 300), (180, 250)]), expected_leaves=3)
    assert any("2 leaves seen" in w for w in graph.warnings)


def test_no_valid_disparity_on_the_harness_is_a_clear_error() -> None:
    # valid on the surface around it, invalid wherever the harness is
    sample = _scene([(0, 300), (180, 250)], hole=(slice(250, 350), slice(120, 720)))
    with pytest.raises(InvalidDisparity) as err:
        stereo_graph(sample)
    assert err.value.field == "disparity"


def test_a_mask_of_another_size_is_refused() -> None:
    sample = _scene([(0, 300), (180, 250)])
    with pytest.raises(InvalidDisparity):
        stereo_graph(sample, mask=np.ones((10, 10), bool))


def test_length_estimates_on_a_bent_curve() -> None:
    t = np.linspace(0, np.pi, 400)
    arc = np.column_stack([np.cos(t), np.sin(t), np.zeros_like(t)]) * 0.1  # half circle, r 0.1
    true = np.pi * 0.1
    assert abs(polyline_length(arc) - true) < 1e-4
    # ten farthest points cut the corners of a bend: the paper's estimate is shorter
    assert farthest_point_length(arc) < true


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_synthesized_paper_harness_samples_are_matched_right(seed: int) -> None:
    topology = build_topology(paper_harness())
    sample = synthesize(topology, seed=seed, knobs=SynthKnobs(width=608, height=512, fx=700.0))
    found = match_sample(topology, sample)
    truth = true_segments(found.graph, sample.segments, [s.id for s in sample.truth.segments])
    verdict = judge(topology, found, truth)
    assert verdict.right, verdict.wrong
    overlay = match_overlay(sample.image, found)
    assert overlay.shape == sample.image.shape and overlay.dtype == np.uint8


def test_window_medians_equal_numpys_nanmedian() -> None:
    import warnings

    from perception.stereo.depth import _nan_median_windows

    rng = np.random.default_rng(0)
    values = rng.normal(size=(50, 60)).astype(np.float32)
    values[rng.random(values.shape) < 0.3] = np.nan
    values[10:20, 10:20] = np.nan  # windows with no valid value at all
    rc = np.argwhere(np.ones((46, 56), bool)) + 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
        want = np.array([np.nanmedian(values[r - 2 : r + 3, c - 2 : c + 3]) for r, c in rc])
    assert np.allclose(_nan_median_windows(values, rc, 2), want, equal_nan=True)
