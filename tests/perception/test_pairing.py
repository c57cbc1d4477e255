"""Endpoint features, pairing costs (Eqs. 2–8) and End Pairs (Fig. 3) of CVF-DLO §III-A."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from perception.dlo.features import EndFeature, end_features, hsv_point
from perception.dlo.pairing import (
    Pairing,
    connection_hue_cost,
    cost_matrix,
    curvature_cost,
    direction_cost,
    greedy_pairs,
    hue_cost,
    pair_ends,
    pairing_cost,
)
from perception.dlo.skeleton import PathEnd, Skeleton, skeletonize_mask

WIDTH = 7  # cable width, px
RED, BLUE, GREEN, GREY = (0, 0, 220), (220, 0, 0), (0, 200, 0), (200, 200, 200)  # BGR

Line = tuple[tuple[int, int], tuple[int, int], tuple[int, int, int]]  # (x, y) ends, colour


def scene(shape: tuple[int, int], lines: list[Line]) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    """Mask and BGR image of cables drawn in order (later ones on top); cv2 points are (x, y)."""
    mask = np.zeros(shape, np.uint8)
    image = np.zeros((*shape, 3), np.uint8)
    for p, q, colour in lines:
        cv2.line(mask, p, q, 1, WIDTH)
        cv2.line(image, p, q, colour, WIDTH)
    return mask.astype(bool), image


def far_end(sk: Skeleton, end: PathEnd) -> tuple[int, int]:
    """The pixel at the other end of ``end``'s path (a free end in these scenes)."""
    px = sk.paths[end.path].pixels
    other = px[-1] if end.side == 0 else px[0]
    return (int(other[0]), int(other[1]))


def compass(sk: Skeleton, end: PathEnd, center: tuple[int, int]) -> str:
    """Which way ``end``'s path leaves ``center``: N, S, E, W or NE, NW, SE, SW."""
    r, c = np.subtract(far_end(sk, end), center)
    ns = "N" if r < -abs(c) / 2 else "S" if r > abs(c) / 2 else ""
    ew = "W" if c < -abs(r) / 2 else "E" if c > abs(r) / 2 else ""
    return ns + ew


def paired_directions(sk: Skeleton, pairing: Pairing) -> set[frozenset[str]]:
    center = sk.intersections[pairing.intersection].center
    return {
        frozenset({compass(sk, p.end_a, center), compass(sk, p.end_b, center)})
        for p in pairing.pairs
    }


def check_pairing(sk: Skeleton, pairings: tuple[Pairing, ...]) -> None:
    """Every end is in a pair or unpaired exactly once; C_P is the sum of its terms."""
    assert len(pairings) == len(sk.intersections)
    for inter, p in zip(sk.intersections, pairings, strict=True):
        assert p.intersection == inter.index and p.ends == inter.ends
        used = [e for q in p.pairs for e in (q.end_a, q.end_b)] + list(p.unpaired)
        assert sorted(used, key=str) == sorted(inter.ends, key=str)
        assert len(p.unpaired) == inter.degree % 2
        for q in p.pairs:
            assert q.cost == pytest.approx(q.hue + q.direction + q.curvature)
            assert min(q.hue, q.direction, q.curvature, q.hue_conn) >= 0
        assert not p.costs.flags.writeable


# --------------------------------------------------------------------------- #
# Scenes


def cross(
    colours: tuple[tuple[int, int, int], ...] = (RED, BLUE),
) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    return scene(
        (120, 120), [((10, 60), (110, 60), colours[0]), ((60, 10), (60, 110), colours[-1])]
    )


def test_cross_pairs_each_end_with_its_straight_continuation() -> None:
    for colours in ((RED, BLUE), (GREY,)):  # also with one colour: geometry alone decides
        mask, image = cross(colours)
        sk = skeletonize_mask(mask)
        pairings = pair_ends(sk, image)
        check_pairing(sk, pairings)
        (p,) = pairings
        assert paired_directions(sk, p) == {frozenset("NS"), frozenset("EW")}
        for q in p.pairs:
            assert q.direction < 0.05 and q.curvature < 0.05


def test_cross_of_two_colours_costs_the_straight_pairs_nothing_but_geometry() -> None:
    mask, image = cross()
    sk = skeletonize_mask(mask)
    (p,) = pair_ends(sk, image)
    assert all(q.hue < 0.01 for q in p.pairs)
    # the wrong (corner) pairs mix red and blue: C_H = ‖(0, 1, 0) − (0, −½, −√3/2)‖ / 2 ≈ 0.87
    wrong = [p.costs[i, j] for i in range(4) for j in range(i + 1, 4)]
    assert sorted(wrong)[2] > 0.8 + 0.5


