"""The scene synthesizer: geometry, labels and disparity it promises, for the paper and movo."""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from graphs.examples import paper_harness
from graphs.formats import read_topology
from graphs.topology import build_topology
from perception.image.masks import background_mask
from perception.stereo import StereoSample, backproject, read_sample
from perception.synthetic import SynthesisError, SynthKnobs, synthesize, write_synthetic_set
from perception.synthetic.design import built_design, design_of
from perception.synthetic.layout import lay_out
from perception.synthetic.scene import Scene
from schemas.sample import ATTACHMENT_LABEL
from schemas.topology import HarnessTopology

MOVO = "kbl/2018-12-27-volkswagen-vobesng-old-beetle/kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl"
#: A quarter of the camera's pixels with the same field of view: same layouts, faster.
SMALL = SynthKnobs(width=608, height=512, fx=700.0)


@pytest.fixture(scope="module")
def paper() -> StereoSample:
    return synthesize(paper_harness(), seed=0)


@pytest.fixture(scope="module")
def partial() -> StereoSample:
    return synthesize(paper_harness(), seed=4, knobs=SynthKnobs(partial=True))


@pytest.fixture(scope="module")
def movo_design(harness_dir: Path) -> HarnessTopology:
    return read_topology((harness_dir / MOVO).read_bytes()).topology


@pytest.fixture(scope="module")
def movo(movo_design: HarnessTopology) -> StereoSample:
    return synthesize(movo_design, seed=0)


def _design_lengths(sample: StereoSample) -> dict[str, float]:
    return {s.id: s.length for s in sample.truth.topology.segments}


def _adjacent(sample: StereoSample) -> set[frozenset[int]]:
    """Pairs of labels whose design segments share a node."""
    truth = sample.truth
    label = {s.id: s.label for s in truth.segments}
    at_node: dict[str, list[int]] = defaultdict(list)
    for s in truth.topology.segments:
        at_node[s.from_].append(label[s.id])
        at_node[s.to].append(label[s.id])
    return {frozenset((a, b)) for ls in at_node.values() for a in ls for b in ls if a != b}


def _check_geometry(sample: StereoSample) -> None:
    truth = sample.truth
    lengths = _design_lengths(sample)
    positions = {n.id: np.array(n.position_m) for n in truth.nodes}
    for seg, design in zip(truth.segments, truth.topology.segments, strict=True):
        assert seg.id == design.id
        assert seg.length_m == pytest.approx(lengths[seg.id], rel=0.005)
        # The two ends cannot be further apart than the cable between them is long.
        chord = np.linalg.norm(positions[design.from_] - positions[design.to])
        assert chord <= seg.length_m + 0.011
    # 0.8–1.5 m along the optical axis; a surface tilted by 15° reaches further at the edges.
    z = np.array([p[2] for p in positions.values()])
    assert ((z > 0.65) & (z < 1.8)).all()


def _check_labels(sample: StereoSample) -> None:
    truth, labels = sample.truth, sample.segments
    k = len(truth.segments)
    values = set(np.unique(labels).tolist())
    assert values <= {0, ATTACHMENT_LABEL, *range(1, k + 1)}
    for seg in truth.segments:
        if seg.visible_fraction > 0.05:
            assert (labels == seg.label).sum() >= 5, seg.id
    if truth.attachments:
        assert (labels == ATTACHMENT_LABEL).any()
    # Labels touch only where the design segments share a node.
    adjacent = _adjacent(sample)
    kernel = np.ones((5, 5), np.uint8)
    for seg in truth.segments:
        own = (labels == seg.label).astype(np.uint8)
        if not own.any():
            continue
        ring = (cv2.dilate(own, kernel) > 0) & (own == 0)
        for other in set(np.unique(labels[ring]).tolist()) - {0, ATTACHMENT_LABEL}:
            assert frozenset((seg.label, other)) in adjacent, (seg.id, other)


def _heights(sample: StereoSample, where: np.ndarray) -> np.ndarray:
    """Height above the true surface of back-projected pixels (metres, valid disparity only)."""
    rows, cols = np.nonzero(where & np.isfinite(sample.disparity))
    xyz = backproject(rows, cols, sample.disparity, sample.calibration)
    surface = sample.truth.surface
    return (xyz - np.array(surface.point_m)) @ np.array(surface.normal)


