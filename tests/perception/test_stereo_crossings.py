"""A harness lying across itself: crossings in the skeleton tree and in the stereo graph."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
import pytest

from perception.stereo.crossings import JunctionReadings
from perception.stereo.graph import StereoGraph, stereo_graph
from perception.stereo.noise import LENGTH_NOISE, SegmentEnds, segment_ends
from perception.stereo.sample import StereoSample
from perception.stereo.tree import SkeletonTree, TreeOptions, pixel_length, skeleton_tree
from schemas.sample import StereoCalibration

if TYPE_CHECKING:
    from perception.stereo import StereoMatch, Verdict
    from perception.synthetic import SynthKnobs

H, W, WIDTH = 500, 640, 9
FX, B = 1400.0, 0.25
CAL = StereoCalibration(width=W, height=H, fx=FX, fy=FX, cx=W / 2, cy=H / 2, baseline_m=B)
CENTRE = (300, 250)  # (x, y) of the harness's one branch node

# A Y: leaf a to the left, leaf b down to the right, and leaf c, which leaves the node up and
# to the right and comes back down across b (at about 95°, or at about 40°).
A = [CENTRE, (80, 250)]
B_LEAF = [CENTRE, (450, 420)]
C_STEEP = [CENTRE, (430, 200), (500, 300), (340, 420)]
C_SHALLOW = [CENTRE, (400, 170), (560, 300), (300, 360)]


def _drawn(points: list[tuple[int, int]]) -> float:
    return float(sum(np.hypot(q[0] - p[0], q[1] - p[1]) for p, q in itertools.pairwise(points)))


def _mask(*polylines: list[tuple[int, int]], width: int = WIDTH) -> np.ndarray:
    m = np.zeros((H, W), np.uint8)
    for line in polylines:
        cv2.polylines(m, [np.array(line, np.int32)], False, 1, width)
    return m > 0


def _ending_near(tree: SkeletonTree, xy: tuple[int, int]) -> int:
    """Index of the segment with an end nearest ``xy`` (x, y)."""
    rc = np.array([xy[1], xy[0]])
    return min(
        range(len(tree.segments)),
        key=lambda i: min(
            np.linalg.norm(tree.segments[i].pixels[0] - rc),
            np.linalg.norm(tree.segments[i].pixels[-1] - rc),
        ),
    )


@pytest.mark.parametrize("c_leaf", [C_STEEP, C_SHALLOW], ids=["95deg", "40deg"])
def test_a_leaf_lying_across_a_branch_keeps_the_designs_topology(
    c_leaf: list[tuple[int, int]],
) -> None:
    tree = skeleton_tree(_mask(A, B_LEAF, c_leaf))
    assert sorted(tree.degree().values()) == [1, 1, 1, 3]
    assert tree.loose_ends == []
    assert len(tree.crossings) == 1
    # the branch node is the drawn one, not a false one at the crossing
    (node,) = tree.branch_nodes
    assert np.hypot(*np.subtract(tree.nodes[node], CENTRE[::-1])) < 6
    # both cables are as long across the crossing as they are where nothing crosses them:
    # b beside a c that stops before it, c beside a b that stops before it (the same node)
    b_short = [CENTRE, (345, 301)]  # 30 % of b
    alone = {
        "b": skeleton_tree(_mask(A, B_LEAF, c_leaf[:-1])),
        "c": skeleton_tree(_mask(A, b_short, c_leaf)),
    }
    for name, leaf in (("b", B_LEAF), ("c", c_leaf)):
        got = pixel_length(tree.segments[_ending_near(tree, leaf[-1])].pixels)
        ref = alone[name]
        want = pixel_length(ref.segments[_ending_near(ref, leaf[-1])].pixels)
        assert abs(got - want) <= 3, (name, got, want)
        # and about as long as drawn (the node sits a few px off the drawn centre, thinning
        # rounds the polyline's corners)
        assert _drawn(leaf) - 16 <= got <= _drawn(leaf) + 6, (name, got)


def test_the_crossing_is_reported_where_the_cables_cross() -> None:
    tree = skeleton_tree(_mask(A, B_LEAF, C_STEEP))
    (crossing,) = tree.crossings
    # b: (300, 250) + t (150, 170); c's last piece: (500, 300) + s (-160, 120); they meet at
    # t = 0.708: (406, 370)
    assert np.hypot(crossing.centre[0] - 370.4, crossing.centre[1] - 406.2) < 4
    assert len(crossing.passes) == 2 and crossing.turn_deg < 20
    ends = segment_ends(tree)
    crossed = {i for i, e in enumerate(ends) if e.crossings}
    b, c = _ending_near(tree, B_LEAF[-1]), _ending_near(tree, C_STEEP[-1])
    assert crossed == {b, c}
    assert [ends[i].crossings for i in (b, c)] == [1, 1]


def test_without_crossings_the_mst_cut_makes_false_leaves() -> None:
    """What resolving crossings changes: the same mask cut open by the MST alone."""
    tree = skeleton_tree(_mask(A, B_LEAF, C_STEEP), options=TreeOptions(crossings=False))
    assert tree.crossings == ()
    assert len(tree.loose_ends) >= 1
    assert sorted(tree.degree().values()) != [1, 1, 1, 3]


def test_a_true_four_way_node_off_any_loop_stays_a_node() -> None:
    out = [(300 + dx, 250 + dy) for dx, dy in ((200, 0), (0, 180), (-200, 0), (0, -200))]
    tree = skeleton_tree(_mask(*[[CENTRE, tip] for tip in out]))
    assert sorted(tree.degree().values()) == [1, 1, 1, 1, 4]
    assert tree.crossings == ()


def test_a_loop_that_is_no_crossing_is_cut_as_before() -> None:
    # a lasso: a cable ending in a ring of radius 60 (the ring meets it in a T: three ends)
    mask = _mask([(60, 250), (300, 250)])
    cv2.circle(mask.view(np.uint8), (360, 250), 60, 1, WIDTH)
    tree = skeleton_tree(mask)
    before = skeleton_tree(mask, options=TreeOptions(crossings=False))
    assert tree.crossings == ()
    assert sorted(tree.degree().values()) == sorted(before.degree().values())
    assert len(tree.loose_ends) == len(before.loose_ends) == 2
    assert len(tree.segments) == len(before.segments)


def test_a_pinhole_ring_beside_a_crossing_is_still_cut_open() -> None:
    mask = _mask(A, B_LEAF, C_STEEP, width=11)
    mask[250, 180] = False  # a one-pixel hole in leaf a: thinning rings it
    tree = skeleton_tree(mask)
    assert len(tree.crossings) == 1
    assert sorted(tree.degree().values()) == [1, 1, 1, 3]


def _sample(upper_nearer_m: float) -> StereoSample:
    """The steep X on a plane 1 m away; cable c raised ``upper_nearer_m`` where it crosses."""
    mask = _mask(A, B_LEAF, C_STEEP)
    disp = np.full((H, W), FX * B / 1.0, np.float32)
    if upper_nearer_m:
        raised = _mask(C_STEEP) & (
            np.hypot(*np.meshgrid(np.arange(W) - 406.2, np.arange(H) - 370.4)) < 45
        )
        disp[raised] = FX * B / (1.0 - upper_nearer_m)
    image = np.where(mask[..., None], 40, 200).astype(np.uint8).repeat(3, axis=2)
    return StereoSample(image=image, disparity=disp, calibration=CAL, mask=mask)


def _length_through(graph: StereoGraph, xy: tuple[int, int]) -> tuple[str, float, float]:
    i = _ending_near(graph.tree, xy)
    seg = graph.spec.segments[i]
    assert seg.length_std is not None  # perception always says how sure a length is
    return seg.id, seg.length, seg.length_std


def test_the_cable_below_is_bridged_not_lifted_onto_the_upper_one() -> None:
    flat = stereo_graph(_sample(0.0))
    lifted = stereo_graph(_sample(0.05))  # c lies 5 cm nearer over the crossing
    b_id, b_flat, _ = _length_through(flat, B_LEAF[-1])
    b_id2, b_lifted, b_std = _length_through(lifted, B_LEAF[-1])
    c_id, c_flat, _ = _length_through(flat, C_STEEP[-1])
    c_id2, c_lifted, _ = _length_through(lifted, C_STEEP[-1])
    # the lower cable's length across the crossing is what it is on the flat table: the
    # upper cable's depth is not read onto it (that would add about 2 × 5 cm)
    assert abs(b_lifted - b_flat) < 0.001
    # the upper one is seen climbing over it
    assert c_lifted > c_flat + 0.02
    (seen,) = lifted.crossings
    assert seen.upper == c_id2 and seen.lower == (b_id2,)
    assert b_id == b_id2 and c_id == c_id2
    # a segment through a crossing is less sure of its length
    plain = LENGTH_NOISE.std(b_lifted, SegmentEnds(leaf=True))
    assert b_std > plain


def test_a_thin_wire_read_a_pixel_wider_on_one_side_still_passes_straight_through() -> None:
    from perception.dlo.crossing import CROSSING_RATIO, CROSSING_TURN, straight_through
    from perception.dlo.skeleton import PathEnd
    from perception.stereo.crossings import WIDTH_SLACK_PX

    # An X: a wire (up/down) read 4.0 px wide above the crossing and 6.4 px below it (the
    # mask's quantised edges), across a cable 8.8 px wide (left/right).
    e = [PathEnd(k, 0, (0, 0), 0) for k in range(4)]
    d = {e[0]: (-1.0, 0.0), e[1]: (1.0, 0.0), e[2]: (0.0, -1.0), e[3]: (0.0, 1.0)}
    wire = {e[0]: 4.0, e[1]: 6.4, e[2]: 8.8, e[3]: 8.8}
    assert not straight_through(e, d, CROSSING_TURN, wire, CROSSING_RATIO)
    assert straight_through(e, d, CROSSING_TURN, wire, CROSSING_RATIO, slack_px=WIDTH_SLACK_PX)
    # a trunk twice as wide as the branch it would continue into is still no crossing
    trunk = {e[0]: 20.0, e[1]: 10.0, e[2]: 10.0, e[3]: 10.0}
    assert not straight_through(e, d, CROSSING_TURN, trunk, CROSSING_RATIO, slack_px=WIDTH_SLACK_PX)


# --- the depth's say: one cable lies on the other --------------------------------------------


def _lift_scene(lift: float, hole: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Disparity and mask of an X of two 9 px cables on a table at 300 px of disparity, its
    centre ``lift`` nearer."""
    fg = _mask([(100, 300), (500, 300)], [(300, 100), (300, 500)])
    disparity = np.full((H, W), 300.0, np.float32)
    yy, xx = np.mgrid[0:H, 0:W]
    disparity[fg] = 300.5
    disparity[(np.hypot(yy - 300, xx - 300) <= 5) & fg] += lift
    if hole:
        disparity[np.hypot(yy - 300, xx - 300) <= 6] = np.nan
    return disparity, fg


