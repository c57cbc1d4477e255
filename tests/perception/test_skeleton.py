"""Skeleton paths, intersections and ends (§III-A of CVF-DLO): classes, shapes, invariants."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from perception.dlo.skeleton import (
    ENDPOINT,
    ISOLATED,
    KERNEL,
    PATH_PIXEL,
    Skeleton,
    classify_pixels,
    merge_distance,
    skeletonize_mask,
)
from perception.image.io import read_mask
from tests.conftest import require_data

WIDTH = 7  # cable width of the constructed shapes, px

# --------------------------------------------------------------------------- #
# Invariants every result must satisfy


def check_invariants(sk: Skeleton) -> None:
    """Paths lie in the mask and on the skeleton, are ordered, disjoint and cut by the discs."""
    seen = np.zeros(sk.shape, dtype=bool)
    for i, path in enumerate(sk.paths):
        assert path.index == i
        px = path.pixels
        assert px.ndim == 2 and px.shape[1] == 2 and len(px) >= 1
        assert not px.flags.writeable
        assert sk.mask[px[:, 0], px[:, 1]].all(), "path pixel outside the mask"
        assert sk.skeleton[px[:, 0], px[:, 1]].all(), "path pixel off the skeleton"
        assert not seen[px[:, 0], px[:, 1]].any(), "pixel on two paths"
        seen[px[:, 0], px[:, 1]] = True
        assert len(np.unique(px, axis=0)) == len(px), "pixel repeated within a path"
        steps = np.abs(np.diff(px, axis=0)).max(axis=1) if len(px) > 1 else np.ones(0)
        assert (steps == 1).all(), "consecutive path pixels are not 8-neighbours"
        if path.closed:
            assert path.ends == () and len(px) >= 3
            assert np.abs(px[0] - px[-1]).max() == 1, "closed path does not close"
        else:
            start, end = path.ends
            assert (start.path, start.side, end.path, end.side) == (i, 0, i, 1)
            assert start.pixel == tuple(px[0]) and end.pixel == tuple(px[-1])
        for inter in sk.intersections:
            d2 = ((px - np.array(inter.center)) ** 2).sum(axis=1)
            assert (d2 > inter.radius**2).all(), "path pixel inside a cut disc"
    for k, inter in enumerate(sk.intersections):
        assert inter.index == k
        assert sk.mask[inter.center], "intersection centre off the mask"
        assert (sk.classes[inter.pixels[:, 0], inter.pixels[:, 1]] > PATH_PIXEL).all()
        for end in inter.ends:
            assert end.intersection == k
            assert end in sk.paths[end.path].ends
    # every end naming an intersection is listed there; skeleton = paths + disc contents
    for end in sk.ends:
        if end.intersection is not None:
            assert end in sk.intersections[end.intersection].ends
    # free ends are the original endpoints (Eq. 1 class 11, or 10 for a lone pixel) that no
    # disc removed, and every such endpoint is a free end
    free = {e.pixel for e in sk.free_ends}
    assert all(sk.classes[p] in (ISOLATED, ENDPOINT) for p in free)
    endpoints = {(int(r), int(c)) for r, c in np.argwhere(seen & (sk.classes == ENDPOINT))}
    assert endpoints <= free
    cut = sk.skeleton & ~seen
    for r, c in np.argwhere(cut):
        assert any(
            (r - i.center[0]) ** 2 + (c - i.center[1]) ** 2 <= i.radius**2 + 1e-6
            for i in sk.intersections
        ), "skeleton pixel neither on a path nor in a disc"
    assert (sk.classes[~sk.skeleton] == 0).all()


def summary(sk: Skeleton) -> tuple[int, int, tuple[int, ...], int, int]:
    """(paths, intersections, sorted degrees, free ends, closed paths)."""
    return (
        len(sk.paths),
        len(sk.intersections),
        tuple(sorted(i.degree for i in sk.intersections)),
        len(sk.free_ends),
        sum(p.closed for p in sk.paths),
    )


# --------------------------------------------------------------------------- #
# Constructed shapes


def _canvas(h: int = 120, w: int = 120) -> NDArray[np.uint8]:
    return np.zeros((h, w), np.uint8)


def bar() -> NDArray[np.uint8]:
    m = _canvas()
    cv2.line(m, (10, 60), (110, 60), 1, WIDTH)
    return m


def slanted_bar() -> NDArray[np.uint8]:
    m = _canvas()
    cv2.line(m, (12, 20), (108, 95), 1, WIDTH)
    return m


def cross() -> NDArray[np.uint8]:
    m = bar()
    cv2.line(m, (60, 10), (60, 110), 1, WIDTH)
    return m


def y_shape() -> NDArray[np.uint8]:
    m = _canvas()
    cv2.line(m, (60, 60), (60, 110), 1, WIDTH)
    cv2.line(m, (60, 60), (15, 15), 1, WIDTH)
    cv2.line(m, (60, 60), (105, 15), 1, WIDTH)
    return m


def t_beside_crossing() -> NDArray[np.uint8]:
    m = _canvas(120, 200)
    cv2.line(m, (10, 30), (80, 30), 1, WIDTH)  # T: bar ...
    cv2.line(m, (45, 30), (45, 100), 1, WIDTH)  # ... and stem
    cv2.line(m, (110, 60), (190, 60), 1, WIDTH)  # crossing of four ends
    cv2.line(m, (150, 20), (150, 100), 1, WIDTH)
    return m


def ring() -> NDArray[np.uint8]:
    m = _canvas()
    cv2.circle(m, (60, 60), 35, 1, WIDTH)
    return m


def figure_eight() -> NDArray[np.uint8]:
    """A lemniscate: one self-crossing, two loops through it, no free end."""
    t = np.linspace(0, 2 * np.pi, 400)
    pts = np.stack([60 + 40 * np.sin(t), 80 + 60 * np.sin(t) * np.cos(t)], axis=1)
    m = _canvas(160, 120)
    cv2.polylines(m, [pts.round().astype(np.int32)], True, 1, WIDTH)
    return m


SHAPES: dict[str, tuple[Callable[[], NDArray[np.uint8]], tuple[object, ...]]] = {
    # name: (shape, (paths, intersections, degrees, free ends, closed))
    "bar": (bar, (1, 0, (), 2, 0)),
    "slanted_bar": (slanted_bar, (1, 0, (), 2, 0)),
    "cross": (cross, (4, 1, (4,), 4, 0)),
    "y": (y_shape, (3, 1, (3,), 3, 0)),
    "t_beside_crossing": (t_beside_crossing, (7, 2, (3, 4), 7, 0)),
    "ring": (ring, (1, 0, (), 0, 1)),
    "figure_eight": (figure_eight, (2, 1, (4,), 0, 0)),
}


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_constructed_shapes(name: str) -> None:
    make, expected = SHAPES[name]
    sk = skeletonize_mask(make().astype(bool))
    check_invariants(sk)
    assert summary(sk) == expected


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("op", ["dilate", "erode"])
def test_one_pixel_dilation_or_erosion_keeps_the_paths(name: str, op: str) -> None:
    make, expected = SHAPES[name]
    kernel = np.ones((3, 3), np.uint8)
    changed = getattr(cv2, op)(make(), kernel)
    sk = skeletonize_mask(changed.astype(bool))
    check_invariants(sk)
    assert summary(sk)[:2] == expected[:2]  # same number of paths and intersections


def test_ring_is_one_closed_path_around_the_hole() -> None:
    sk = skeletonize_mask(ring().astype(bool))
    (path,) = sk.paths
    assert path.closed and path.ends == ()
    radius = np.hypot(path.pixels[:, 0] - 60, path.pixels[:, 1] - 60)
    assert np.abs(radius - 35).max() <= 2


def test_figure_eight_loops_start_and_end_at_the_crossing() -> None:
    sk = skeletonize_mask(figure_eight().astype(bool))
    (inter,) = sk.intersections
    assert abs(inter.center[0] - 80) <= 2 and abs(inter.center[1] - 60) <= 2
    for path in sk.paths:
        assert [e.intersection for e in path.ends] == [0, 0]


def test_t_and_crossing_ends_are_assigned_to_their_own_intersection() -> None:
    sk = skeletonize_mask(t_beside_crossing().astype(bool))
    by_degree = {i.degree: i for i in sk.intersections}
    t, x = by_degree[3], by_degree[4]
    assert abs(t.center[0] - 30) <= 2 and abs(t.center[1] - 45) <= 2
    assert abs(x.center[0] - 60) <= 2 and abs(x.center[1] - 150) <= 2
    for inter in (t, x):
        for end in inter.ends:
            gap = np.hypot(*np.subtract(end.pixel, inter.center))
            assert inter.radius < gap <= inter.radius + 2


def test_disc_radius_is_the_distance_to_the_background() -> None:
    sk = skeletonize_mask(cross().astype(bool))
    (inter,) = sk.intersections
    # centre of a "+" of width 7: nearest background is an inner corner, ≈ √2·4 px away
    assert inter.radius == pytest.approx(float(sk.distance[inter.center]), abs=1.5)
    assert 4.0 <= inter.radius <= 7.5


def test_path_is_ordered_from_end_to_end() -> None:
    sk = skeletonize_mask(bar().astype(bool))
    (path,) = sk.paths
    cols = path.pixels[:, 1]
    assert (np.diff(cols) == 1).all() or (np.diff(cols) == -1).all()
    assert all(end.is_free for end in path.ends)


# --------------------------------------------------------------------------- #
# Pixel classes of Eq. 1 on hand-made skeletons


def test_kernel_is_eq_1() -> None:
    assert KERNEL.tolist() == [[1, 1, 1], [1, 10, 1], [1, 1, 1]]
    assert (ISOLATED, ENDPOINT, PATH_PIXEL) == (10, 11, 12)


@pytest.mark.parametrize(
    ("rows", "expected"),
    [
        (["1"], [[10]]),
        (["111"], [[11, 12, 11]]),
        (["1..", ".1.", "..1"], [[11, 0, 0], [0, 12, 0], [0, 0, 11]]),
        # a compact T: the bar's ends see the stem's top pixel too, so they count 2
        (["111", ".1.", ".1."], [[12, 13, 12], [0, 14, 0], [0, 11, 0]]),
        # a +: every arm pixel also touches its two neighbouring arms
        ([".1.", "111", ".1."], [[0, 13, 0], [13, 14, 13], [0, 13, 0]]),
        # an X of diagonals: only the centre is an intersection
        (["1.1", ".1.", "1.1"], [[11, 0, 11], [0, 14, 0], [11, 0, 11]]),
        # a Y with one-pixel-long arms apart: one intersection pixel
        (
            ["1.1.", ".1..", ".1..", ".1.."],
            [[11, 0, 11, 0], [0, 13, 0, 0], [0, 12, 0, 0], [0, 11, 0, 0]],
        ),
    ],
)
def test_pixel_classes(rows: list[str], expected: list[list[int]]) -> None:
    sk = np.array([[ch == "1" for ch in row] for row in rows])
    got = classify_pixels(sk)
    assert got.tolist() == expected
    # the same as the literal convolution M_sk ⊗ K with zero padding
    conv = cv2.filter2D(sk.astype(np.uint8), -1, KERNEL, borderType=cv2.BORDER_CONSTANT)
    assert (got == np.where(sk, conv, 0)).all()


def test_classes_of_a_skeleton_equal_the_convolution() -> None:
    sk = skeletonize_mask(t_beside_crossing().astype(bool))
    assert (sk.classes == classify_pixels(sk.skeleton)).all()


def test_merge_distance_is_ks() -> None:
    assert merge_distance((504, 896)) == 4  # BWH
    assert merge_distance((896, 672)) == 4  # SBHC
    assert merge_distance((360, 640)) == 3  # EWD
    assert merge_distance((120, 120)) == 0


# --------------------------------------------------------------------------- #
# Merging


def crossing_at(dy: int) -> NDArray[np.uint8]:
    """Two cables crossing; the smaller ``dy``, the smaller the angle (dy=100: ≈ 58°)."""
    m = _canvas(160, 200)
    cv2.line(m, (10, 80 - dy // 2), (190, 80 + dy // 2), 1, WIDTH)
    cv2.line(m, (10, 80 + dy // 2), (190, 80 - dy // 2), 1, WIDTH)
    return m


def test_bifurcations_whose_discs_touch_merge_into_one_crossing() -> None:
    # thinning splits this crossing into two bifurcations whose discs leave nothing between
    sk = skeletonize_mask(crossing_at(100).astype(bool))
    check_invariants(sk)
    assert summary(sk)[:4] == (4, 1, (4,), 4)
    # without the merge, each keeps two ends and the connection between them is lost
    apart = skeletonize_mask(crossing_at(100).astype(bool), merge_touching=False)
    check_invariants(apart)
    assert summary(apart)[:3] == (4, 2, (2, 2))


def test_small_angle_crossing_is_two_bifurcations_and_a_shared_path() -> None:
    # the cables run side by side for a while: two bifurcations (Fig. 5(b) of the paper)
    sk = skeletonize_mask(crossing_at(20).astype(bool))
    check_invariants(sk)
    assert summary(sk)[:4] == (5, 2, (3, 3), 4)
    (shared,) = [p for p in sk.paths if not any(e.is_free for e in p.ends)]
    assert {e.intersection for e in shared.ends} == {0, 1}


def test_merge_distance_links_intersection_pixels() -> None:
    sk = skeletonize_mask(t_beside_crossing().astype(bool), merge_dist=200)
    check_invariants(sk)
    (inter,) = sk.intersections  # every intersection pixel within KS: one intersection
    assert len(inter.pixels) == sum(
        len(i.pixels) for i in skeletonize_mask(t_beside_crossing().astype(bool)).intersections
    )


# --------------------------------------------------------------------------- #
# Edge cases and input checks


def test_empty_mask_gives_an_empty_skeleton() -> None:
    sk = skeletonize_mask(np.zeros((10, 12), bool))
    assert sk.paths == () and sk.intersections == () and sk.shape == (10, 12)
    assert not sk.skeleton.any()


def test_one_pixel_mask_is_a_one_pixel_path_with_two_free_ends() -> None:
    m = np.zeros((5, 5), bool)
    m[2, 2] = True
    sk = skeletonize_mask(m)
    (path,) = sk.paths
    assert len(path) == 1 and not path.closed
    assert [e.pixel for e in path.ends] == [(2, 2), (2, 2)]
    assert sk.classes[2, 2] == ISOLATED


def test_mask_touching_the_border_and_uint8_input() -> None:
    m = np.zeros((20, 40), np.uint8)
    m[:, 18:23] = 255  # a vertical bar from the top to the bottom edge
    sk = skeletonize_mask(m)
    check_invariants(sk)
    assert summary(sk) == (1, 0, (), 2, 0)


def test_results_are_read_only() -> None:
    sk = skeletonize_mask(cross().astype(bool))
    with pytest.raises(ValueError):
        sk.mask[0, 0] = True
    with pytest.raises(ValueError):
        sk.paths[0].pixels[0, 0] = 0
    labels = sk.path_labels()
    assert labels.max() == len(sk.paths)


@pytest.mark.parametrize("bad", [np.zeros(5, bool), np.zeros((2, 3, 4), bool)])
def test_non_2d_mask_is_refused(bad: NDArray[np.bool_]) -> None:
    with pytest.raises(ValueError, match="2-D"):
        skeletonize_mask(bad)


def test_negative_merge_distance_is_refused() -> None:
    with pytest.raises(ValueError, match="merge_dist"):
        skeletonize_mask(bar().astype(bool), merge_dist=-1)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.integers(0, 99), st.integers(0, 99), st.integers(0, 99), st.integers(0, 99)),
        min_size=1,
        max_size=5,
    ),
    st.integers(1, 9),
)
def test_random_line_drawings_satisfy_the_invariants(
    lines: list[tuple[int, int, int, int]], width: int
) -> None:
    m = np.zeros((100, 100), np.uint8)
    for x0, y0, x1, y1 in lines:
        cv2.line(m, (x0, y0), (x1, y1), 1, width)
    check_invariants(skeletonize_mask(m.astype(bool), merge_dist=2))


# --------------------------------------------------------------------------- #
# Data: BWH ground-truth masks


@pytest.mark.parametrize("name", ["b2_0", "b3_1", "b4_2"])
def test_bwh_masks(loom_data: Path, name: str) -> None:
    path = require_data("BWH", loom_data / "cvf-dlo" / "BWH" / "masks" / f"{name}.png")
    mask = read_mask(path)
    sk = skeletonize_mask(mask)  # how fast: bench/guards.py
    check_invariants(sk)
    assert sk.merge_distance == 4
    assert len(sk.intersections) >= 1  # every BWH image holds a branched harness
    assert len(sk.free_ends) >= 3  # a bifurcation has at least three terminals
    assert all(i.degree >= 2 for i in sk.intersections)


def bar_with_bump(bump: int) -> NDArray[np.uint8]:
    """A 9 px wide bar with a 4 px wide bump of ``bump`` px on one side: thinning grows a spur."""
    m = np.zeros((60, 120), np.uint8)
    cv2.line(m, (10, 30), (110, 30), 1, 9)
    m[34 : 34 + bump, 58:62] = 1
    return m


def test_spurs_are_kept_by_default_and_pruned_on_request() -> None:
    m = bar_with_bump(7).astype(bool)
    kept = skeletonize_mask(m)
    check_invariants(kept)
    assert summary(kept)[:3] == (3, 1, (3,))
    pruned = skeletonize_mask(m, min_spur_length=10)
    assert summary(pruned)[:4] == (2, 1, (2,), 2)  # the bar passes through its intersection
    assert [p.index for p in pruned.paths] == [0, 1]
    with pytest.raises(ValueError, match="min_spur_length"):
        skeletonize_mask(m, min_spur_length=-1)