def shallow(kissing: bool, dy: int = 100) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    """Two cables meeting at ≈ 58°, drawn as an X; one mask for both colourings.

    ``kissing=False``: two cables cross (each diagonal one colour). ``kissing=True``: two
    cables touch and turn back (the upper arms red, the lower arms blue) — same mask.
    """
    a0, a1 = (10, 80 - dy // 2), (190, 80 + dy // 2)  # top-left → bottom-right
    b0, b1 = (10, 80 + dy // 2), (190, 80 - dy // 2)  # bottom-left → top-right
    mid = (100, 80)
    if not kissing:
        lines = [(a0, a1, RED), (b0, b1, BLUE)]
    else:
        lines = [(a0, mid, RED), (mid, b1, RED), (b0, mid, BLUE), (mid, a1, BLUE)]
    return scene((160, 200), lines)


@pytest.mark.parametrize("kissing", [False, True])
def test_shallow_crossing_pairs_by_colour(kissing: bool) -> None:
    mask, image = shallow(kissing)
    assert (mask == shallow(not kissing)[0]).all()  # the geometry cannot tell them apart
    sk = skeletonize_mask(mask)
    pairings = pair_ends(sk, image)
    check_pairing(sk, pairings)
    (p,) = pairings
    expected = (
        {frozenset({"NW", "NE"}), frozenset({"SW", "SE"})}
        if kissing
        else {frozenset({"NW", "SE"}), frozenset({"SW", "NE"})}
    )
    assert paired_directions(sk, p) == expected
    assert all(q.hue < 0.05 for q in p.pairs)


def y_scene(
    colours: tuple[tuple[int, int, int], ...],
) -> tuple[NDArray[np.bool_], NDArray[np.uint8]]:
    trunk, left, right = colours
    return scene(
        (120, 120),
        [((60, 60), (60, 110), trunk), ((60, 60), (15, 15), left), ((60, 60), (105, 15), right)],
    )


def test_y_pairs_the_trunk_and_leaves_one_branch_unpaired() -> None:
    mask, image = y_scene((GREY, GREY, GREY))
    sk = skeletonize_mask(mask)
    pairings = pair_ends(sk, image)
    check_pairing(sk, pairings)
    (p,) = pairings
    assert len(p.pairs) == 1 and len(p.unpaired) == 1
    center = sk.intersections[0].center
    (pair,) = paired_directions(sk, p)
    assert "S" in pair  # the trunk continues into one arm; the arms make a 90° turn
    assert compass(sk, p.unpaired[0], center) in {"NW", "NE"}


def test_y_branch_of_another_colour_is_the_unpaired_end() -> None:
    mask, image = y_scene((RED, RED, BLUE))
    sk = skeletonize_mask(mask)
    (p,) = pair_ends(sk, image)
    assert paired_directions(sk, p) == {frozenset({"S", "NW"})}
    assert compass(sk, p.unpaired[0], sk.intersections[0].center) == "NE"


def test_y_with_attach_pairs_the_leftover_branch_too() -> None:
    mask, image = y_scene((RED, RED, BLUE))
    sk = skeletonize_mask(mask)
    (p,) = pair_ends(sk, image, leftover="attach")
    assert p.unpaired == () and len(p.pairs) == 2
    assert {frozenset({"S", "NW"}), frozenset({"S", "NE"})} == paired_directions(sk, p)


@pytest.mark.parametrize("op", ["add", "remove"])
@pytest.mark.parametrize("fraction", [0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 0.99])
def test_one_pixel_change_keeps_the_pairing_of_the_cross(op: str, fraction: float) -> None:
    mask, image = cross((GREY,))
    m8 = mask.astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    if op == "add":  # a background pixel touching the cable
        edge = cv2.dilate(m8, kernel).astype(bool) & ~mask
    else:  # a cable pixel touching the background
        edge = mask & ~cv2.erode(m8, kernel, borderType=cv2.BORDER_CONSTANT).astype(bool)
    candidates = np.argwhere(edge)
    r, c = candidates[int(fraction * len(candidates))]
    changed = mask.copy()
    changed[r, c] = not changed[r, c]
    sk = skeletonize_mask(changed)
    pairings = pair_ends(sk, image)
    check_pairing(sk, pairings)
    # the crossing; a pixel taken off a cable's tip may fork the tip into a small bifurcation
    (p,) = [q for q in pairings if sk.intersections[q.intersection].degree == 4]
    assert np.abs(np.subtract(sk.intersections[p.intersection].center, (60, 60))).max() <= 1
    assert paired_directions(sk, p) == {frozenset("NS"), frozenset("EW")}


# --------------------------------------------------------------------------- #
# Features


def test_direction_points_into_the_path_and_colour_is_the_cable_s() -> None:
    mask, image = cross()
    sk = skeletonize_mask(mask)
    feats = end_features(sk, image)
    assert set(feats) == set(sk.ends)
    center = np.array(sk.intersections[0].center)
    for end, f in feats.items():
        assert f.end == end and f.location == end.pixel
        assert math.hypot(*f.direction) == pytest.approx(1.0)
        away = np.subtract(far_end(sk, end), end.pixel).astype(float)
        if end.intersection is None:  # free ends point back towards the centre
            away = center - np.array(end.pixel)
        assert np.dot(f.direction, away / np.linalg.norm(away)) > 0.99
        hue, sat, val = f.hsv
        horizontal = abs(f.direction[1]) > 0.9
        assert hue == pytest.approx(0.0 if horizontal else 4 * math.pi / 3, abs=0.05) or (
            horizontal and hue == pytest.approx(2 * math.pi, abs=0.05)
        )
        assert sat == pytest.approx(1.0, abs=0.01) and val == pytest.approx(220 / 255, abs=0.01)


def test_hue_is_circular() -> None:
    # red just below and just above hue 0: the mean must be red, not cyan
    mask = np.zeros((20, 40), bool)
    mask[9:12, 2:38] = True
    image = np.zeros((20, 40, 3), np.uint8)
    image[:, :, :] = (0, 0, 220)
    image[:, ::2] = cv2.cvtColor(np.array([[[178, 255, 220]]], np.uint8), cv2.COLOR_HSV2BGR)
    image[:, 1::2] = cv2.cvtColor(np.array([[[2, 255, 220]]], np.uint8), cv2.COLOR_HSV2BGR)
    sk = skeletonize_mask(mask)
    for f in end_features(sk, image, reducer="mean").values():
        hue = f.hsv[0]
        assert min(hue, 2 * math.pi - hue) < 0.05
        assert f.hsv[1] > 0.9


def test_one_pixel_window_of_colour_is_the_end_pixel() -> None:
    mask, image = cross()
    sk = skeletonize_mask(mask)
    for end, f in end_features(sk, image, color_samples=1).items():
        hsv = cv2.cvtColor(np.ascontiguousarray(image[end.pixel][None, None]), cv2.COLOR_BGR2HSV)
        h, sat, val = (float(x) for x in np.asarray(hsv).reshape(3))
        point = hsv_point([h * math.pi / 90, sat / 255, val / 255])
        assert np.allclose(f.color, point, atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"window": 0}, "window"),
        ({"color_samples": 0}, "color_samples"),
        ({"reducer": "mode"}, "reducer"),
    ],
)
def test_bad_options_are_named(kwargs: dict[str, object], message: str) -> None:
    mask, image = cross()
    sk = skeletonize_mask(mask)
    with pytest.raises(ValueError, match=message):
        end_features(sk, image, **kwargs)  # type: ignore[arg-type]


