"""Routes and route masks of CVF-DLO §III (perception.instances) on drawn images and
BWH."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from perception.image.io import InvalidImage
from perception.instances import Instances, LoomOptions, segment_instances
from schemas.graph import ObservedGraphSpec
from tests.conftest import require_data

WIDTH = 9


def _canvas(h: int = 200, w: int = 200) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    return np.full((h, w, 3), 30, np.uint8), np.zeros((h, w), np.uint8)


def _iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_straight_cable_is_one_route() -> None:
    img, m = _canvas()
    cv2.line(img, (20, 100), (180, 100), (0, 0, 220), WIDTH)
    cv2.line(m, (20, 100), (180, 100), 1, WIDTH)
    out = segment_instances(img, m)
    assert isinstance(out, Instances) and out.reason is None
    (route,) = out.routes
    assert _iou(route.mask, m > 0) > 0.95
    assert not (route.mask & (m == 0)).any()
    assert len(route.ends) == 2 and not route.closed
    assert isinstance(out.graph, ObservedGraphSpec) and out.graph.units == "px"
    assert len(out.graph.segments) == 1 and len(out.graph.nodes) == 2


@pytest.mark.parametrize("branched", [True, False, "auto"])
def test_x_of_two_colours_gives_two_routes(branched: bool | str) -> None:
    img, m = _canvas()
    red, blue = np.zeros_like(m), np.zeros_like(m)
    cv2.line(red, (20, 20), (180, 180), 1, WIDTH)
    cv2.line(blue, (20, 180), (180, 20), 1, WIDTH)
    img[red > 0] = (0, 0, 220)
    img[blue > 0] = (220, 0, 0)
    out = segment_instances(img, red | blue, branched=branched)  # type: ignore[arg-type]
    assert len(out.routes) == 2
    ious = sorted(max(_iou(r.mask, c > 0) for c in (red, blue)) for r in out.routes)
    assert ious[0] > 0.8
    best = {int(np.argmax([_iou(r.mask, c > 0) for c in (red, blue)])) for r in out.routes}
    assert best == {0, 1}
    assert all(len(r.intersections) == 1 for r in out.routes)
    px = out.routes[0].pixels
    assert np.abs(np.diff(px, axis=0)).max() <= 1  # bridged across the intersection disc


def test_y_branch_routes_from_trunk_into_each_arm() -> None:
    img, m = _canvas()
    for end in ((50, 20), (150, 20)):
        cv2.line(m, (100, 110), end, 1, WIDTH)
    cv2.line(m, (100, 190), (100, 110), 1, WIDTH)
    img[m > 0] = (0, 200, 0)
    out = segment_instances(img, m, branched=True)
    trunk = (190, 100)

    def near(p: tuple[int, int], q: tuple[int, int]) -> bool:
        return abs(p[0] - q[0]) + abs(p[1] - q[1]) < 12

    tips = []
    for r in out.routes:
        a, b = (e.pixel for e in r.ends)
        if near(a, trunk):
            tips.append(b)
        elif near(b, trunk):
            tips.append(a)
    assert any(near(t, (20, 50)) for t in tips) and any(near(t, (20, 150)) for t in tips)


def test_ring_is_one_closed_route() -> None:
    img, m = _canvas()
    cv2.circle(m, (100, 100), 60, 1, WIDTH)
    img[m > 0] = (200, 200, 0)
    out = segment_instances(img, m)
    (route,) = out.routes
    assert route.closed and route.ends == ()
    assert _iou(route.mask, m > 0) > 0.9


def test_empty_mask_gives_reason() -> None:
    img, m = _canvas()
    out = segment_instances(img, m)
    assert out.routes == () and out.reason == "empty mask"


def test_size_mismatch_names_both_sizes() -> None:
    img, _ = _canvas(100, 120)
    with pytest.raises(InvalidImage, match=r"\(50, 60\).*\(100, 120\)"):
        segment_instances(img, np.zeros((50, 60), bool))


def test_unknown_option() -> None:
    img, m = _canvas()
    with pytest.raises(TypeError):
        segment_instances(img, m, options=LoomOptions(bogus=1))  # type: ignore[call-arg]


def test_bwh_images(loom_data: Path) -> None:
    root = loom_data / "cvf-dlo" / "BWH"
    names = ["b2_0", "b3_1"] if (root / "imgs" / "b3_1.jpg").exists() else ["b2_0", "b2_1"]
    for name in names:
        img_path, mask_path = root / "imgs" / f"{name}.jpg", root / "masks" / f"{name}.png"
        require_data("BWH", img_path, mask_path)
        img = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
        gt = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE) > 127
        segment_instances(img, gt)  # warm-up
        t0 = time.perf_counter()
        out = segment_instances(img, gt)
        ms = (time.perf_counter() - t0) * 1e3
        print(f"{name} {img.shape[1]}x{img.shape[0]}: {len(out.routes)} routes in {ms:.1f} ms")
        assert out.routes, out.reason
        for r in out.routes:
            assert r.mask.any()
            assert not (r.mask & ~gt).any()


def test_shallow_crossing_of_unbranched_cables_is_one_crossing() -> None:
    """Thinning splits a shallow crossing into two bifurcations; unbranched, they are one."""
    import cv2

    h, w = 200, 400  # a 40° crossing: the two bifurcations lie ~30 px apart
    first = np.zeros((h, w), np.uint8)
    second = np.zeros((h, w), np.uint8)
    cv2.line(first, (10, 30), (390, 170), 255, 11)
    cv2.line(second, (10, 170), (390, 30), 255, 11)
    mask = np.maximum(first, second) > 0
    image = np.zeros((h, w, 3), np.uint8)
    image[mask] = (40, 160, 220)  # one colour: only geometry can resolve the crossing
    found = segment_instances(image, mask, branched=False)
    cables = [first > 0, second > 0]
    best = [max(_iou(r.mask, c) for r in found.routes) for c in cables]
    assert min(best) > 0.8, best
    paper = segment_instances(image, mask, branched=False, options=LoomOptions(crossing_merge=0))
    assert [i.degree for i in paper.skeleton.intersections] == [3, 3]  # the paper's V turns
    assert [i.degree for i in found.skeleton.intersections] == [4]