def test_paper_design_lengths_are_kept_in_3d(paper: StereoSample) -> None:
    _check_geometry(paper)
    assert all(not s.truncated and s.visible_fraction == 1 for s in paper.truth.segments)
    assert all(n.pixel is not None for n in paper.truth.nodes)


def test_paper_labels_are_consistent_and_segments_do_not_touch(paper: StereoSample) -> None:
    _check_labels(paper)
    assert len(paper.truth.attachments) == 2


def test_nodes_are_seen_on_their_segments(paper: StereoSample) -> None:
    labels = paper.segments
    label = {s.id: s.label for s in paper.truth.segments}
    for node in paper.truth.nodes:
        u, v = (round(c) for c in node.pixel)
        around = set(np.unique(labels[v - 3 : v + 4, u - 3 : u + 4]).tolist())
        incident = {
            label[s.id] for s in paper.truth.topology.segments if node.id in (s.from_, s.to)
        }
        assert around & incident, node.id


def test_harness_lies_on_the_surface_within_a_diameter(paper: StereoSample) -> None:
    cal = paper.calibration
    z = paper.truth.surface.point_m[2]
    sigma_z = z * z * paper.truth.knobs["disparity_noise_px"] / (cal.fx * cal.baseline_m)
    diameter = paper.truth.knobs["default_diameter_m"]
    on = _heights(paper, (paper.segments > 0) & (paper.segments != ATTACHMENT_LABEL))
    share = np.mean((on > -3 * sigma_z) & (on < diameter + 3 * sigma_z))
    assert share > 0.99
    assert np.median(on) > 0.4 * diameter  # the tube's top, not the table
    far = cv2.dilate((paper.segments > 0).astype(np.uint8), np.ones((15, 15), np.uint8)) == 0
    off = _heights(paper, far)
    assert abs(np.median(off)) < sigma_z and np.mean(np.abs(off) < 4 * sigma_z) > 0.99


def test_realism_knobs_take_effect(paper: StereoSample) -> None:
    harness = paper.segments > 0
    invalid = np.isnan(paper.disparity)
    assert 0.025 <= invalid[harness].mean() <= 0.06  # 3 % in blobs
    assert 0.005 <= invalid[~harness].mean() <= 0.03  # the surface's 1 %
    # Image and background differ only on the harness, by sensor noise elsewhere.
    far = cv2.dilate(harness.astype(np.uint8), np.ones((9, 9), np.uint8)) == 0
    diff = paper.image.astype(np.int16) - paper.background.astype(np.int16)
    assert np.abs(diff[far]).mean() < 4
    assert np.abs(diff[harness]).mean() > 25
    mask = background_mask(paper.image, paper.background)
    assert (mask & harness).sum() / (mask | harness).sum() > 0.85


def test_same_seed_same_sample_other_seed_another() -> None:
    a = synthesize(paper_harness(), seed=11, knobs=SMALL)
    b = synthesize(paper_harness(), seed=11, knobs=SMALL)
    c = synthesize(paper_harness(), seed=12, knobs=SMALL)
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.background, b.background)
    np.testing.assert_array_equal(a.segments, b.segments)
    np.testing.assert_array_equal(a.disparity, b.disparity)  # NaN where NaN
    assert a.truth == b.truth
    assert not np.array_equal(a.segments, c.segments)
    assert a.truth.nodes != c.truth.nodes


def test_partial_view_truncates_part_of_the_harness(partial: StereoSample) -> None:
    truth = partial.truth
    lengths = np.array([s.length_m for s in truth.segments])
    seen = np.array([s.visible_fraction for s in truth.segments])
    outside = 1 - float((lengths * seen).sum() / lengths.sum())
    assert 0.1 - 0.01 <= outside <= 0.4 + 0.01
    assert any(s.truncated for s in truth.segments)
    assert all(s.truncated == (s.visible_fraction < 1) for s in truth.segments)
    # A node out of frame has only cut segments.
    truncated = {seg.id for seg in truth.segments if seg.truncated}
    for node in truth.nodes:
        if node.pixel is None:
            ends = [x.id for x in truth.topology.segments if node.id in (x.from_, x.to)]
            assert set(ends) <= truncated, node.id
    _check_geometry(partial)
    _check_labels(partial)
    for s in truth.segments:
        if s.visible_fraction == 0:
            assert not (partial.segments == s.label).any()
    # What is left in view is one piece.
    count, _ = cv2.connectedComponents((partial.segments > 0).astype(np.uint8))
    assert count - 1 == 1