def test_bad_image_is_refused() -> None:
    mask, image = cross()
    sk = skeletonize_mask(mask)
    with pytest.raises(ValueError, match="image"):
        end_features(sk, image[:, :, 0])
    with pytest.raises(ValueError, match="image"):
        end_features(sk, image[:-1])
    with pytest.raises(ValueError, match="leftover"):
        pair_ends(sk, image, leftover="drop")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- #
# Costs (Eqs. 2–8)


def feature(
    loc: tuple[int, int], direction: tuple[float, float], hsv: tuple[float, ...]
) -> EndFeature:
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else d
    color = tuple(float(x) for x in hsv_point(hsv))
    return EndFeature(
        PathEnd(0, 0, loc, 0),
        loc,
        (float(d[0]), float(d[1])),
        (hsv[0], hsv[1], hsv[2]),
        color,  # type: ignore[arg-type]
    )


features_st = st.lists(
    st.builds(
        feature,
        st.tuples(st.integers(-50, 50), st.integers(-50, 50)),
        st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
        st.tuples(st.floats(0, 2 * math.pi), st.floats(0, 1), st.floats(0, 1)),
    ),
    min_size=2,
    max_size=7,
)


@settings(max_examples=60, deadline=None)
@given(features_st)
def test_costs_are_symmetric_non_negative_and_bounded(feats: list[EndFeature]) -> None:
    terms = cost_matrix(feats)
    n = len(feats)
    off = ~np.eye(n, dtype=bool)
    assert np.isinf(terms[:, ~off]).all()
    assert np.array_equal(terms, terms.transpose(0, 2, 1))
    assert (terms[:, off] >= 0).all()
    assert (terms[0][off] <= math.sqrt(5) / 2 + 1e-12).all()
    assert (terms[1:, off] <= 1 + 1e-12).all()
    a, b = feats[0], feats[1]
    assert pairing_cost(a, b) == pytest.approx(terms[:, 0, 1].sum())
    assert pairing_cost(a, b) == pytest.approx(pairing_cost(b, a))
    assert hue_cost(a, b) == pytest.approx(terms[0, 0, 1])
    assert direction_cost(a, b) == pytest.approx(terms[1, 0, 1])
    assert curvature_cost(a, b) == pytest.approx(terms[2, 0, 1])


