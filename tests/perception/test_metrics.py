"""DICE (Eq. 12), PQ_dlo (Eq. 13, as the CVF-DLO authors compute it), standard PQ (per image
and pooled over a set from its TP, FP, FN) and the mask IoU of a mask source."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from perception.evaluation.metrics import (
    ImageScores,
    MaskOverlap,
    MeanScores,
    PanopticCounts,
    dice,
    foreground,
    mask_overlap,
    mean_by_tier,
    mean_scores,
    panoptic_counts,
    panoptic_quality,
    pooled_panoptic,
    pq_dlo,
    score_image,
)


def row(*bits: int) -> np.ndarray:
    """A 1 × n mask from 0/1 values: small enough to count by hand."""
    return np.array([bits], dtype=bool)


def reference_pq_dlo(pred: list[np.ndarray], gt: list[np.ndarray]) -> float:
    """The authors' loop, pair by pair (``Evaluation/PQ_BWH.py``), without their epsilon."""
    num = den = 0.0
    for t in gt:
        candidates = []
        for p in pred:
            inter = float((p & t).sum())
            union = float((p | t).sum())
            candidates.append((inter * inter / union, union))
        best = sorted(candidates, key=lambda c: c[0], reverse=True)[0]  # stable: first wins
        num += best[0]
        den += best[1]
    return num / den


# --------------------------------------------------------------------------- hand-made