def test_movo_fits_and_keeps_its_lengths(movo: StereoSample) -> None:
    assert len(movo.truth.segments) == 30
    _check_geometry(movo)
    _check_labels(movo)
    assert all(s.visible_fraction == 1 for s in movo.truth.segments)


def test_diameters_come_from_the_design(movo: StereoSample, movo_design: HarnessTopology) -> None:
    """A 10 mm bundle covers about 2.5× the pixels per metre of a 4 mm one."""
    per_metre = defaultdict(list)
    for seg, design in zip(movo.truth.segments, movo_design.segments, strict=True):
        area = int((movo.segments == seg.label).sum())
        per_metre[round(design.diameter, 3)].append(area / seg.length_m)
    ratio = np.median(per_metre[0.01]) / np.median(per_metre[0.004])
    assert 1.8 < ratio < 3.2


def test_a_directed_topology_is_accepted() -> None:
    """Its segments keep their design orientation; labels follow its breadth-first order."""
    spec = paper_harness()
    tree = build_topology(spec)
    sample = synthesize(tree, seed=5, knobs=SMALL)
    assert [s.id for s in sample.truth.segments] == [s.id for s in tree.segments]
    written = {s.id: (s.from_, s.to, s.length) for s in sample.truth.topology.segments}
    assert written == {s.id: (s.from_, s.to, s.length) for s in spec.segments}
    _check_geometry(sample)


def test_a_design_too_big_for_the_view_is_refused() -> None:
    doc = {
        "name": "long",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": 60.0, "diameter": 0.01}],
    }
    with pytest.raises(SynthesisError) as info:
        synthesize(HarnessTopology.model_validate(doc), seed=0)
    assert info.value.field == "topology" and "field of view" in info.value.message


def test_bad_requests_name_their_field() -> None:
    doc = {
        "name": "unknown",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": None}],
    }
    with pytest.raises(SynthesisError) as info:
        synthesize(HarnessTopology.model_validate(doc), seed=0)
    assert info.value.field == "segments[0].length"
    with pytest.raises(SynthesisError) as info:
        synthesize(paper_harness(), seed=-1)
    assert info.value.field == "seed"
    for knobs, field in [
        ({"invalid_fraction": -0.1}, "knobs.invalid_fraction"),
        ({"distance_m": (1.5, 0.8)}, "knobs.distance_m"),
        ({"fx": 0.0}, "knobs.fx"),
        ({"attachments": -1}, "knobs.attachments"),
    ]:
        with pytest.raises(SynthesisError) as info:
            SynthKnobs(**knobs)
        assert info.value.field == field


def test_a_set_is_written_with_seed_plus_index(tmp_path: Path) -> None:
    knobs = SynthKnobs(width=304, height=256, fx=175.0 * 2, attachments=1)
    seen: list[tuple[int, int, Path]] = []
    folders = write_synthetic_set(
        paper_harness(), tmp_path, seed=7, count=2, knobs=knobs, progress=lambda *a: seen.append(a)
    )
    assert folders == [tmp_path / "sample_0000", tmp_path / "sample_0001"]
    assert [(i, n) for i, n, _ in seen] == [(0, 2), (1, 2)]
    second = read_sample(folders[1])
    again = synthesize(paper_harness(), seed=8, knobs=knobs)
    np.testing.assert_array_equal(second.segments, again.segments)
    np.testing.assert_array_equal(second.image, again.image)
    assert second.truth == again.truth and second.truth.seed == 8


# --- The table's knobs (issue 16 item 4) -------------------------------------------------------

TABLE_KNOBS = ("length_deviation_rel", "mono_colour", "crossings", "connectors", "shadows")