def _arms() -> list[np.ndarray]:
    out = []
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        out.append(np.array([[300 + k * dr, 300 + k * dc] for k in range(9, 27)], np.intp))
    return out


def test_the_depth_bears_out_a_cable_lying_on_another_and_not_a_flat_junction() -> None:
    from perception.stereo.depth import LIFT_SHARE, lifted_crossing

    centre = np.array([300.0, 300.0])
    # a diameter (9 px at 300 px of disparity, fx 1400) is 1.9 px of disparity
    lifted = lifted_crossing(*_lift_scene(1.9), FX)
    flat = lifted_crossing(*_lift_scene(0.0), FX)
    assert lifted(centre, _arms(), [9.0] * 4) == pytest.approx(1.0, abs=0.05)  # one diameter
    assert flat(centre, _arms(), [9.0] * 4) < LIFT_SHARE
    # where the crossing hides its own disparity, the depth cannot tell (an X is then judged
    # by the mask alone, a T not resolved)
    hidden = lifted_crossing(*_lift_scene(0.0, hole=True), FX)
    assert hidden(centre, _arms(), [9.0] * 4) is None


def _judged_movo(harness_dir: Path, seed: int, knobs: SynthKnobs) -> tuple[StereoMatch, Verdict]:
    """A movo sample synthesized with ``knobs``, matched, and the judge's verdict on it."""
    from graphs.formats import read_topology
    from graphs.topology import build_topology
    from perception.stereo import judge, match_sample, true_segments
    from perception.synthetic import synthesize
    from service.cli.eval.stereo import min_leaf_length
    from tests.perception.test_synthetic import MOVO

    topology = build_topology(read_topology((harness_dir / MOVO).read_bytes()).topology)
    sample = synthesize(topology, seed=seed, knobs=knobs)
    found = match_sample(topology, sample)
    truth = true_segments(found.graph, sample.segments, [s.id for s in sample.truth.segments])
    shortest = min_leaf_length(topology)
    visible = {s.id for s in sample.truth.segments if s.visible_fraction * s.length_m >= shortest}
    return found, judge(topology, found, truth, visible=visible)