class TestHandMade:
    def test_identical_is_one(self) -> None:
        t = [row(1, 1, 0, 0, 0), row(0, 0, 0, 1, 1)]
        assert dice(foreground(t), foreground(t)) == 1.0
        assert pq_dlo(t, t) == 1.0
        assert panoptic_quality(t, t) == 1.0

    def test_disjoint_is_zero(self) -> None:
        p, t = [row(1, 1, 0, 0)], [row(0, 0, 1, 1)]
        assert dice(p[0], t[0]) == 0.0
        assert pq_dlo(p, t) == 0.0
        assert panoptic_quality(p, t) == 0.0

    def test_half_overlap_by_hand(self) -> None:
        # |p| = |t| = 4, |p ∩ t| = 2, |p ∪ t| = 6, IoU = 1/3.
        p, t = row(1, 1, 1, 1, 0, 0), row(0, 0, 1, 1, 1, 1)
        assert dice(p, t) == pytest.approx(2 * 2 / (4 + 4))  # 0.5
        assert pq_dlo([p], [t]) == pytest.approx(2 * (1 / 3) / 6)  # 1/9: IoU² when one pair
        assert panoptic_quality([p], [t]) == 0.0  # IoU 1/3 ≤ 0.5: FP 1, FN 1

    def test_prediction_inside_ground_truth(self) -> None:
        # |p| = 3 inside |t| = 4: IoU = 3/4.
        p, t = row(1, 1, 1, 0), row(1, 1, 1, 1)
        assert dice(p, t) == pytest.approx(6 / 7)
        assert pq_dlo([p], [t]) == pytest.approx(3 * 0.75 / 4)  # 9/16
        assert panoptic_quality([p], [t]) == pytest.approx(0.75)  # one TP

    def test_pq_dlo_is_not_one_to_one(self) -> None:
        # One prediction covering two routes is chosen by both: each pair has
        # |p ∩ t| = 4, |p ∪ t| = 8, so PQ_dlo = (4·½ + 4·½) / (8 + 8) = 1/4.
        t1 = row(1, 1, 1, 1, 0, 0, 0, 0)
        t2 = row(0, 0, 0, 0, 1, 1, 1, 1)
        big = t1 | t2
        assert pq_dlo([big], [t1, t2]) == pytest.approx(0.25)
        # The standard PQ matches one-to-one at IoU > 0.5: IoU 0.5 is no match.
        assert panoptic_quality([big], [t1, t2]) == 0.0
        # Matched to both routes it scores as if each route had its own prediction of
        # IoU ½; a one-to-one score would leave t2 unmatched: (4·½ + 0) / (8 + 4) = 1/6.
        assert pq_dlo([big], [t1, t2]) == pytest.approx(pq_dlo([big], [t1]))

    def test_extra_predictions_cost_pq_dlo_nothing_but_lower_pq(self) -> None:
        t1 = row(1, 1, 0, 0, 0, 0, 0, 0)
        t2 = row(0, 0, 0, 1, 1, 0, 0, 0)
        extra = row(0, 0, 0, 0, 0, 0, 1, 1)
        assert pq_dlo([t1, t2], [t1, t2]) == 1.0
        assert pq_dlo([t1, t2, extra], [t1, t2]) == 1.0
        assert pq_dlo([extra, t1, t2], [t1, t2]) == 1.0
        # PQ = (1 + 1) / (2 + 1/2 + 0)
        assert panoptic_quality([t1, t2, extra], [t1, t2]) == pytest.approx(0.8)

    def test_iou_exactly_half_is_no_match(self) -> None:
        p, t = row(1, 1, 0, 0), row(1, 1, 1, 1)  # IoU = 2/4
        assert panoptic_quality([p], [t]) == 0.0
        assert panoptic_quality([p], [t], iou_threshold=0.5) == 0.0
        assert pq_dlo([p], [t]) == pytest.approx(2 * 0.5 / 4)
        q = row(1, 1, 1, 0)  # IoU = 3/4 > 0.5
        assert panoptic_quality([q], [t]) == pytest.approx(0.75)
        assert panoptic_quality([q], [t], iou_threshold=0.75) == 0.0

    def test_untouched_ground_truth_pairs_with_the_first_prediction(self) -> None:
        # The authors' stable sort: t2 meets no prediction, so its pair is the first
        # prediction, whose union with t2 enters the denominator. Order matters then.
        t1 = row(1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0)
        t2 = row(0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0)
        q = row(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1)
        assert pq_dlo([t1, q], [t1, t2]) == pytest.approx(4 / (4 + 8))  # t2 with t1
        assert pq_dlo([q, t1], [t1, t2]) == pytest.approx(4 / (4 + 6))  # t2 with q
        for pred in ([t1, q], [q, t1]):
            assert pq_dlo(pred, [t1, t2]) == pytest.approx(reference_pq_dlo(pred, [t1, t2]))

    def test_overlapping_ground_truth_matches_one_to_one(self) -> None:
        # BWH routes share trunks: t1 and t2 overlap with IoU 6/8 > 0.5.
        t1 = row(1, 1, 1, 1, 1, 1, 1, 0)
        t2 = row(0, 1, 1, 1, 1, 1, 1, 1)
        assert panoptic_quality([t1, t2], [t1, t2]) == 1.0
        assert panoptic_quality([t2, t1], [t1, t2]) == 1.0
        assert panoptic_quality([t1], [t1, t2]) == pytest.approx(1 / (1 + 0.5))
        assert pq_dlo([t1], [t1, t2]) == pytest.approx((7 + 6 * 6 / 8) / (7 + 8))


class TestEdgeCases:
    def test_empty_sets(self) -> None:
        t = row(1, 1, 0)
        assert pq_dlo([], [t]) == 0.0
        assert panoptic_quality([], [t]) == 0.0
        assert pq_dlo([t], []) == 0.0
        assert panoptic_quality([t], []) == 0.0
        assert pq_dlo([], []) == 1.0
        assert panoptic_quality([], []) == 1.0

    def test_instances_without_pixels_are_dropped(self) -> None:
        t, nothing = row(1, 1, 0), row(0, 0, 0)
        assert pq_dlo([nothing, t], [t]) == 1.0
        assert pq_dlo([t], [t, nothing]) == 1.0
        assert panoptic_quality([t, nothing], [t]) == 1.0
        assert pq_dlo([nothing], [nothing]) == 1.0  # both sets empty

    def test_dice_of_empty_masks(self) -> None:
        empty = np.zeros((3, 4), dtype=bool)
        assert dice(empty, empty) == 1.0
        assert dice(empty[:1, :2], row(1, 0)) == 0.0

    @pytest.mark.parametrize(
        ("pred", "gt"),
        [
            ([np.ones((2, 3), bool)], [np.ones((3, 2), bool)]),
            ([np.ones((2, 3), bool), np.ones((3, 2), bool)], [np.ones((2, 3), bool)]),
        ],
    )
    def test_shape_mismatch(self, pred: list[np.ndarray], gt: list[np.ndarray]) -> None:
        with pytest.raises(ValueError, match="shape"):
            pq_dlo(pred, gt)

    def test_bad_inputs(self) -> None:
        with pytest.raises(ValueError, match="2-D boolean"):
            pq_dlo(np.ones((2, 2), bool), [np.ones((2, 2), bool)])
        with pytest.raises(ValueError, match="integer"):
            pq_dlo(np.ones((2, 2), float), [np.ones((2, 2), bool)])
        with pytest.raises(ValueError, match="shape"):
            dice(np.ones((2, 2)), np.ones((2, 3)))
        with pytest.raises(ValueError, match="iou_threshold"):
            panoptic_quality([row(1)], [row(1)], iou_threshold=0.3)
        with pytest.raises(ValueError, match="empty"):
            foreground([])