def _scene(topology: HarnessTopology, seed: int, knobs: SynthKnobs) -> Scene:
    """The scene ``synthesize`` draws for this seed (its first draws, in its order)."""
    rng = np.random.default_rng(seed)
    design = built_design(design_of(topology, knobs), knobs, rng)
    return lay_out(design, knobs, rng)


@pytest.mark.parametrize(
    ("knobs", "field"),
    [
        ({"crossings": 4}, "knobs.crossings"),
        ({"crossings": 1.5}, "knobs.crossings"),
        ({"length_deviation_rel": -0.01}, "knobs.length_deviation_rel"),
        ({"length_deviation_rel": 0.2}, "knobs.length_deviation_rel"),
        ({"mono_colour": "yes"}, "knobs.mono_colour"),
        ({"connectors": 1.5}, "knobs.connectors"),
        ({"shadows": 0.95}, "knobs.shadows"),
        ({"edge_dropout": -0.1}, "knobs.edge_dropout"),
        ({"edge_dropout": float("nan")}, "knobs.edge_dropout"),
        ({"shallow_branches": 1.5}, "knobs.shallow_branches"),
        ({"tees": 4}, "knobs.tees"),
        ({"tees": True}, "knobs.tees"),
        ({"shallow_branches": -0.5}, "knobs.shallow_branches"),
    ],
)
def test_bad_table_knobs_name_their_field(knobs: dict, field: str) -> None:
    with pytest.raises(SynthesisError) as info:
        SynthKnobs(**knobs)
    assert info.value.field == field


def _from_json(knobs: dict) -> SynthKnobs:
    return SynthKnobs(**{k: tuple(v) if isinstance(v, list) else v for k, v in knobs.items()})


def test_table_knobs_are_recorded_only_when_set() -> None:
    """A default sample's ``truth.json`` keeps its earlier keys; a set knob is recorded."""
    plain = SynthKnobs().to_json()
    assert not set(plain) & {*TABLE_KNOBS, "edge_dropout"}
    assert _from_json(plain) == SynthKnobs()
    table = SynthKnobs(crossings=2, mono_colour=True, edge_dropout=0.3)
    written = table.to_json()
    assert (written["crossings"], written["mono_colour"], written["edge_dropout"]) == (2, True, 0.3)
    assert "shadows" not in written
    assert _from_json(written) == table


def test_a_crossing_shows_the_upper_cable_on_top_raised_by_the_lower_one() -> None:
    knobs = replace(SMALL, crossings=2)
    sample = synthesize(paper_harness(), seed=1, knobs=knobs)
    scene = _scene(paper_harness(), 1, knobs)
    assert len(scene.layout.crossings) == 2
    design = scene.design
    normal = np.array(sample.truth.surface.normal)
    for crossing in scene.layout.crossings:
        r_up = float(design.radii[crossing.upper])
        assert crossing.lift == pytest.approx(2 * float(design.radii[crossing.lower]))
        xyz = scene.plane.to_camera(crossing.point[None, :], r_up + crossing.lift)
        u, v = (round(c) for c in scene.camera.project(xyz)[0])
        # The upper cable is drawn whole across the lower one: its label, not the lower's.
        assert set(np.unique(sample.segments[v - 1 : v + 2, u - 1 : u + 2]).tolist()) == {
            crossing.upper + 1
        }
        # The lower cable goes on under it, on both sides.
        around = sample.segments[v - 12 : v + 13, u - 12 : u + 13]
        assert (around == crossing.lower + 1).sum() > 10
        # The stereo matcher sees the upper cable's top a lower diameter above a cable's top.
        window = np.zeros(sample.segments.shape, bool)
        window[v - 2 : v + 3, u - 2 : u + 3] = True
        top = float(np.median(_heights(sample, window)))
        assert top - 2 * r_up == pytest.approx(crossing.lift, abs=0.3 * crossing.lift)
    # The climb does not stretch the cable: every 3D length is still the design's.
    _check_geometry(sample)
    heights = (
        np.array([n.position_m for n in sample.truth.nodes]) - sample.truth.surface.point_m
    ) @ normal
    assert np.all(np.abs(heights) < 0.011)  # nodes lie on the table


