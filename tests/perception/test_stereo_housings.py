"""Connector housings at leaf ends: a leaf is measured along its cable, not over its housing."""

from __future__ import annotations

import statistics

import numpy as np
import pytest

from graphs.examples import paper_harness
from perception.stereo import StereoSample, stereo_graph, true_segments
from perception.stereo.depth import TreeDepth, backproject
from perception.stereo.housings import find_housing
from perception.synthetic import SynthKnobs, synthesize
from tests.perception.table_scene import (
    C1,
    CAL,
    ROW,
    cable_on_table,
    on_table_m,
    table_disparity,
)

CABLE, BLOCK, BLOCK_PX = 10, 22, 40  # widths (px) of the cable and its housing; housing length


def _cable(*, housing: bool, raise_m: float = 0.010) -> StereoSample:
    """A straight cable on the tilted table; with ``housing``, its right end in a block wider
    (2.2 cable widths) and ``raise_m`` nearer than the cable's top."""
    half = BLOCK // 2
    block = (slice(ROW - half, ROW + half), slice(C1 - BLOCK_PX, C1), raise_m)
    return cable_on_table(CABLE, [block] if housing else [])


def _as_before(sample: StereoSample) -> float:
    """The length as measured before housings were known: the smoothed 3D path over whatever
    the disparity sees, plus the tip beyond where thinning stops at each free end."""
    graph = stereo_graph(sample)
    (seg,) = graph.tree.segments
    depth = TreeDepth(graph.tree, graph.mask, sample.disparity, CAL, smooth_px=4.0)
    pts = depth.points(seg.pixels)
    tips = depth.tip_m(seg.pixels, float(pts[-1][2])) + depth.tip_m(
        seg.pixels[::-1], float(pts[0][2])
    )
    return depth.length(seg.pixels) + tips


def test_a_leaf_into_a_raised_wider_housing_is_measured_along_the_cable() -> None:
    sample = _cable(housing=True)
    graph = stereo_graph(sample)
    (seg,) = graph.spec.segments
    want = on_table_m()
    assert abs(seg.length - want) < 0.001, (seg.length, want)
    # the housing is reported, about as long as it is (40 px at ~1 m: 29 mm, less the few
    # pixels where the block's corners round the mask's widening)
    assert 0.020 < seg.features["housing_m"] < 0.032
    # measured as before, over the housing's top and into its corner, it comes out long
    assert _as_before(sample) - want > 0.0025


def test_the_housings_stretch_is_held_at_the_cables_depth() -> None:
    graph = stereo_graph(_cable(housing=True))
    (pts,) = graph.polylines_m.values()
    far = pts[np.argmax(pts[:, 0])]  # the face end
    row, col = np.array([ROW - 0.5]), np.array([C1 - 0.5])
    table = backproject(row, col, table_disparity(row, col), CAL)[0]
    # on the table's plane, not 10 mm up on the housing's top
    assert abs(far[2] - table[2]) < 0.0015


def test_a_leaf_without_a_housing_measures_as_before() -> None:
    sample = _cable(housing=False)
    graph = stereo_graph(sample)
    (seg,) = graph.spec.segments
    assert "housing_m" not in seg.features
    assert seg.length == pytest.approx(_as_before(sample), abs=1e-5)
    assert abs(seg.length - on_table_m()) < 0.001


def test_a_wide_tip_at_the_tables_level_is_no_housing() -> None:
    # a shadow or stain widens the mask at the tip, but lies on the table, a cable diameter
    # (10 px at ~1 m: 7 mm) below the cable's top: measured as a plain cable, not a housing
    flat = _cable(housing=True, raise_m=-0.007)
    (seg,) = stereo_graph(flat).spec.segments
    assert "housing_m" not in seg.features
    (seg,) = stereo_graph(_cable(housing=True, raise_m=0.002)).spec.segments
    assert "housing_m" in seg.features  # a housing only a little taller than the cable


def test_a_plain_cable_end_is_no_housing_and_a_wider_end_is() -> None:
    plain, housed = _cable(housing=False), _cable(housing=True)
    for sample, found in ((plain, False), (housed, True)):
        graph = stereo_graph(sample)
        (seg,) = graph.tree.segments
        path = seg.pixels if seg.pixels[-1][1] > seg.pixels[0][1] else seg.pixels[::-1]
        assert (find_housing(path, graph.mask, graph.tree.width_px) is not None) is found
        # the left end is a plain cable end either way
        assert find_housing(path[::-1], graph.mask, graph.tree.width_px) is None


def _leaf_errors(seed: int, connectors: float) -> tuple[list[float], int]:
    """|observed − true| of the paper harness's untruncated leaves seen on one design leaf,
    and how many of them were found to end in a housing."""
    topology = paper_harness()
    sample = synthesize(topology, seed=seed, knobs=SynthKnobs(connectors=connectors))
    assert sample.truth is not None and sample.segments is not None
    graph = stereo_graph(sample, expected_leaves=6)
    ids = [s.id for s in sample.truth.segments]
    true_length = {s.id: s.length_m for s in sample.truth.segments}
    on = true_segments(graph, sample.segments, ids)
    deg = graph.tree.degree()
    errors, housed = [], 0
    for seg, spec in zip(graph.tree.segments, graph.spec.segments, strict=True):
        if (deg[seg.a] == 1) == (deg[seg.b] == 1) or spec.truncated or len(on[spec.id]) != 1:
            continue
        errors.append(abs(spec.length - true_length[next(iter(on[spec.id]))]))
        housed += "housing_m" in spec.features
    return errors, housed


def test_synthesized_leaves_in_housings_are_as_accurate_as_plain_leaves() -> None:
    housed_errors, plain_errors = [], []
    for seed in (1000, 1001):
        errors, housed = _leaf_errors(seed, 1.0)
        assert housed == len(errors) >= 5  # every leaf ends in a housing, and each is found
        housed_errors += errors
        errors, housed = _leaf_errors(seed, 0.0)
        assert housed == 0  # no plain leaf is taken for one
        plain_errors += errors
    mean_housed = statistics.fmean(housed_errors)
    mean_plain = statistics.fmean(plain_errors)
    assert mean_housed < mean_plain + 0.0015, (mean_housed, mean_plain)
