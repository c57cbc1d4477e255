"""``branched="auto"``: each junction judged a crossing or a bifurcation, on drawn images and data.

The drawn images are the shapes that tell the two apart (or would fool a simpler rule): loose
cables crossing at right angles and at a shallow angle (thinning splits that one in two), one
cable crossing itself, a harness trunk splitting in a Y, two branches leaving a trunk close
together (a K), and a bundle from which one cable loops off and rejoins (its ends pair straight
through, but the bundle is twice as wide as the loop). Where a drawing holds one kind only,
``"auto"`` must give what the right fixed setting gives.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from perception.dlo.skeleton import skeletonize_mask
from perception.instances import FaithfulOptions, Instances, LoomOptions, segment_instances
from perception.instances.cleanup import simplify_skeleton
from perception.instances.end_matching import end_directions
from perception.instances.junctions import judge_junctions
from perception.instances.prepare import cable_width
from tests.conftest import require_data

Drawing = tuple[NDArray[np.uint8], NDArray[np.uint8]]


def _iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _best(found: Instances, truth: list[NDArray[np.bool_]]) -> list[float]:
    return [max((_iou(r.mask, t) for r in found.routes), default=0.0) for t in truth]


def _same(a: Instances, b: Instances) -> bool:
    """The same routes: masks, centrelines and costs."""
    return len(a.routes) == len(b.routes) and all(
        np.array_equal(x.mask, y.mask) and np.array_equal(x.pixels, y.pixels) and x.cost == y.cost
        for x, y in zip(a.routes, b.routes, strict=True)
    )


def _cross() -> tuple[NDArray[np.uint8], list[NDArray[np.uint8]]]:
    """A red and a blue cable crossing at right angles."""
    img = np.full((200, 200, 3), 30, np.uint8)
    red, blue = np.zeros((200, 200), np.uint8), np.zeros((200, 200), np.uint8)
    cv2.line(red, (20, 20), (180, 180), 1, 9)
    cv2.line(blue, (20, 180), (180, 20), 1, 9)
    img[red > 0], img[blue > 0] = (0, 0, 220), (220, 0, 0)
    return img, [red, blue]


def _shallow(h: int = 200, w: int = 400, y: int = 100) -> list[NDArray[np.uint8]]:
    """Two cables crossing at about 40°: thinning makes two junctions ~30 px apart."""
    first, second = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    cv2.line(first, (10, y - 70), (w - 10, y + 70), 1, 11)
    cv2.line(second, (10, y + 70), (w - 10, y - 70), 1, 11)
    return [first, second]


def _y_harness() -> tuple[NDArray[np.uint8], list[NDArray[np.uint8]]]:
    """A red and a blue cable side by side in a trunk, parting at a Y."""
    img = np.full((200, 300, 3), 30, np.uint8)
    red, blue = np.zeros((200, 300), np.uint8), np.zeros((200, 300), np.uint8)
    cv2.polylines(red, [np.array([(10, 96), (150, 96), (290, 20)])], False, 1, 7)
    cv2.polylines(blue, [np.array([(10, 104), (150, 104), (290, 180)])], False, 1, 7)
    img[red > 0], img[blue > 0] = (0, 0, 220), (220, 0, 0)
    return img, [red, blue]


def _eye(h: int = 200, w: int = 320, y: int = 60) -> list[NDArray[np.uint8]]:
    """A red and a blue cable bundled; the red one leaves in a loop above and rejoins."""
    red, blue = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
    cv2.line(blue, (5, y + 4), (w - 5, y + 4), 1, 7)
    arc = np.linspace(0, np.pi, 60)
    loop = [(round(160 - 60 * np.cos(a)), round(y - 3 - 45 * np.sin(a))) for a in arc]
    pts = [(5, y - 3), (100, y - 3), *loop, (220, y - 3), (w - 5, y - 3)]
    cv2.polylines(red, [np.array(pts, np.int32)], False, 1, 7)
    return [red, blue]


def _with_trunk(cables: list[NDArray[np.uint8]], trunk: NDArray[np.bool_]) -> list:
    """Each cable's route as a branched data set labels it: its own pixels and the trunk's."""
    bundle = np.zeros(trunk.shape, bool)
    for c in cables:
        bundle |= (c > 0) & trunk
    return [(c > 0) | bundle for c in cables]


def _alpha() -> Drawing:
    """One cable that crosses itself: in from the left, round a loop, out to the right."""
    img, m = np.full((220, 240, 3), 30, np.uint8), np.zeros((220, 240), np.uint8)
    t = np.linspace(0, 1, 400)
    x = 20 + 200 * t + 60 * np.sin(2 * np.pi * t)
    y = 170 - 110 * np.sin(np.pi * t) ** 2
    cv2.polylines(m, [np.stack([x, y], axis=1).round().astype(np.int32)], False, 1, 9)
    img[m > 0] = (0, 160, 220)
    return img, m


def _paint(cables: list[NDArray[np.uint8]], colours: list[tuple[int, int, int]]) -> Drawing:
    img = np.full((*cables[0].shape, 3), 30, np.uint8)
    mask = np.zeros(cables[0].shape, np.uint8)
    for c, colour in zip(cables, colours, strict=True):
        img[c > 0] = colour
        mask |= c
    return img, mask


# --------------------------------------------------------------------------- one kind per image


def test_x_of_two_coloured_cables_is_a_crossing() -> None:
    img, cables = _cross()
    found = segment_instances(img, cables[0] | cables[1])
    assert found.junctions == ("crossing",) and not found.branched
    assert _same(found, segment_instances(img, cables[0] | cables[1], branched=False))
    assert min(_best(found, [c > 0 for c in cables])) > 0.9


def test_shallow_crossing_split_by_thinning_is_merged_into_one() -> None:
    cables = _shallow()
    img, m = _paint(cables, [(40, 160, 220)] * 2)  # one colour: geometry alone decides
    plain = skeletonize_mask(m > 0)
    assert [x.degree for x in plain.intersections] == [3, 3]
    found = segment_instances(img, m)
    assert [x.degree for x in found.skeleton.intersections] == [4]
    assert found.junctions == ("crossing",)
    fixed = segment_instances(img, m, branched=False)
    assert len(found.routes) == len(fixed.routes) == 2
    ious, expected = _best(found, [c > 0 for c in cables]), _best(fixed, [c > 0 for c in cables])
    assert min(ious) > 0.9 and all(a > b - 0.02 for a, b in zip(ious, expected, strict=True))


def test_cable_crossing_itself_is_a_crossing() -> None:
    img, m = _alpha()
    found = segment_instances(img, m)
    assert found.junctions and set(found.junctions) == {"crossing"}
    assert _same(found, segment_instances(img, m, branched=False))
    assert len(found.routes) == 1 and _iou(found.routes[0].mask, m > 0) > 0.95


def test_y_harness_is_a_bifurcation() -> None:
    img, (red, blue) = _y_harness()
    found = segment_instances(img, red | blue)
    assert found.junctions == ("bifurcation",) and found.branched
    assert _same(found, segment_instances(img, red | blue, branched=True))
    trunk = np.zeros(red.shape, bool)
    trunk[:, :150] = True
    assert min(_best(found, _with_trunk([red, blue], trunk))) > 0.8


def test_two_branches_leaving_a_trunk_close_together_stay_two_bifurcations() -> None:
    """A K: the first branch points on towards the second junction, so no cable goes
    straight through the pair and it is not merged into one crossing."""
    cables = [np.zeros((200, 300), np.uint8) for _ in range(3)]
    cv2.polylines(cables[0], [np.array([(10, 92), (140, 92), (240, 20)])], False, 1, 7)
    cv2.line(cables[1], (10, 100), (290, 100), 1, 7)
    cv2.polylines(cables[2], [np.array([(10, 108), (160, 108), (260, 180)])], False, 1, 7)
    img, m = _paint(cables, [(0, 0, 220), (0, 200, 0), (220, 0, 0)])
    found = segment_instances(img, m)
    assert found.junctions == ("bifurcation", "bifurcation")
    assert _same(found, segment_instances(img, m, branched=True))


def test_a_cable_looping_off_a_bundle_is_two_bifurcations() -> None:
    """The ends of the pair of junctions pair straight through, as a cable crossing itself
    would; but the bundle is twice as wide as the loop, and a cable keeps its width."""
    red, blue = _eye()
    img, m = _paint([red, blue], [(0, 0, 220), (220, 0, 0)])
    found = segment_instances(img, m)
    assert found.junctions == ("bifurcation", "bifurcation")
    assert _same(found, segment_instances(img, m, branched=True))
    trunk = np.ones(red.shape, bool)
    trunk[:, 100:220] = False
    assert min(_best(found, _with_trunk([red, blue], trunk))) > 0.8


# --------------------------------------------------------------------------- both in one image


def _harness_above_crossing() -> tuple[Drawing, list[NDArray[np.bool_]]]:
    red, blue = _eye(300, 400)
    first, second = _shallow(300, 400, 210)
    img, m = _paint([red, blue, first, second], [(0, 0, 220), (220, 0, 0), *[(40, 160, 220)] * 2])
    trunk = np.ones(red.shape, bool)
    trunk[:, 100:220] = False
    return (img, m), [*_with_trunk([red, blue], trunk), first > 0, second > 0]


def test_harness_beside_a_crossing_is_judged_junction_by_junction() -> None:
    (img, m), truth = _harness_above_crossing()
    found = segment_instances(img, m)
    assert sorted(found.junctions) == ["bifurcation", "bifurcation", "crossing"]
    assert (found.bifurcations, found.crossings, found.branched) == (2, 1, True)
    assert len(found.routes) == 4  # the bundle's two cables, the two crossing ones
    assert min(_best(found, truth)) > 0.8


@pytest.mark.parametrize("branched", [True, False])
def test_an_override_takes_every_junction_for_its_kind(branched: bool) -> None:
    (img, m), _ = _harness_above_crossing()
    found = segment_instances(img, m, branched=branched)
    kind = "bifurcation" if branched else "crossing"
    assert found.junctions == (kind,) * len(found.skeleton.intersections)
    assert found.branched is branched
    assert _same(found, segment_instances(img, m, branched=np.bool_(branched)))  # type: ignore[arg-type]


def test_judging_apart_without_merging() -> None:
    """With no merge, the two halves of a split crossing are each a crossing, kept apart."""
    cables = _shallow()
    m = (cables[0] | cables[1]) > 0
    width = cable_width(m)
    skeleton = simplify_skeleton(skeletonize_mask(m), spur_length=width)
    directions = end_directions(skeleton, round(1.5 * width))
    common = {"reach": 6.0, "max_turn": 60.0, "max_ratio": 1.5}
    same, kinds = judge_junctions(skeleton, directions, width, merge=0.0, **common)
    assert same is skeleton and kinds == ("crossing", "crossing")
    merged, kinds = judge_junctions(skeleton, directions, width, merge=2.5, **common)
    assert len(merged.intersections) == 1 and kinds == ("crossing",)
    assert len(merged.paths) == len(skeleton.paths) - 1  # the overlap's path is gone
    alone = judge_junctions(skeleton, directions, width, merge=0.0, **common | {"reach": 0.0})
    assert alone[1] == ("bifurcation", "bifurcation")  # each alone is a Y


# --------------------------------------------------------------------------- the paper's method


def test_faithful_decides_for_the_whole_image() -> None:
    img, cables = _cross()
    m = cables[0] | cables[1]
    found = segment_instances(img, m, method="faithful")
    assert set(found.junctions) == {"crossing"}
    assert _same(found, segment_instances(img, m, branched=False, method="faithful"))
    img, (red, blue) = _y_harness()
    found = segment_instances(img, red | blue, method="faithful")
    assert set(found.junctions) == {"bifurcation"}
    assert _same(found, segment_instances(img, red | blue, branched=True, method="faithful"))


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("value", ["yes", "maybe", None, 1])
def test_branched_must_be_a_bool_or_auto(value: object) -> None:
    img, cables = _cross()
    with pytest.raises(ValueError, match="branched"):
        segment_instances(img, cables[0], branched=value)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kind, field, value",
    [
        (LoomOptions, "crossing_ratio", 0.5),
        (LoomOptions, "crossing_turn", -1.0),
        (LoomOptions, "crossing_reach", -1.0),
        (FaithfulOptions, "crossing_ratio", 0.9),
        (FaithfulOptions, "crossing_turn", -5.0),
    ],
)
def test_judging_options_are_checked(kind: type, field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        kind(**{field: value})


# --------------------------------------------------------------------------- data


@pytest.mark.parametrize("name, folder", [("ewd", "EWD"), ("bwh", "BWH"), ("labd", "LABD_Syn")])
def test_auto_is_as_good_as_the_right_fixed_setting(
    loom_data: Path, name: str, folder: str
) -> None:
    """A few images of each kind of set: loose cables (EWD) and harnesses (BWH, LABD)."""
    from perception.evaluation.datasets import open_dataset
    from perception.evaluation.metrics import score_image

    root = require_data(folder, loom_data / "cvf-dlo" / folder)
    data = open_dataset(name, root)
    scores: dict[object, list[float]] = {True: [], False: [], "auto": []}
    for k in range(0, len(data), 8):  # every 8th image: a spread over the tiers
        sample = data[k]
        for setting, out in scores.items():
            found = segment_instances(sample.image, sample.gt_mask, branched=setting)  # type: ignore[arg-type]
            score = score_image([r.mask for r in found.routes], sample.instances, sample.gt_mask)
            out.append(score.pq_dlo)
    best = max(float(np.mean(scores[True])), float(np.mean(scores[False])))
    assert float(np.mean(scores["auto"])) > best - 0.02, scores