def test_too_many_crossings_for_a_design_are_refused() -> None:
    doc = {
        "name": "line",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": 0.3}],
    }
    with pytest.raises(SynthesisError) as info:
        synthesize(HarnessTopology.model_validate(doc), seed=0, knobs=replace(SMALL, crossings=1))
    assert info.value.field == "knobs.crossings"


def test_built_lengths_deviate_from_the_design_and_the_truth_keeps_both() -> None:
    sigma = 0.02
    sample = synthesize(paper_harness(), seed=2, knobs=replace(SMALL, length_deviation_rel=sigma))
    design = _design_lengths(sample)
    assert design == {s.id: s.length for s in paper_harness().segments}  # the design's
    rel = np.array([s.length_m / design[s.id] - 1 for s in sample.truth.segments])
    assert np.all(np.abs(rel) <= 3 * sigma + 1e-6)  # drawn within 3σ of the design length
    assert 0.3 * sigma < rel.std() < 2 * sigma  # and drawn: spread about σ
    assert sample.truth.knobs["length_deviation_rel"] == sigma


def test_a_mono_colour_harness_is_one_dark_tape() -> None:
    sample = synthesize(paper_harness(), seed=3, knobs=replace(SMALL, mono_colour=True))
    medians = []
    for seg in sample.truth.segments:
        pixels = sample.image[sample.segments == seg.label]
        medians.append(np.median(pixels, axis=0))
    medians_a = np.array(medians)
    assert medians_a.max() < 70  # near black on every channel
    assert np.ptp(medians_a, axis=0).max() < 15  # and alike: colour tells no branch apart


def test_connector_housings_end_the_leaves_and_raise_them() -> None:
    plain = synthesize(paper_harness(), seed=3, knobs=SMALL)
    housed = synthesize(paper_harness(), seed=3, knobs=replace(SMALL, connectors=1.0))
    tree = paper_harness()
    degree: dict[str, int] = defaultdict(int)
    for s in tree.segments:
        degree[s.from_] += 1
        degree[s.to] += 1
    label = {s.id: s.label for s in housed.truth.segments}
    tips = {
        (s.to if degree[s.to] == 1 else s.from_): label[s.id]
        for s in tree.segments
        if 1 in (degree[s.to], degree[s.from_])
    }
    pixel = {n.id: n.pixel for n in housed.truth.nodes}
    added = housed.segments != plain.segments
    assert added.any()
    claimed = np.zeros_like(added)
    for tip, leaf in tips.items():
        u, v = (round(c) for c in pixel[tip])
        near = np.zeros_like(added)
        near[max(0, v - 25) : v + 26, max(0, u - 25) : u + 26] = True
        here = added & near
        assert here.sum() > 10, tip  # every leaf ends in a housing, wider than its cable …
        assert set(np.unique(housed.segments[here]).tolist()) == {leaf}  # … part of the leaf
        claimed |= here
    assert not (added & ~claimed).any()  # and nothing else changed
    # The housing stands above the cable's top (its disparity says so).
    cable_top = 2 * max(float(s.diameter or 0.01) / 2 for s in tree.segments)
    assert np.median(_heights(housed, added)) > cable_top + 0.002
    assert housed.truth.segments == plain.truth.segments  # lengths still run to the leaf node


