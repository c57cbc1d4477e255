"""Stereo sample → observed graph in metres: constructed scenes and synthesized samples."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from graphs.topology import build_topology
from perception.stereo import (
    LENGTH_NOISE,
    InvalidDisparity,
    LengthNoise,
    SegmentEnds,
    StereoOptions,
    StereoSample,
    farthest_point_length,
    judge,
    match_overlay,
    match_sample,
    polyline_length,
    segment_ends,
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


def test_each_segment_reports_its_length_std_from_the_error_model() -> None:
    graph = stereo_graph(_scene([(0, 300), (120, 250), (240, 200)]), expected_leaves=3)
    assert graph.ends == tuple(segment_ends(graph.tree, located=graph.tree.branch_nodes))
    for segment, end in zip(graph.spec.segments, graph.ends, strict=True):
        assert end.leaf and not end.truncated and end.merged == 0 and end.unlocated == 0
        assert segment.length_std is not None and segment.length_std > 0
        assert segment.length_std == pytest.approx(LENGTH_NOISE.std(segment.length, end), abs=1e-5)


def test_ends_at_a_junction_without_a_centre_count_as_unlocated() -> None:
    graph = stereo_graph(_scene([(0, 300), (120, 250), (240, 200)]), expected_leaves=3)
    (node,) = graph.tree.branch_nodes
    assert all(e.unlocated == 0 for e in segment_ends(graph.tree))  # none named: none counted
    ends = segment_ends(graph.tree, located=())
    assert [e.unlocated for e in ends] == [1, 1, 1]
    assert all(e.unlocated == 0 for e in segment_ends(graph.tree, located=[node]))
    wider = LENGTH_NOISE.std(0.2, ends[0])
    assert wider == pytest.approx(
        math.hypot(LENGTH_NOISE.std(0.2, SegmentEnds(leaf=True)), LENGTH_NOISE.unlocated_m)
    )


def test_a_junction_whose_lines_do_not_meet_widens_its_segments_length_std() -> None:
    # Paper harness, development seed 60: at one branch node the lines of the segments do not
    # meet within the junction, so its three segments are measured from where thinning put
    # the node, and the model's unlocated term widens their σ (before it, such segments lay
    # beyond 2σ in three cases of five and a correct harness could be called a mismatch).
    topology = build_topology(paper_harness())
    graph = match_sample(topology, synthesize(topology, seed=60, knobs=SynthKnobs())).graph
    at = [(s, e) for s, e in zip(graph.spec.segments, graph.ends, strict=True) if e.unlocated]
    assert len(at) == 3
    for segment, end in at:
        plain = LENGTH_NOISE.std(segment.length, replace(end, unlocated=0))
        assert segment.length_std == pytest.approx(
            math.hypot(plain, LENGTH_NOISE.unlocated_m), abs=1e-5
        )
    for segment, end in zip(graph.spec.segments, graph.ends, strict=True):
        assert segment.length_std == pytest.approx(LENGTH_NOISE.std(segment.length, end), abs=1e-5)


def test_a_segment_leaving_the_frame_has_a_wider_length_std() -> None:
    # The 0° arm runs out of the image (400 + 500 px > 800): its length is a lower bound.
    graph = stereo_graph(_scene([(0, 500), (120, 250), (240, 200)]), expected_leaves=3)
    by_end = list(zip(graph.spec.segments, segment_ends(graph.tree), strict=True))
    cut = [s for s, e in by_end if e.truncated]
    whole = [s for s, e in by_end if not e.truncated]
    assert len(cut) == 1 and cut[0].truncated and cut[0].length_std is not None
    assert cut[0].length_std > LENGTH_NOISE.std(cut[0].length, SegmentEnds(leaf=True))
    for other in whole:
        assert other.length_std == pytest.approx(
            LENGTH_NOISE.std(other.length, SegmentEnds(leaf=True)), abs=1e-5
        )


def test_segments_at_a_merged_junction_take_the_models_merged_term() -> None:
    # Five arms at one node: thinning splits it into branch points a few pixels apart, which
    # are contracted into one; each of the five segments has one end there. (Loom's fitted
    # model measured no widening for that, s_merged = 0; a model with one applies it.)
    sample = _scene([(0, 300), (72, 250), (144, 280), (216, 260), (288, 240)])
    model = replace(LENGTH_NOISE, merged_m=0.004)
    graph = stereo_graph(sample, expected_leaves=5, options=StereoOptions(length_noise=model))
    assert len(graph.tree.merged_nodes) == 1
    for segment, end in zip(graph.spec.segments, segment_ends(graph.tree), strict=True):
        assert end.merged == 1 and end.leaf
        plain = model.std(segment.length, SegmentEnds(leaf=True))
        assert segment.length_std == pytest.approx(math.hypot(plain, 0.004), abs=1e-5)


def test_the_match_uses_perceptions_length_std() -> None:
    topology = build_topology(paper_harness())
    sample = synthesize(topology, seed=11, knobs=SynthKnobs(width=608, height=512, fx=700.0))
    found = match_sample(topology, sample)
    assert all(s.length_std is not None for s in found.graph.spec.segments)
    # Were every length off by 0.5 m for all perception knows, nothing would be sure.
    blurred = match_sample(
        topology, sample, options=StereoOptions(length_noise=LengthNoise(0.5, 0.0, 0.0, 0.0))
    )
    assert all(s.length_std == pytest.approx(0.5) for s in blurred.graph.spec.segments)
    assert not any(c.sure for c in blurred.result.confidence if c.margin is not None)
    assert any(c.sure for c in found.result.confidence if c.margin is not None)