def test_cost_values_follow_the_equations() -> None:
    red, cyan = (0.0, 1.0, 1.0), (math.pi, 1.0, 1.0)
    west = feature((0, -5), (0, -1), red)  # into its path, westwards
    east = feature((0, 5), (0, 1), red)
    assert pairing_cost(west, east) == pytest.approx(0.0, abs=1e-12)
    assert hue_cost(west, feature((0, 5), (0, 1), cyan)) == pytest.approx(1.0)  # Eq. 4
    north = feature((-5, 0), (-1, 0), red)
    assert direction_cost(west, north) == pytest.approx(0.5)  # a 90° turn, Eq. 5
    assert direction_cost(west, feature((0, 5), (0, -1), red)) == pytest.approx(1.0)  # hairpin
    # Eq. 6: chord west → north is (−5, 5)/√50; −v_west = (0, 1) makes 45° with it
    assert curvature_cost(west, north) == pytest.approx((1 - math.sqrt(0.5)) / 2)
    unknown = feature((0, 5), (0, 0), red)
    assert direction_cost(west, unknown) == pytest.approx(0.5)


def test_connection_hue_cost_is_eq_8() -> None:
    image = np.zeros((11, 11, 3), np.uint8)
    image[:] = RED
    image[5, 5] = BLUE
    red = (0.0, 1.0, 220 / 255)
    a = feature((5, 0), (0, -1), red)
    b = feature((5, 10), (0, 1), red)
    blue = (4 * math.pi / 3, 1.0, 220 / 255)
    mid = feature((5, 5), (0, 1), blue)
    assert connection_hue_cost(a, b, image) == pytest.approx(
        hue_cost(a, mid) + hue_cost(mid, b), abs=0.02
    )
    image[5, 5] = RED
    assert connection_hue_cost(a, b, image) == pytest.approx(0.0, abs=0.02)


# --------------------------------------------------------------------------- #
# Greedy End Pairs (Fig. 3)


def fig3(entries: dict[str, float], n: int) -> NDArray[np.float64]:
    c = np.full((n, n), np.inf)
    for key, v in entries.items():
        i, j = int(key[0]) - 1, int(key[1]) - 1
        c[i, j] = c[j, i] = v
    return c


@pytest.mark.parametrize(
    ("entries", "n", "expected", "alone"),
    [
        ({"12": 1.31, "13": 0.27, "23": 0.48}, 3, [(0, 2)], [1]),
        ({"12": 0.63, "13": 1.67, "14": 0.10, "23": 0.04, "24": 1.81, "34": 0.43}, 4,
         [(1, 2), (0, 3)], []),
        ({"12": 0.30, "13": 1.56, "14": 2.08, "23": 0.69, "24": 0.14, "34": 2.30}, 4,
         [(1, 3), (0, 2)], []),
        ({"12": 1.76, "13": 1.34, "14": 1.10, "15": 0.07, "16": 0.66, "23": 1.81,
          "24": 0.63, "25": 0.64, "26": 0.13, "34": 0.01, "35": 0.97, "36": 0.73}, 6,
         [(2, 3), (0, 4), (1, 5)], []),
    ],
    ids=["A", "B", "C", "D"],
)  # fmt: skip
def test_greedy_reproduces_fig_3(
    entries: dict[str, float], n: int, expected: list[tuple[int, int]], alone: list[int]
) -> None:
    pairs, unpaired = greedy_pairs(fig3(entries, n))
    assert [(i, j) for i, j, _ in pairs] == expected
    assert unpaired == alone
    costs = [c for _, _, c in pairs]
    assert costs == sorted(costs)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 9), st.integers(0, 2**32 - 1))
def test_greedy_takes_the_cheapest_remaining_pair_each_time(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    c = rng.random((n, n))
    c = c + c.T
    pairs, unpaired = greedy_pairs(c)
    assert len(pairs) == n // 2 and len(unpaired) == n % 2
    free = set(range(n))
    for i, j, cost in pairs:
        best = min(c[a, b] for a in free for b in free if a < b)
        assert cost == best == c[i, j]
        free -= {i, j}
    assert sorted(free) == unpaired


def test_greedy_guards() -> None:
    with pytest.raises(ValueError, match="square"):
        greedy_pairs(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="leftover"):
        greedy_pairs(np.zeros((2, 2)), leftover="x")  # type: ignore[arg-type]
    assert greedy_pairs(np.zeros((0, 0))) == ([], [])
    assert greedy_pairs(np.zeros((1, 1))) == ([], [0])
    assert greedy_pairs(np.zeros((1, 1)), leftover="attach") == ([], [0])