def test_shadows_darken_the_table_in_the_image_only() -> None:
    plain = synthesize(paper_harness(), seed=3, knobs=SMALL)
    shaded = synthesize(paper_harness(), seed=3, knobs=replace(SMALL, shadows=0.5))
    np.testing.assert_array_equal(plain.disparity, shaded.disparity)
    np.testing.assert_array_equal(plain.segments, shaded.segments)
    np.testing.assert_array_equal(plain.background, shaded.background)
    harness = plain.segments > 0
    np.testing.assert_array_equal(plain.image[harness], shaded.image[harness])
    darker = plain.image.astype(np.int16) - shaded.image.astype(np.int16)
    ring = (cv2.dilate(harness.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0) & ~harness
    far = cv2.dilate(harness.astype(np.uint8), np.ones((61, 61), np.uint8)) == 0
    assert darker[ring].mean() > 3  # a dark fringe beside the cables
    assert np.abs(darker[far]).mean() < 0.05  # the open table as it was


def test_edge_dropout_invalidates_disparity_at_the_silhouette_edge() -> None:
    plain = synthesize(paper_harness(), seed=3, knobs=SMALL)
    dropped = synthesize(paper_harness(), seed=3, knobs=replace(SMALL, edge_dropout=0.3))
    np.testing.assert_array_equal(plain.image, dropped.image)
    np.testing.assert_array_equal(plain.segments, dropped.segments)
    was, now = np.isnan(plain.disparity), np.isnan(dropped.disparity)
    assert not (was & ~now).any()
    both = ~was & ~now
    np.testing.assert_array_equal(plain.disparity[both], dropped.disparity[both])
    solid = (plain.segments > 0).astype(np.uint8)
    ring = np.ones((5, 5), np.uint8)
    band = (cv2.dilate(solid, ring) > 0) & (cv2.erode(solid, ring) == 0)
    new = now & ~was
    assert 0.2 < new[band].mean() + was[band].mean() < 0.5  # about 30 % of the edge band
    reach = cv2.dilate(band.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    assert not (new & ~reach).any()  # blobs of ≤ 4 px on the band: nowhere else


def _branch_angles(sample: StereoSample) -> list[float]:
    """The smallest angle (degrees) between two cables at each branch node, as drawn."""
    topology = build_topology(paper_harness())
    label = {t.id: t.label for t in sample.truth.segments}
    angles = []
    for node in sample.truth.nodes:
        ids = [s.id for s in topology.segments if node.id in (s.parent, s.child)]
        if len(ids) < 3 or node.pixel is None:
            continue
        u, v = node.pixel
        headings = []
        for seg_id in ids:
            rows, cols = np.nonzero(sample.segments == label[seg_id])
            ring = np.hypot(cols - u, rows - v)
            near = (ring >= 30) & (ring <= 45)  # beyond the node, before any bend
            headings.append(
                math.atan2(float(np.mean(rows[near] - v)), float(np.mean(cols[near] - u)))
            )
        angles.append(
            min(
                math.degrees(abs((a - b + math.pi) % (2 * math.pi) - math.pi))
                for i, a in enumerate(headings)
                for b in headings[i + 1 :]
            )
        )
    return angles


def test_shallow_branches_leave_their_node_beside_another() -> None:
    plain = [_branch_angles(synthesize(paper_harness(), seed=s, knobs=SMALL)) for s in (1, 2)]
    assert min(min(a) for a in plain) > 45  # branches spread into free space, ≥ 40° apart
    knobs = replace(SMALL, shallow_branches=1.0)
    shallow = [_branch_angles(synthesize(paper_harness(), seed=s, knobs=knobs)) for s in (1, 2)]
    found = [a for angles in shallow for a in angles]
    assert len(found) == 8  # the paper harness's four branch nodes, twice
    assert sum(20 <= a <= 38 for a in found) >= 6


def test_a_tee_lays_a_leaf_tip_on_another_cable_lifted_by_its_diameter() -> None:
    from perception.synthetic.layout import lay_out as lay

    topology = build_topology(paper_harness())
    knobs = replace(SMALL, tees=1)
    design = design_of(topology, knobs)
    scene = lay(design, knobs, np.random.default_rng(3))
    (tee,) = scene.layout.crossings
    k, j = tee.upper, tee.lower
    assert min(len(design.incident[int(n)]) for n in design.ends[k]) == 1  # a leaf
    path, lower = scene.layout.paths[k], scene.layout.paths[j]
    lift = scene.layout.lifts[k]
    tip = 0 if np.linalg.norm(path[0] - tee.point) < np.linalg.norm(path[-1] - tee.point) else -1
    # its tip lies on the lower cable's centreline (within a third of its radius, less the
    # few mm the climb takes back), raised by the lower cable's diameter
    assert np.min(np.linalg.norm(lower - path[tip], axis=1)) < 0.005
    assert lift[tip] == pytest.approx(2 * design.radii[j])
    # and the cable keeps its built 3D length
    steps = np.hypot(np.linalg.norm(np.diff(path, axis=0), axis=1), np.diff(lift))
    assert steps.sum() == pytest.approx(design.lengths[k], rel=1e-6)
    sample = synthesize(paper_harness(), seed=3, knobs=knobs)
    assert sample.truth.knobs["tees"] == 1
