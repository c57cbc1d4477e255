"""Something glued to a cable (a clip, a label): the cable is measured under it, not over it."""

from __future__ import annotations

import numpy as np
import pytest

from perception.stereo import StereoSample, stereo_graph
from perception.stereo import depth as depth_module
from perception.stereo.depth import _bridge_course, backproject, glued_stretches
from tests.perception.table_scene import (
    CAL,
    FX,
    ROW,
    cable_on_table,
    on_table_m,
    table_disparity,
)

CABLE = 10  # its width (px)
CLIP_COLS = slice(350, 370)  # the clip: 20 px along the cable, beside it


def _cable(*, clip: bool, raise_m: float = 0.012) -> StereoSample:
    """A straight cable on the tilted table; with ``clip``, a block glued to its lower side in
    the middle (as wide as the cable again, beyond it) whose top stands ``raise_m`` nearer."""
    half = CABLE // 2
    block = (slice(ROW - half - 2, ROW + half + CABLE + 2), CLIP_COLS, raise_m)
    return cable_on_table(CABLE, [block] if clip else [])


def _longest(sample: StereoSample) -> float:
    return max(s.length for s in stereo_graph(sample).spec.segments)


def test_a_cable_under_a_glued_clip_is_measured_along_the_table() -> None:
    sample = _cable(clip=True)
    graph = stereo_graph(sample)
    (seg,) = graph.spec.segments  # the clip's stub is dropped as a clip
    want = on_table_m()
    assert abs(seg.length - want) < 0.001, (seg.length, want)
    # its course under the clip is on the table, not 12 mm up on the clip's top
    (pts,) = graph.polylines_m.values()
    cols = pts[:, 0] / pts[:, 2] * FX + CAL.cx  # each point's image column and row
    rows = pts[:, 1] / pts[:, 2] * FX + CAL.cy
    near = np.abs(cols - (CLIP_COLS.start + CLIP_COLS.stop) / 2) < 10
    assert near.any()
    under, rows, cols = pts[near], rows[near], cols[near]
    table = backproject(rows, cols, table_disparity(rows, cols), CAL)
    assert np.abs(under[:, 2] - table[:, 2]).max() < 0.001


def test_without_the_rule_the_clip_makes_the_cable_long(monkeypatch: pytest.MonkeyPatch) -> None:
    # the control: measured over the clip's top and round its middle, the cable is millimetres
    # too long, so the test above can fail
    monkeypatch.setattr(depth_module, "glued_stretches", lambda radius: [])
    assert _longest(_cable(clip=True)) - on_table_m() > 0.002


def test_a_plain_cable_measures_as_it_did() -> None:
    (seg,) = stereo_graph(_cable(clip=False)).spec.segments
    assert abs(seg.length - on_table_m()) < 0.001


def test_glued_stretches_are_wide_places_away_from_the_ends() -> None:
    radius = np.full(100, 3.0, np.float32)
    assert glued_stretches(radius) == []
    radius[40:46] = 7.0  # something twice the cable's width and more: with a margin of 2 × 7 px
    assert glued_stretches(radius) == [(26, 59)]
    crossing = np.full(100, 3.0, np.float32)
    crossing[40:46] = 4.2  # two cables crossing at right angles: 1.4 × the radius
    assert glued_stretches(crossing) == []
    at_end = np.full(100, 3.0, np.float32)
    at_end[:6] = 8.0  # a junction's blob at the path's end is the junction's business
    at_end[-3:] = 8.0
    assert glued_stretches(at_end) == []
    near_end = np.full(100, 3.0, np.float32)
    near_end[3:6] = 8.0  # the margin stops one pixel short of the end
    assert glued_stretches(near_end) == [(1, 21)]


def test_the_bridged_course_follows_a_bend() -> None:
    # a quarter circle of radius 60 px: a chord under a 20 px component would cut the bend by
    # almost a pixel; the cubic tangent to the path on either side stays on the circle
    angle = np.linspace(0.0, np.pi / 2, 95)
    circle = 60.0 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    xy = circle.copy()
    _bridge_course(xy, 40, 60, 6)
    off = np.abs(np.hypot(xy[:, 0], xy[:, 1]) - 60.0)
    assert off.max() < 0.05
    chord = circle[39] + np.linspace(0, 1, 23)[1:-1, None] * (circle[61] - circle[39])
    assert np.abs(np.hypot(chord[:, 0], chord[:, 1]) - 60.0).max() > 0.5