def test_with_the_movo_harness_the_crossing_the_depth_bears_out_is_resolved_first(
    harness_dir,
) -> None:
    # Seed 1015 with two crossings: beside a true crossing, a 4-way branch point of the design
    # sits on the cycle it closes and passes the mask's test straighter; resolved first it
    # left the true crossing as two false branch points (no correspondence embedded).
    from perception.synthetic import SynthKnobs

    found, verdict = _judged_movo(harness_dir, 1015, SynthKnobs(crossings=2))
    assert verdict.right_or_flagged and not verdict.confidently_wrong
    assert len(found.graph.tree.crossings) == 2
    assert "readings" not in found.timings_ms  # the first reading embeds: none other tried


# --- a T: a leaf's tip lying on another cable ---------------------------------------------------

# The lower cable runs left to right; a branch leaves it at (100, 200), loops up and over, and
# its tip comes down onto the lower cable at x = 250: the mask closes a loop there.
T_LOWER = [(40, 200), (380, 200)]
T_BRANCH = [(100, 200), (100, 80), (250, 80), (250, 200)]


def _t_sample(
    lift_m: float, tilt: float = 0.0, *, more: tuple[list[tuple[int, int]], ...] = ()
) -> StereoSample:
    """The T on a plane 1 m away; the branch's last 6 cm climb ``lift_m`` onto the cable.

    ``tilt``: px of disparity per row added everywhere (a table tilted toward the camera);
    ``more``: further 9 px cables on the table.
    """
    mask = _mask(T_LOWER, *more, width=9) | _mask(T_BRANCH, width=7)
    disp = np.full((H, W), FX * B / 1.0, np.float32)
    yy, xx = np.mgrid[0:H, 0:W]
    tip = mask & (np.abs(xx - 250) <= 5) & (yy >= 140) & (yy <= 200)
    depth = 1.0 - lift_m * np.clip((yy[tip] - 140) / 40.0, 0.0, 1.0)
    disp[tip] = FX * B / depth
    disp += np.float32(tilt) * (yy - 200).astype(np.float32)
    image = np.where(mask[..., None], 40, 200).astype(np.uint8).repeat(3, axis=2)
    return StereoSample(image=image, disparity=disp, calibration=CAL, mask=mask)