class TestInputForms:
    def test_list_stack_and_label_image_agree(self) -> None:
        labels = np.array([[1, 1, 0, 2], [0, 3, 3, 2]], dtype=np.uint8)
        masks = [labels == k for k in (1, 2, 3)]
        pred = [np.roll(m, 1, axis=1) for m in masks]
        expected = pq_dlo(pred, masks)
        assert pq_dlo(pred, np.stack(masks)) == expected
        assert pq_dlo(pred, labels) == expected
        assert pq_dlo(pred, labels.astype(np.int64) * 7) == expected
        assert pq_dlo(pred, np.where(labels > 0, labels.astype(np.int64) - 10, 0)) == expected
        assert panoptic_quality(np.stack(pred).astype(np.uint8), labels) == panoptic_quality(
            pred, masks
        )
        assert (foreground(labels) == (labels > 0)).all()

    def test_score_image(self) -> None:
        t1, t2 = row(1, 1, 0, 0), row(0, 0, 1, 1)
        gt_mask = row(1, 1, 1, 1)
        scores = score_image([t1], [t1, t2], gt_mask, name="x_1", tier="x")
        # t2 meets no prediction and pairs with t1's: PQ_dlo = 2 / (2 + 4).
        assert (scores.name, scores.tier) == ("x_1", "x")
        assert (scores.dice, scores.pq_dlo, scores.pq) == pytest.approx((2 / 3, 1 / 3, 2 / 3))
        wide = score_image([t1], [t1, t2], gt_mask, pred_mask=gt_mask)
        assert wide.dice == 1.0
        assert score_image([], [t1], gt_mask).dice == 0.0
        with pytest.raises(ValueError, match="gt_mask"):
            score_image([t1], [t1], np.ones((2, 4), bool))


class TestAggregation:
    def test_means_overall_and_per_tier(self) -> None:
        scores = [
            ImageScores("b10_0", "b10", 1.0, 0.5, 0.25),
            ImageScores("b2_0", "b2", 0.5, 0.0, 0.0),
            ImageScores("b2_1", "b2", 1.0, 1.0, 1.0),
        ]
        mean = mean_scores(scores)
        assert mean.count == 3
        assert (mean.dice, mean.pq_dlo, mean.pq) == pytest.approx((2.5 / 3, 0.5, 1.25 / 3))
        tiers = mean_by_tier(scores)
        assert list(tiers) == ["b2", "b10"]  # natural order
        assert tiers["b2"] == MeanScores(2, 0.75, 0.5, 0.5)
        assert mean_by_tier([]) == {}
        with pytest.raises(ValueError, match="empty"):
            mean_scores([])


