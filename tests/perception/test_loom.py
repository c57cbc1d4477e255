"""Loom's instance method: thinning, skeleton clean-up, matching, route masks, stability."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray
from skimage.morphology import skeletonize

from perception.dlo.pairing import greedy_pairs
from perception.dlo.skeleton import skeletonize_mask
from perception.image.thinning import thin
from perception.instances import METHODS, FaithfulOptions, LoomOptions, segment_instances
from perception.instances.cleanup import simplify_skeleton
from perception.instances.end_matching import best_matching
from perception.instances.route_masks import ElementMasks

WIDTH = 9


def _canvas(h: int = 200, w: int = 200) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    return np.full((h, w, 3), 30, np.uint8), np.zeros((h, w), np.uint8)


def _iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _best_ious(routes: list[NDArray[np.bool_]], truth: list[NDArray[np.bool_]]) -> list[float]:
    return [max((_iou(r, t) for r in routes), default=0.0) for t in truth]


# --------------------------------------------------------------------------- thinning


@pytest.mark.parametrize("seed", range(6))
def test_thin_equals_skimage_on_random_blobs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m = np.zeros((120, 160), np.uint8)
    for _ in range(6):
        p, q = rng.integers(0, 160, 2), rng.integers(0, 120, 2)
        cv2.line(m, (int(p[0]), int(q[0])), (int(p[1]), int(q[1])), 1, int(rng.integers(1, 15)))
    m[rng.random(m.shape) < 0.02] ^= 1  # specks and pinholes
    m[0, :] = 1  # touching the border
    assert np.array_equal(thin(m), skeletonize(m.astype(bool)))


def test_thin_empty_and_full() -> None:
    assert not thin(np.zeros((5, 7), bool)).any()
    assert np.array_equal(thin(np.ones((9, 9), bool)), skeletonize(np.ones((9, 9), bool)))
    with pytest.raises(ValueError, match="2-D"):
        thin(np.zeros((2, 2, 2), bool))


# --------------------------------------------------------------------------- matching


def test_matching_beats_greedy_where_the_cheapest_pair_is_a_v() -> None:
    cost = np.array([[0, 0.1, 0.3, 9], [0.1, 0, 9, 0.3], [0.3, 9, 0, 0.9], [9, 0.3, 0.9, 0]], float)
    greedy, _ = greedy_pairs(cost)
    assert [(i, j) for i, j, _ in greedy] == [(0, 1), (2, 3)]  # total 1.0
    allowed = np.ones((4, 4), bool)
    np.fill_diagonal(allowed, False)
    assert sorted(best_matching(cost, allowed, 5.0)) == [(0, 2), (1, 3)]  # total 0.6


def test_matching_leaves_out_ends_with_no_allowed_partner() -> None:
    cost = np.full((3, 3), 0.2)
    allowed = np.zeros((3, 3), bool)
    allowed[0, 1] = allowed[1, 0] = True
    assert best_matching(cost, allowed, 0.5) == [(0, 1)]
    assert best_matching(cost, allowed, 0.05) == []  # pairing costs more than leaving out


# --------------------------------------------------------------------------- skeleton clean-up


def test_forked_tip_is_a_free_end_after_simplify() -> None:
    _, m = _canvas()
    cv2.line(m, (20, 100), (170, 100), 1, WIDTH)
    cv2.line(m, (165, 100), (178, 90), 1, 5)  # a fork at the tip
    cv2.line(m, (165, 100), (178, 110), 1, 5)
    sk = skeletonize_mask(m.astype(bool))
    assert sk.intersections  # thinning forks the tip
    simple = simplify_skeleton(sk, spur_length=2 * WIDTH)
    assert len(simple.paths) == 1 and not simple.intersections
    assert len(simple.free_ends) == 2
    px = simple.paths[0].pixels
    assert np.abs(np.diff(px, axis=0)).max() <= 1


# --------------------------------------------------------------------------- the pipeline


def _alpha_loop() -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """One cable that crosses itself: in from the left, round a loop, out to the right."""
    img, m = _canvas(220, 240)
    t = np.linspace(0, 1, 400)
    x = 20 + 200 * t + 60 * np.sin(2 * np.pi * t)
    y = 170 - 110 * np.sin(np.pi * t) ** 2
    pts = np.stack([x, y], axis=1).round().astype(np.int32)
    cv2.polylines(m, [pts], False, 1, WIDTH)
    img[m > 0] = (0, 160, 220)
    return img, m


def test_self_crossing_cable_is_one_route() -> None:
    img, m = _alpha_loop()
    sk = skeletonize_mask(m.astype(bool))
    assert sk.intersections, "the drawing must cross itself"
    out = segment_instances(img, m, branched=False, method="loom")
    assert _best_ious([r.mask for r in out.routes], [m > 0]) == [pytest.approx(1.0, abs=0.05)]


def _t_beside_crossing() -> tuple[NDArray[np.uint8], dict[str, NDArray[np.uint8]]]:
    img, _ = _canvas(200, 320)
    parts = {k: np.zeros((200, 320), np.uint8) for k in ("trunk", "left", "right", "a", "b")}
    cv2.line(parts["trunk"], (80, 190), (80, 100), 1, WIDTH)
    cv2.line(parts["left"], (80, 100), (20, 40), 1, WIDTH)
    cv2.line(parts["right"], (80, 100), (140, 40), 1, WIDTH)
    cv2.line(parts["a"], (200, 20), (300, 180), 1, WIDTH)  # the crossing beside the T
    cv2.line(parts["b"], (200, 180), (300, 20), 1, WIDTH)
    colours = {"trunk": (90, 90, 90), "left": (0, 0, 200), "right": (200, 0, 0)}
    colours |= {"a": (0, 200, 0), "b": (0, 200, 200)}
    for k, p in parts.items():
        img[p > 0] = colours[k]
    return img, parts


@pytest.mark.parametrize("branched", [True, "auto"])
def test_t_beside_a_crossing_branched(branched: bool | str) -> None:
    img, parts = _t_beside_crossing()
    m = np.zeros_like(parts["a"])
    for p in parts.values():
        m |= p
    out = segment_instances(img, m, branched=branched, method="loom")  # type: ignore[arg-type]
    masks = [r.mask for r in out.routes]
    truth = [
        (parts["trunk"] | parts["left"]) > 0,
        (parts["trunk"] | parts["right"]) > 0,
        parts["a"] > 0,
        parts["b"] > 0,
    ]
    assert min(_best_ious(masks, truth)) > 0.8
    assert len(out.routes) == 4  # no V turns at the crossing, no arm-to-arm route


@pytest.mark.parametrize("method", METHODS)
def test_both_methods_split_a_cross(method: str) -> None:
    img, m = _canvas()
    red, blue = np.zeros_like(m), np.zeros_like(m)
    cv2.line(red, (20, 20), (180, 180), 1, WIDTH)
    cv2.line(blue, (20, 180), (180, 20), 1, WIDTH)
    img[red > 0], img[blue > 0] = (0, 0, 220), (220, 0, 0)
    out = segment_instances(img, red | blue, branched=False, method=method)  # type: ignore[arg-type]
    assert len(out.routes) == 2
    assert min(_best_ious([r.mask for r in out.routes], [red > 0, blue > 0])) > 0.8


def test_route_masks_cover_the_mask_and_share_trunks() -> None:
    img, parts = _t_beside_crossing()
    m = np.zeros_like(parts["a"])
    for p in parts.values():
        m |= p
    out = segment_instances(img, m, method="loom")
    union = np.zeros(m.shape, bool)
    for r in out.routes:
        union |= r.mask
        assert not (r.mask & (m == 0)).any()
    assert union.sum() >= 0.99 * (m > 0).sum()
    trunk = parts["trunk"] > 0
    on_trunk = [r for r in out.routes if (r.mask & trunk).sum() > 0.8 * trunk.sum()]
    assert len(on_trunk) == 2  # both routes of the T own the whole trunk


def test_element_masks_pixels_go_to_the_nearest_path() -> None:
    _, m = _canvas()
    cv2.line(m, (20, 95), (180, 95), 1, 7)
    cv2.line(m, (20, 103), (180, 103), 1, 7)  # touching its neighbour: one blob
    sk = skeletonize_mask(m.astype(bool))
    el = ElementMasks(sk, [])
    assert len(sk.paths) >= 1
    covered = el.mask(range(len(sk.paths)))
    assert covered.sum() >= 0.99 * m.sum()


@pytest.mark.parametrize("op", ["dilate", "erode"])
@pytest.mark.parametrize("shape", ["cross", "alpha", "t", "fork"])
def test_routes_stable_under_one_pixel_mask_changes(op: str, shape: str) -> None:
    if shape == "fork":  # branched: swaps dropped by colour, lanes near the fork
        img, red, blue = _fork()
        m = red | blue
        branched = True
    elif shape == "alpha":
        img, m = _alpha_loop()
        branched = False
    elif shape == "cross":
        img, m = _canvas()
        cv2.line(m, (20, 40), (180, 160), 1, WIDTH)
        cv2.line(m, (20, 160), (180, 40), 1, WIDTH)
        img[m > 0] = (0, 0, 200)
        branched = False
    else:
        img, parts = _t_beside_crossing()
        m = np.zeros_like(parts["a"])
        for p in parts.values():
            m |= p
        branched = True
    kernel = np.ones((3, 3), np.uint8)
    changed = cv2.dilate(m, kernel) if op == "dilate" else cv2.erode(m, kernel)
    a = segment_instances(img, m, branched=branched, method="loom")
    b = segment_instances(img, changed, branched=branched, method="loom")
    assert len(a.routes) == len(b.routes)
    # each route's centreline keeps its place: pixels within 2 px of a route of the other run
    for ra in a.routes:
        best = 0.0
        for rb in b.routes:
            grown = cv2.dilate(rb.mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
            best = max(best, float(grown[ra.pixels[:, 0], ra.pixels[:, 1]].mean()))
        assert best > 0.97


def test_method_and_options_are_checked() -> None:
    img, m = _canvas()
    cv2.line(m, (20, 100), (180, 100), 1, WIDTH)
    with pytest.raises(ValueError, match="method"):
        segment_instances(img, m, method="nope")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="LoomOptions"):  # a faithful-only option
        segment_instances(img, m, method="loom", options=FaithfulOptions(orphans=False))
    faithful = FaithfulOptions(orphans=False)
    assert len(segment_instances(img, m, method="faithful", options=faithful).routes) == 1


@pytest.mark.parametrize("method", METHODS)
def test_observed_graph_validates_unchanged(method: str) -> None:
    from schemas.graph import ObservedGraphSpec

    img, parts = _t_beside_crossing()
    m = np.zeros_like(parts["a"])
    for p in parts.values():
        m |= p
    cv2.circle(m, (160, 150), 20, 1, 5)  # a closed loop as well
    graph = segment_instances(img, m, method=method).graph  # type: ignore[arg-type]
    dumped = graph.model_dump(by_alias=True)
    assert ObservedGraphSpec.model_validate(dumped) == graph
    assert any(s["from"] == s["to"] for s in dumped["segments"])  # the loop


def test_clean_fast_equals_clean_mask() -> None:
    from perception.image.clean import clean_mask_fast
    from perception.image.masks import clean_mask

    rng = np.random.default_rng(3)
    for k in range(60):
        m = rng.random((50, 70)) < rng.uniform(0.2, 0.85)
        if k % 2:
            m[:4] = False  # away from the border too
        assert np.array_equal(clean_mask_fast(m), clean_mask(m))


def test_a_broken_cable_is_bridged() -> None:
    img, m = _canvas()
    cv2.line(m, (20, 100), (90, 100), 1, WIDTH)
    cv2.line(m, (110, 100), (180, 100), 1, WIDTH)  # a 20 px gap, in line
    cv2.line(m, (20, 160), (180, 190), 1, WIDTH)  # another cable, not in line with either
    img[m > 0] = (0, 0, 200)
    out = segment_instances(img, m, branched=False, method="loom")
    assert len(out.routes) == 2
    whole = np.zeros_like(m)
    cv2.line(whole, (20, 100), (180, 100), 1, WIDTH)
    assert max(_iou(r.mask, (m > 0) & (whole > 0)) for r in out.routes) > 0.95
    apart = segment_instances(
        img, m, branched=False, method="loom", options=LoomOptions(max_gap=0, junction_gap=0)
    )
    assert len(apart.routes) == 3


def test_a_cable_broken_at_a_crossing_joins_the_crossing() -> None:
    img, m = _canvas()
    a, b = np.zeros_like(m), np.zeros_like(m)
    cv2.line(a, (100, 10), (100, 190), 1, WIDTH)  # on top
    cv2.line(b, (10, 100), (190, 100), 1, WIDTH)
    b[:, 89:95] = 0  # the lower cable's mask breaks just before the top one
    img[b > 0], img[a > 0] = (220, 0, 0), (0, 0, 220)
    out = segment_instances(
        img, a | b, branched=False, method="loom", options=LoomOptions(max_gap=0)
    )
    assert len(out.routes) == 2
    assert min(_best_ious([r.mask for r in out.routes], [a > 0, (b > 0) & (a == 0)])) > 0.9
    apart = segment_instances(
        img, a | b, branched=False, method="loom", options=LoomOptions(junction_gap=0)
    )
    assert len(apart.routes) == 3


def test_a_break_of_one_and_a_half_widths_before_a_crossing_is_joined() -> None:
    # a network's mask often thins out over more than a width where a cable dips under
    # another (EWD c2_25): the default reach of two widths joins it, one width does not
    img, m = _canvas()
    a, b = np.zeros_like(m), np.zeros_like(m)
    cv2.line(a, (100, 10), (100, 190), 1, WIDTH)  # on top
    cv2.line(b, (10, 100), (190, 100), 1, WIDTH)
    b[:, 82:95] = 0  # 13 px: about one and a half widths before the top cable's edge
    img[b > 0], img[a > 0] = (220, 0, 0), (0, 0, 220)
    out = segment_instances(
        img, a | b, branched=False, method="loom", options=LoomOptions(max_gap=0)
    )
    assert len(out.routes) == 2
    assert min(_best_ious([r.mask for r in out.routes], [a > 0, (b > 0) & (a == 0)])) > 0.9
    short = LoomOptions(max_gap=0, junction_gap=1.0)
    assert (
        len(segment_instances(img, a | b, branched=False, method="loom", options=short).routes) == 3
    )


def test_a_speck_of_false_cable_is_no_route_but_a_short_end_at_the_border_is() -> None:
    img, m = _canvas()
    cv2.line(m, (20, 60), (180, 60), 1, WIDTH)  # a cable
    # the same stroke, two and a half widths long, inside the picture (a speck) and at its
    # border (a cable that only just enters it)
    cv2.line(m, (90, 140), (112, 140), 1, WIDTH)
    cv2.line(m, (0, 180), (22, 180), 1, WIDTH)
    img[m > 0] = (0, 0, 200)
    out = segment_instances(img, m, method="loom")
    assert len(out.routes) == 2
    assert all(not r.mask[136:145, 90:113].any() for r in out.routes)
    assert any(r.mask[180, 5] for r in out.routes)
    every = segment_instances(img, m, method="loom", options=LoomOptions(min_route_length=0))
    assert len(every.routes) == 3
    only = np.zeros_like(m)
    cv2.line(only, (90, 140), (112, 140), 1, WIDTH)  # nothing but the speck: no route, said so
    alone = segment_instances(img, only, method="loom")
    assert alone.routes == () and alone.reason == "no route"


def test_the_crossing_goes_to_the_cable_on_top() -> None:
    img, m = _canvas()
    red, blue = np.zeros_like(m), np.zeros_like(m)
    cv2.line(red, (20, 20), (180, 180), 1, WIDTH)
    cv2.line(blue, (20, 180), (180, 20), 1, WIDTH)
    img[red > 0] = (0, 0, 220)
    img[blue > 0] = (220, 0, 0)  # blue drawn last: on top
    top = blue > 0
    bottom = (red > 0) & ~top
    out = segment_instances(img, red | blue, branched=False, method="loom")
    ious = _best_ious([r.mask for r in out.routes], [top, bottom])
    split = segment_instances(
        img, red | blue, branched=False, method="loom", options=LoomOptions(top_contrast=None)
    )
    assert min(ious) > min(_best_ious([r.mask for r in split.routes], [top, bottom]))
    assert min(ious) > 0.95


def test_swaps_of_parallel_cables_are_dropped_in_branched_images() -> None:
    img, _ = _canvas(160, 300)
    red, blue = np.zeros((160, 300), np.uint8), np.zeros((160, 300), np.uint8)
    cv2.polylines(red, [np.array([(10, 30), (100, 76), (200, 76), (290, 30)])], False, 1, 7)
    cv2.polylines(blue, [np.array([(10, 130), (100, 84), (200, 84), (290, 130)])], False, 1, 7)
    img[red > 0], img[blue > 0] = (0, 0, 220), (220, 0, 0)
    every = segment_instances(
        img, red | blue, branched=True, method="loom", options=LoomOptions(swap_ratio=0)
    )
    assert len(every.routes) > 2  # the two cables and the swaps between them
    for options in (LoomOptions(), LoomOptions(select_branched=True)):
        chosen = segment_instances(img, red | blue, branched=True, method="loom", options=options)
        assert len(chosen.routes) == 2
        assert min(_best_ious([r.mask for r in chosen.routes], [red > 0, blue > 0])) > 0.8


def test_swaps_are_kept_where_the_cables_share_a_colour() -> None:
    img, _ = _canvas(160, 300)
    red, blue = np.zeros((160, 300), np.uint8), np.zeros((160, 300), np.uint8)
    cv2.polylines(red, [np.array([(10, 30), (100, 76), (200, 76), (290, 30)])], False, 1, 7)
    cv2.polylines(blue, [np.array([(10, 130), (100, 84), (200, 84), (290, 130)])], False, 1, 7)
    img[(red | blue) > 0] = (0, 0, 220)  # nothing tells which way each cable goes
    found = segment_instances(img, red | blue, branched=True, method="loom")
    assert len(found.routes) == len(
        segment_instances(img, red | blue, branched=True, options=LoomOptions(swap_ratio=0)).routes
    )


def _fork(
    h: int = 160, w: int = 300
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]:
    """Two cables that come from opposite sides and run on side by side to the right edge."""
    img, _ = _canvas(h, w)
    red, blue = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    cv2.polylines(red, [np.array([(10, 20), (110, 76), (299, 76)])], False, 1, 7)
    cv2.polylines(blue, [np.array([(10, 140), (110, 84), (299, 84)])], False, 1, 7)
    img[red > 0], img[blue > 0] = (0, 0, 220), (220, 0, 0)
    return img, red, blue


def test_near_a_fork_each_route_keeps_its_own_side() -> None:
    img, red, blue = _fork()
    whole = segment_instances(img, red | blue, method="loom", options=LoomOptions(fork_lanes=False))
    lanes = segment_instances(img, red | blue, method="loom")
    assert len(lanes.routes) == len(whole.routes) == 2
    truth = [red > 0, blue > 0]
    before = _best_ious([r.mask for r in whole.routes], truth)
    after = _best_ious([r.mask for r in lanes.routes], truth)
    assert all(a > b + 0.02 for a, b in zip(after, before, strict=True))
    # only the stretch next to the fork is split: the far part of the trunk stays shared
    shared = lanes.routes[0].mask & lanes.routes[1].mask
    assert shared[:, 250:].sum() > 0.9 * (red | blue)[:, 250:].astype(bool).sum()


def test_fork_lanes_leave_unbranched_images_alone() -> None:
    img, red, blue = _fork()
    plain = segment_instances(
        img, red | blue, branched=False, method="loom", options=LoomOptions(fork_lanes=False)
    )
    lanes = segment_instances(img, red | blue, branched=False, method="loom")
    assert all(
        np.array_equal(a.mask, b.mask) for a, b in zip(plain.routes, lanes.routes, strict=True)
    )


def test_element_pixels_are_the_element_mask() -> None:
    _, red, blue = _fork()
    sk = skeletonize_mask((red | blue) > 0)
    el = ElementMasks(sk, [])
    for p in sk.paths:
        rows, cols = np.nonzero(el.mask([p.index]))
        px = el.pixels(p.index)
        assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == sorted(
            map(tuple, px.tolist())
        )