def test_a_leaf_tip_lying_on_a_cable_ends_there_and_the_cable_runs_on_under_it() -> None:
    graph = stereo_graph(_t_sample(0.009))  # the tip lies on the 9 mm cable
    tree = graph.tree
    degrees = tree.degree()
    # one branch node, where the branch truly leaves; no false node and no loop cut
    assert [tree.nodes[k] for k, d in degrees.items() if d == 3] == [(200, 100)]
    assert not tree.loose_ends
    (crossing,) = tree.crossings
    assert len(crossing.passes) == 1 and len(crossing.tips) == 1
    # the lower cable is one segment from the branch node to its right end, its length
    # measured on the table, not over the tip lying on it
    lower = _ending_near(tree, T_LOWER[-1])
    drawn = _drawn([(100, 200), T_LOWER[-1]]) + 4.5  # cv2's round cap at the end
    assert graph.spec.segments[lower].length == pytest.approx(drawn / FX, abs=0.0015)
    (seen,) = graph.crossings
    branch = graph.spec.segments[_ending_near(tree, (250, 189))].id
    assert seen.upper == branch and seen.lower == (graph.spec.segments[lower].id,)


def test_a_junction_the_depth_sees_flat_is_no_t() -> None:
    # the same mask with the tip at the table's height: by the mask alone it is a branch
    # point whose trunk runs straight on, and the loop is cut as any other
    tree = stereo_graph(_t_sample(0.0)).tree
    assert not tree.crossings
    assert sorted(d for d in tree.degree().values() if d >= 3) == [3, 3]
    # without any depth (the mask alone) no T is made either
    assert not skeleton_tree(_t_sample(0.009).mask).crossings