class TestPooled:
    def test_counts_of_one_image(self) -> None:
        t1, t2 = row(1, 1, 1, 0, 0, 0), row(0, 0, 0, 1, 1, 1)
        # t1 found exactly, t2 by a prediction of IoU 2/3; the last one (IoU 1/3) is no match
        pred = [t1, row(0, 0, 0, 1, 1, 0), row(0, 0, 0, 0, 0, 1)]
        counts = panoptic_counts(pred, [t1, t2])
        assert (counts.tp, counts.fp, counts.fn) == (2, 1, 0)
        assert counts.iou_sum == pytest.approx(1 + 2 / 3)
        assert counts.pq == pytest.approx((1 + 2 / 3) / 2.5) == panoptic_quality(pred, [t1, t2])
        assert panoptic_counts([], [t1]) == PanopticCounts(tp=0, fp=0, fn=1, iou_sum=0.0)
        assert panoptic_counts([], []).pq == 1.0  # nothing to find, nothing found

    def test_score_image_carries_the_counts(self) -> None:
        t1, t2 = row(1, 1, 0, 0), row(0, 0, 1, 1)
        scores = score_image([t1], [t1, t2], row(1, 1, 1, 1))
        assert scores.counts == PanopticCounts(tp=1, fp=0, fn=1, iou_sum=1.0)
        assert scores.pq == scores.counts.pq

    def test_pooled_pq_weighs_instances_not_images(self) -> None:
        full = row(1, 1, 1, 1)
        one = score_image([full], [full], full)  # one cable, found: PQ 1
        t = [row(1, 0, 0, 0), row(0, 1, 0, 0), row(0, 0, 1, 0), row(0, 0, 0, 1)]
        four = score_image([t[0]], t, full)  # four cables, one found: PQ 1 / (1 + 3/2)
        assert mean_scores([one, four]).pq == pytest.approx((1 + 0.4) / 2)
        pooled = pooled_panoptic([one, four])
        assert (pooled.tp, pooled.fp, pooled.fn) == (2, 0, 3)
        assert pooled.pq == pytest.approx(2 / (2 + 3 / 2))  # Kirillov's PQ of the set
        assert pooled_panoptic([]) == PanopticCounts()

    def test_mask_overlap_pools_pixels(self) -> None:
        small = mask_overlap(row(1, 0), row(1, 1))  # IoU 1/2 over 2 pixels
        large = mask_overlap(row(1, 1, 1, 1, 1, 1, 1, 1, 1, 0), row(1, 1, 1, 1, 1, 1, 1, 1, 1, 1))
        assert small == MaskOverlap(1, 2) and large.iou == pytest.approx(0.9)
        assert (small + large).iou == pytest.approx(10 / 12)  # not the mean of the IoUs, 0.7
        assert mask_overlap(row(0, 0), row(0, 0)).iou == 1.0
        assert MaskOverlap().iou == 1.0
        with pytest.raises(ValueError, match="shape"):
            mask_overlap(row(1, 0), row(1, 0, 0))


# --------------------------------------------------------------------------- properties

masks_4x5 = arrays(np.bool_, (4, 5))


@settings(max_examples=200, deadline=None)
@given(st.lists(masks_4x5, min_size=1, max_size=4), st.lists(masks_4x5, min_size=1, max_size=4))
def test_pq_dlo_equals_the_authors_loop(pred: list[np.ndarray], gt: list[np.ndarray]) -> None:
    pred = [p for p in pred if p.any()]
    gt = [t for t in gt if t.any()]
    if pred and gt:
        assert pq_dlo(pred, gt) == pytest.approx(reference_pq_dlo(pred, gt))


@settings(max_examples=200, deadline=None)
@given(st.lists(masks_4x5, max_size=4), st.lists(masks_4x5, max_size=4))
def test_scores_lie_in_unit_interval(pred: list[np.ndarray], gt: list[np.ndarray]) -> None:
    assert 0.0 <= pq_dlo(pred, gt) <= 1.0
    assert 0.0 <= panoptic_quality(pred, gt) <= 1.0
    assert pq_dlo(gt, gt) == 1.0
    assert panoptic_quality(gt, gt) == 1.0


@settings(max_examples=100, deadline=None)
@given(st.lists(masks_4x5, min_size=1, max_size=4), st.lists(masks_4x5, max_size=3))
def test_extra_predictions_never_lower_pq_dlo(
    gt: list[np.ndarray], extra: list[np.ndarray]
) -> None:
    gt = [t for t in gt if t.any()]
    assume(gt)
    # Appended after the exact matches, an extra can at best tie, and ties go to the first.
    assert pq_dlo(gt + extra, gt) == 1.0
    assert panoptic_quality(gt + extra, gt) <= 1.0