@pytest.mark.parametrize("tilt", [0.03, -0.03])
def test_a_t_on_a_tilted_table_is_judged_by_its_height_above_the_table(tilt: float) -> None:
    # A table tilted by 0.03 px of disparity per row changes the disparity by about 0.8 px
    # over the 27 px between a tip's climb and its own cable further on, and by 0.3–0.6 px
    # between the climb and the cable under it: as much as the share of a diameter that
    # tells a T from a branch point. Heights above the fitted table plane tell them apart.
    lifted = stereo_graph(_t_sample(0.009, tilt)).tree
    (crossing,) = lifted.crossings
    assert len(crossing.tips) == 1
    flat = stereo_graph(_t_sample(0.0, tilt)).tree
    assert not flat.crossings
    assert sorted(d for d in flat.degree().values() if d >= 3) == [3, 3]


def test_a_t_standing_lower_than_the_bar_opens_a_cycle_nothing_else_opens() -> None:
    # The tip climbs 1.5 mm: about 0.15 of the lower cable's diameter, under the 0.2 that
    # bears a T out but over LEFT_T_SHARE. Nothing else opens the loop it closes, and a cut
    # would make two false leaves and a false node: the T is the better explanation.
    tree = stereo_graph(_t_sample(0.0015)).tree
    (crossing,) = tree.crossings
    assert len(crossing.tips) == 1
    assert [tree.nodes[k] for k, d in tree.degree().items() if d == 3] == [(200, 100)]
    assert not tree.loose_ends
    # a tip that stands lower still is no T: the loop is cut as before
    low = stereo_graph(_t_sample(0.0005)).tree
    assert not low.crossings
    assert sorted(d for d in low.degree().values() if d >= 3) == [3, 3]


def test_a_four_way_node_on_a_t_s_loop_stays_a_node() -> None:
    # A cable leaves the branch node downwards: the node is a 4-way node whose ends pair
    # straight through, an X by the mask, flat by the depth. The tip stands lower than the
    # bar too (1.5 mm), but higher than the node: the T opens the loop and the node stays.
    down = [(100, 200), (100, 330)]
    graph = stereo_graph(_t_sample(0.0015, more=(down,)))
    tree = graph.tree
    (crossing,) = tree.crossings
    assert len(crossing.tips) == 1
    assert [tree.nodes[k] for k, d in tree.degree().items() if d >= 3] == [(200, 100)]
    assert tree.degree()[next(k for k, xy in tree.nodes.items() if xy == (200, 100))] == 4


# --- another reading of a junction, where the design asks for it -----------------------------


def test_a_junction_can_be_read_the_other_way_on_a_rerun() -> None:
    # Every junction that passes the mask's test on a cycle is named by its centre, resolved
    # or not; a rerun on the same mask can leave a resolved one a node, or resolve first one
    # the depth did not bear out (what match_sample asks where the design does not fit).
    lifted = stereo_graph(_t_sample(0.009))
    (crossing,) = lifted.tree.crossings
    assert crossing.centre in lifted.tree.junctions
    kept = stereo_graph(
        _t_sample(0.009),
        mask=lifted.mask,
        table=lifted.table,
        readings=JunctionReadings(avoid=frozenset({crossing.centre})),
    ).tree
    assert not kept.crossings
    assert sorted(d for d in kept.degree().values() if d >= 3) == [3, 3]
    low = stereo_graph(_t_sample(0.0005))
    assert not low.tree.crossings and low.tree.junctions
    (centre,) = [c for c in low.tree.junctions if abs(c[1] - 250) <= 10]
    forced = stereo_graph(
        _t_sample(0.0005), readings=JunctionReadings(first=frozenset({centre}))
    ).tree
    (crossing,) = forced.crossings
    assert len(crossing.tips) == 1
    assert [forced.nodes[k] for k, d in forced.degree().items() if d == 3] == [(200, 100)]


@pytest.mark.parametrize("seed", [1020, 1045])
def test_with_the_movo_harness_a_t_that_does_not_fit_the_design_is_read_again(
    harness_dir, seed: int
) -> None:
    # Seed 1020 (one T): an X the depth cannot judge is resolved before the borne-out T on
    # its cycle. Seed 1045: two T's on one cycle are both borne out, and the straighter is
    # the design's own 4-way node (its branch stands 0.7 of a diameter high where it joins the
    # thicker trunk). Either first reading left a graph that no correspondence embeds.
    from perception.synthetic import SynthKnobs

    found, verdict = _judged_movo(harness_dir, seed, SynthKnobs(tees=1))
    assert verdict.right_or_flagged and not verdict.confidently_wrong
    assert any("does not fit the design" in w for w in found.graph.warnings)
    assert "readings" in found.timings_ms
