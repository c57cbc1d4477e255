"""DLO instance-segmentation scores: DICE (Eq. 12), PQ_dlo (Eq. 13) and standard PQ.

Three numbers are reported for every image, as in [CVF-DLO]_ §IV-C, Table II (and
``docs/ANCHORS.md``); the authors' evaluation code is ForNe-tech/CVF-DLO, ``Evaluation/``:

* :func:`dice` — Eq. 12 of [CVF-DLO]_, the overlap of the predicted foreground with the
  ground-truth mask. It only measures semantic segmentation (with ground-truth masks mostly
  how wide the routes are drawn).
* :func:`pq_dlo` — Eq. 13 of [CVF-DLO]_ **as the authors' evaluation code computes it**
  (``Evaluation/PQ_BWH.py``, ``PQ_EWD.py``), which is what the published figures measure:
  for each ground-truth instance the best prediction is taken (not one-to-one, unmatched
  predictions cost nothing) and the per-image score is an area-weighted mean of IoU².
* :func:`panoptic_quality` — the standard PQ [PQ]_ (one-to-one matches at
  IoU > 0.5), reported beside PQ_dlo because PQ_dlo forgives extra and merged routes.
  Its terms (:class:`PanopticCounts`: TP, FP, FN and the summed IoU of the matches) add up
  over images, which gives Kirillov's PQ of a whole set (:func:`pooled_panoptic`): a mean of
  per-image PQ weighs an image of one cable as much as one of ten.
* :func:`mask_overlap` — intersection and union of a predicted cable mask with the ground
  truth, for the mask IoU of a mask source; pooled over a set the same way (sums of
  intersections over sums of unions), so that large images are not outweighed by small ones.

Instances may overlap (BWH routes share trunks), so an instance set is a list of boolean
masks, an ``(N, H, W)`` stack, or — for non-overlapping instances — an integer label image.
All pairwise intersections are computed at once, as popcounts of bit-packed masks.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
.. [PQ] A. Kirillov, K. He, R. Girshick, C. Rother, P. Dollár, "Panoptic Segmentation",
   CVPR 2019, Eq. 1.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

__all__ = [
    "ImageScores",
    "InstancesLike",
    "MaskOverlap",
    "MeanScores",
    "PanopticCounts",
    "dice",
    "foreground",
    "mask_overlap",
    "mean_by_tier",
    "mean_scores",
    "panoptic_counts",
    "panoptic_quality",
    "pooled_panoptic",
    "pq_dlo",
    "score_image",
]

#: A set of instances: a sequence of ``(H, W)`` masks, an ``(N, H, W)`` stack (nonzero is
#: foreground; instances may overlap) or an ``(H, W)`` integer label image (0 = background,
#: every other value one instance).
InstancesLike = Sequence[ArrayLike] | NDArray[np.generic]


@dataclass(frozen=True, slots=True)
class PanopticCounts:
    """The terms of Kirillov's PQ ([PQ]_, Eq. 1): they add up over images.

    Attributes
    ----------
    tp, fp, fn : int
        Matched pairs (IoU above the threshold, one-to-one), unmatched predictions,
        unmatched ground-truth instances.
    iou_sum : float
        The summed IoU of the matched pairs.

    Examples
    --------
    >>> a = PanopticCounts(tp=1, fp=0, fn=1, iou_sum=0.9)
    >>> b = PanopticCounts(tp=2, fp=1, fn=0, iou_sum=1.6)
    >>> (a + b).pq  # 2.5 / (3 + 1/2 + 1/2)
    0.625
    """

    tp: int = 0
    fp: int = 0
    fn: int = 0
    iou_sum: float = 0.0

    @property
    def pq(self) -> float:
        """``Σ_TP IoU / (TP + FP/2 + FN/2)``; 1.0 with nothing to find and nothing found."""
        denominator = self.tp + 0.5 * self.fp + 0.5 * self.fn
        return 1.0 if denominator == 0 else self.iou_sum / denominator

    def __add__(self, other: PanopticCounts) -> PanopticCounts:
        return PanopticCounts(
            tp=self.tp + other.tp,
            fp=self.fp + other.fp,
            fn=self.fn + other.fn,
            iou_sum=self.iou_sum + other.iou_sum,
        )


@dataclass(frozen=True, slots=True)
class MaskOverlap:
    """Pixels of a predicted mask and the ground truth in common and in all; they add up.

    Examples
    --------
    >>> (mask_overlap([[1, 1, 0]], [[0, 1, 1]]) + mask_overlap([[1]], [[1]])).iou
    0.5
    """

    intersection: int = 0
    union: int = 0

    @property
    def iou(self) -> float:
        """``|p ∩ t| / |p ∪ t|``; 1.0 when both masks are empty (nothing to find, none found)."""
        return 1.0 if self.union == 0 else self.intersection / self.union

    def __add__(self, other: MaskOverlap) -> MaskOverlap:
        return MaskOverlap(self.intersection + other.intersection, self.union + other.union)


@dataclass(frozen=True, slots=True)
class ImageScores:
    """The three scores of one image, with the image's name and tier for aggregation, and
    the terms of its PQ (:class:`PanopticCounts`) for the PQ of a whole set."""

    name: str
    tier: str
    dice: float
    pq_dlo: float
    pq: float
    counts: PanopticCounts = PanopticCounts()


@dataclass(frozen=True, slots=True)
class MeanScores:
    """Per-image scores averaged over ``count`` images (the authors' ``np.mean``)."""

    count: int
    dice: float
    pq_dlo: float
    pq: float


def dice(pred_mask: ArrayLike, gt_mask: ArrayLike) -> float:
    """DICE of a predicted foreground against the ground-truth mask (Eq. 12).

    Parameters
    ----------
    pred_mask : (H, W) array_like
        Predicted DLO pixels ``p`` (nonzero is foreground), e.g. :func:`foreground` of the
        predicted instances.
    gt_mask : (H, W) array_like
        Ground-truth mask ``t``.

    Returns
    -------
    float
        ``2 |p ∩ t| / (|p| + |t|)`` in [0, 1]; **1.0 when both masks are empty** (nothing to
        find and nothing found), so an empty image does not drag a mean down.

    Raises
    ------
    ValueError
        If the masks are not 2-D or their shapes differ.

    Notes
    -----
    The authors add ``epsilon = 1e-6`` to numerator and denominator; that changes
    no figure and is left out here.

    Examples
    --------
    >>> dice([[1, 1, 0, 0]], [[0, 1, 1, 0]])
    0.5
    """
    p = _as_mask(pred_mask, "pred_mask")
    t = _as_mask(gt_mask, "gt_mask")
    if p.shape != t.shape:
        raise ValueError(f"pred_mask shape {p.shape} differs from gt_mask shape {t.shape}")
    total = int(np.count_nonzero(p)) + int(np.count_nonzero(t))
    if total == 0:
        return 1.0
    return 2.0 * int(np.count_nonzero(p & t)) / total


def pq_dlo(pred_instances: InstancesLike, gt_instances: InstancesLike) -> float:
    """PQ_dlo of one image (Eq. 13), exactly as the CVF-DLO authors' evaluation computes it.

    Parameters
    ----------
    pred_instances, gt_instances : instances
        Predicted routes ``p_i`` and ground-truth routes ``t_j``: a sequence of ``(H, W)``
        masks, an ``(N, H, W)`` stack, or an ``(H, W)`` integer label image (see
        :data:`InstancesLike`). All of one shape.

    Returns
    -------
    float
        ``Σ_j |p*_j ∩ t_j|·IoU(p*_j, t_j) / Σ_j |p*_j ∪ t_j|`` in [0, 1], where ``p*_j`` is
        the prediction with the largest ``|p ∩ t_j|·IoU(p, t_j)`` — an area-weighted mean of
        IoU² over the ground-truth instances.

    Raises
    ------
    ValueError
        If an instance set is malformed or the shapes differ.

    See Also
    --------
    panoptic_quality : the one-to-one standard PQ reported beside it.

    Notes
    -----
    Eq. 13 of [CVF-DLO]_ divides by ``|p ∪ t|``, the union of *all* predicted and
    ground-truth pixels; the authors' code for BWH and EWD (which produced Table II)
    instead divides by the sum of the unions of the chosen pairs. This function follows the
    code, so that our figures compare with theirs:

    1. For every pair compute ``|p_i ∩ t_j|`` and ``|p_i ∪ t_j|`` (one matrix product over
       the foreground pixels).
    2. For each ``t_j`` choose ``p*_j = argmax_i |p_i ∩ t_j|²/|p_i ∪ t_j|``. The choice is
       **not one-to-one**: one prediction that covers two routes is chosen by both, and
       predictions chosen by no ``t_j`` cost nothing.
    3. Return ``Σ_j |p*_j ∩ t_j|²/|p*_j ∪ t_j|  /  Σ_j |p*_j ∪ t_j|``.

    Cost: O(M·N·H·W/64) word operations (bit-packed masks), about 2 ms for 10 × 10
    instances on 896 × 504 on one core.

    Ties go to the first prediction, as in the authors' stable sort. In particular a
    ``t_j`` that no prediction touches is paired with the *first* prediction, whose area
    then enters the denominator: the score depends on the order of the predictions in
    that case, as the authors' does. Edge cases the authors' code leaves undefined (it
    crashes or divides by zero): no predictions → 0.0; no ground truth → 1.0 when there
    are no predictions either, else 0.0. Instances without a pixel are dropped first
    (the authors' instance extraction never yields them). The SBHC script of the
    authors (``PQ_SBHC.py``) is a third variant (a max over ground truth per prediction,
    divided by the global union); it is not reproduced.

    Examples
    --------
    Two routes both matched to one prediction that covers them (IoU 0.5 each):

    >>> t1 = [[1, 1, 0, 0]]; t2 = [[0, 0, 1, 1]]
    >>> pq_dlo([[[1, 1, 1, 1]]], [t1, t2])
    0.25
    """
    return _pq_dlo(_pairs_of(pred_instances, gt_instances))


def panoptic_quality(
    pred_instances: InstancesLike,
    gt_instances: InstancesLike,
    *,
    iou_threshold: float = 0.5,
) -> float:
    """Standard panoptic quality of one image (one-to-one matches at IoU > threshold).

    Parameters
    ----------
    pred_instances, gt_instances : instances
        As for :func:`pq_dlo`.
    iou_threshold : float, optional
        A pair matches when its IoU is strictly greater than this (default 0.5, so an
        IoU of exactly 0.5 is no match). Must lie in [0.5, 1).

    Returns
    -------
    float
        ``PQ = Σ_TP IoU / (TP + FP/2 + FN/2)`` ([PQ]_, Eq. 1), in [0, 1]; 1.0 when both
        sets are empty.

    Raises
    ------
    ValueError
        If ``iou_threshold`` is outside [0.5, 1), or the instances are malformed.

    Notes
    -----
    With non-overlapping instances a match at IoU > 0.5 is unique by construction
    ([PQ]_, Theorem 1). BWH routes overlap on shared trunks, so one prediction can exceed
    0.5 with two ground-truth routes; the matches are then chosen by a maximum-weight
    one-to-one assignment (``scipy.optimize.linear_sum_assignment``) over the pairs above
    the threshold, which gives the unique matching whenever it exists.

    Examples
    --------
    >>> panoptic_quality([[[1, 1, 1, 0]]], [[[1, 1, 1, 1]]])
    0.75
    """
    return panoptic_counts(pred_instances, gt_instances, iou_threshold=iou_threshold).pq


def panoptic_counts(
    pred_instances: InstancesLike,
    gt_instances: InstancesLike,
    *,
    iou_threshold: float = 0.5,
) -> PanopticCounts:
    """TP, FP, FN and the summed IoU of the matches of one image, as :func:`panoptic_quality`
    makes them.

    Parameters
    ----------
    pred_instances, gt_instances : instances
        As for :func:`pq_dlo`.
    iou_threshold : float, optional
        As for :func:`panoptic_quality`.

    Returns
    -------
    PanopticCounts
        Its :attr:`~PanopticCounts.pq` is :func:`panoptic_quality`; summed over images
        (:func:`pooled_panoptic`) it gives the PQ of the set.

    Raises
    ------
    ValueError
        As :func:`panoptic_quality`.

    Examples
    --------
    >>> panoptic_counts([[[1, 1, 1, 0]], [[0, 0, 0, 1]]], [[[1, 1, 1, 1]]])
    PanopticCounts(tp=1, fp=1, fn=0, iou_sum=0.75)
    """
    _check_threshold(iou_threshold)
    return _panoptic_counts(_pairs_of(pred_instances, gt_instances), iou_threshold)


def pooled_panoptic(scores: Iterable[ImageScores]) -> PanopticCounts:
    """The PQ terms of a set of images: each image's TP, FP, FN and matched IoU, summed.

    Its :attr:`~PanopticCounts.pq` is Kirillov's PQ of the whole set ([PQ]_ computes PQ
    over a data set this way), beside the per-image mean of :func:`mean_scores`, which the
    CVF-DLO tables use.

    Parameters
    ----------
    scores : iterable of ImageScores
        From :func:`score_image`.

    Returns
    -------
    PanopticCounts
        All zero (``pq`` 1.0) for no images.
    """
    total = PanopticCounts()
    for s in scores:
        total = total + s.counts
    return total


def mask_overlap(pred_mask: ArrayLike, gt_mask: ArrayLike) -> MaskOverlap:
    """Intersection and union of a predicted cable mask with the ground-truth mask.

    Parameters
    ----------
    pred_mask, gt_mask : (H, W) array_like
        Nonzero is cable.

    Returns
    -------
    MaskOverlap
        Its :attr:`~MaskOverlap.iou` is the mask IoU of the image; summed over images, the
        pooled IoU of the set.

    Raises
    ------
    ValueError
        If the masks are not 2-D or their shapes differ.

    Examples
    --------
    >>> mask_overlap([[1, 1, 0, 0]], [[0, 1, 1, 0]])
    MaskOverlap(intersection=1, union=3)
    """
    p = _as_mask(pred_mask, "pred_mask")
    t = _as_mask(gt_mask, "gt_mask")
    if p.shape != t.shape:
        raise ValueError(f"pred_mask shape {p.shape} differs from gt_mask shape {t.shape}")
    return MaskOverlap(int(np.count_nonzero(p & t)), int(np.count_nonzero(p | t)))


def foreground(instances: InstancesLike) -> NDArray[np.bool_]:
    """The union of a set of instances: the predicted mask ``p`` of Eq. 12.

    Parameters
    ----------
    instances : instances
        As for :func:`pq_dlo`; a sequence must hold at least one mask, so that the shape
        is known.

    Returns
    -------
    (H, W) ndarray of bool

    Raises
    ------
    ValueError
        If ``instances`` is an empty sequence or malformed.
    """
    data = _normalise(instances, "instances")
    shape = _shape_of(data)
    if shape is None:
        raise ValueError("instances is empty: its shape is unknown")
    return _union(data, shape)


def score_image(
    pred_instances: InstancesLike,
    gt_instances: InstancesLike,
    gt_mask: ArrayLike,
    *,
    pred_mask: ArrayLike | None = None,
    name: str = "",
    tier: str = "",
    iou_threshold: float = 0.5,
) -> ImageScores:
    """DICE, PQ_dlo and PQ of one image, from one computation of the pairwise overlaps.

    Parameters
    ----------
    pred_instances, gt_instances : instances
        As for :func:`pq_dlo`.
    gt_mask : (H, W) array_like
        The ground-truth mask for DICE (Eq. 12). On BWH it is wider than the union of the
        route labels, so it is passed in rather than derived from ``gt_instances``.
    pred_mask : (H, W) array_like, optional
        The predicted foreground for DICE; default the union of ``pred_instances``.
    name, tier : str, optional
        Carried into the result, for :func:`mean_by_tier`.
    iou_threshold : float, optional
        For :func:`panoptic_quality`.

    Returns
    -------
    ImageScores

    Raises
    ------
    ValueError
        If any shape differs from ``gt_mask``'s, or as :func:`panoptic_quality`.
    """
    _check_threshold(iou_threshold)
    gt = _as_mask(gt_mask, "gt_mask")
    pred_data = _normalise(pred_instances, "pred_instances")
    gt_data = _normalise(gt_instances, "gt_instances")
    for what, data in (("pred_instances", pred_data), ("gt_instances", gt_data)):
        shape = _shape_of(data)
        if shape is not None and shape != gt.shape:
            raise ValueError(f"{what} have shape {shape}, gt_mask has shape {gt.shape}")
    pred = _union(pred_data, gt.shape) if pred_mask is None else _as_mask(pred_mask, "pred_mask")
    pairs = _pairwise(pred_data, gt_data)
    counts = _panoptic_counts(pairs, iou_threshold)
    return ImageScores(
        name=name,
        tier=tier,
        dice=dice(pred, gt),
        pq_dlo=_pq_dlo(pairs),
        pq=counts.pq,
        counts=counts,
    )


def mean_scores(scores: Iterable[ImageScores]) -> MeanScores:
    """Mean of per-image scores, the way Table II averages (every image weighs the same).

    Parameters
    ----------
    scores : iterable of ImageScores
        From :func:`score_image`.

    Returns
    -------
    MeanScores

    Raises
    ------
    ValueError
        If ``scores`` is empty.
    """
    items = list(scores)
    if not items:
        raise ValueError("scores is empty: no mean to take")
    return MeanScores(
        count=len(items),
        dice=float(np.mean([s.dice for s in items])),
        pq_dlo=float(np.mean([s.pq_dlo for s in items])),
        pq=float(np.mean([s.pq for s in items])),
    )


def mean_by_tier(scores: Iterable[ImageScores]) -> dict[str, MeanScores]:
    """Means per tier (``b2``…, ``c1``…, ``s1``…), in natural tier order.

    Parameters
    ----------
    scores : iterable of ImageScores
        From :func:`score_image`.

    Returns
    -------
    dict of str to MeanScores
    """
    groups: dict[str, list[ImageScores]] = defaultdict(list)
    for s in scores:
        groups[s.tier].append(s)
    return {tier: mean_scores(groups[tier]) for tier in sorted(groups, key=_natural_key)}


# --------------------------------------------------------------------------- kernels

# A normalised instance set: a list of (H, W) bool masks (may overlap), or an (H, W) integer
# label image (0 = background).
_Instances = list[NDArray[np.bool_]] | NDArray[np.integer]


@dataclass(frozen=True, slots=True)
class _Pairs:
    """Pairwise overlaps of the non-empty instances: ``inter[i, j] = |p_i ∩ t_j|``."""

    inter: NDArray[np.float64]  # (M, N)
    area_pred: NDArray[np.float64]  # (M,)
    area_gt: NDArray[np.float64]  # (N,)

    @property
    def union(self) -> NDArray[np.float64]:
        return self.area_pred[:, None] + self.area_gt[None, :] - self.inter


def _check_threshold(iou_threshold: float) -> None:
    if not 0.5 <= iou_threshold < 1.0:
        raise ValueError(f"iou_threshold must lie in [0.5, 1), got {iou_threshold!r}")


def _pq_dlo(pairs: _Pairs) -> float:
    m, n = pairs.inter.shape
    if n == 0:
        return 1.0 if m == 0 else 0.0
    if m == 0:
        return 0.0
    union = pairs.union  # > 0 everywhere: empty instances were dropped
    score = pairs.inter * pairs.inter / union  # |p ∩ t| · IoU
    best = np.argmax(score, axis=0)  # the first maximum, like the authors' stable sort
    cols = np.arange(n)
    return float(score[best, cols].sum() / union[best, cols].sum())


def _panoptic_counts(pairs: _Pairs, iou_threshold: float) -> PanopticCounts:
    m, n = pairs.inter.shape
    if m == 0 or n == 0:
        return PanopticCounts(tp=0, fp=m, fn=n, iou_sum=0.0)
    iou = pairs.inter / pairs.union
    weight = np.where(iou > iou_threshold, iou, 0.0)
    rows, cols = linear_sum_assignment(weight, maximize=True)
    matched = weight[rows, cols]
    matched = matched[matched > 0.0]
    tp = int(matched.size)
    return PanopticCounts(tp=tp, fp=m - tp, fn=n - tp, iou_sum=float(matched.sum()))


def _pairs_of(pred_instances: InstancesLike, gt_instances: InstancesLike) -> _Pairs:
    return _pairwise(
        _normalise(pred_instances, "pred_instances"), _normalise(gt_instances, "gt_instances")
    )


def _pairwise(pred: _Instances, gt: _Instances) -> _Pairs:
    # Strategy: each instance becomes one row of bit-packed pixels (8 per byte, read as
    # uint64 words); all intersections are popcounts of the AND of every pred row with
    # every gt row, and areas are popcounts of the rows. The cost does not depend on the
    # foreground density, about 1.5 ms for 10 × 10 instances on 896 × 504.
    pred_shape, gt_shape = _shape_of(pred), _shape_of(gt)
    if pred_shape is not None and gt_shape is not None and pred_shape != gt_shape:
        raise ValueError(
            f"pred_instances have shape {pred_shape}, gt_instances have shape {gt_shape}"
        )
    p_bits = _packed(pred)
    t_bits = _packed(gt)
    area_pred = _popcount(p_bits)
    area_gt = _popcount(t_bits)
    p_bits, area_pred = p_bits[area_pred > 0], area_pred[area_pred > 0]  # empty: no instance
    t_bits, area_gt = t_bits[area_gt > 0], area_gt[area_gt > 0]
    m, n = len(p_bits), len(t_bits)
    inter = np.zeros((m, n), dtype=np.float64)
    if m and n:
        step = max(1, _CHUNK_WORDS // (n * t_bits.shape[1]))  # bounds the AND temporary
        for i in range(0, m, step):
            inter[i : i + step] = _popcount(p_bits[i : i + step, None, :] & t_bits[None, :, :])
    return _Pairs(inter, area_pred.astype(np.float64), area_gt.astype(np.float64))


#: uint64 words in one AND temporary of :func:`_pairwise` (32 MiB).
_CHUNK_WORDS = 1 << 22


def _packed(data: _Instances) -> NDArray[np.uint64]:
    """``(count, words)`` uint64: each instance's pixels, bit-packed in row-major order."""
    masks = _masks_of(data)
    if not masks:
        return np.zeros((0, 1), dtype=np.uint64)
    flat = np.stack(masks).reshape(len(masks), -1)
    packed = np.packbits(flat, axis=1)
    pad = (-packed.shape[1]) % 8
    if pad:
        packed = np.pad(packed, ((0, 0), (0, pad)))
    return packed.view(np.uint64)


def _popcount(words: NDArray[np.uint64]) -> NDArray[np.int64]:
    """Set bits, summed over the last axis."""
    if _HAS_BITWISE_COUNT:
        return np.bitwise_count(words).sum(axis=-1, dtype=np.int64)
    return _BYTE_POPCOUNT[words.view(np.uint8)].sum(axis=-1, dtype=np.int64)  # numpy < 2


_HAS_BITWISE_COUNT = hasattr(np, "bitwise_count")
_BYTE_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1)


def _masks_of(data: _Instances) -> list[NDArray[np.bool_]]:
    if isinstance(data, list):
        return data
    # A label image: ids by bincount where the values allow it (O(H·W), unlike a sort).
    flat = data.ravel()
    if flat.size and flat.min() >= 0 and flat.max() < 1 << 16:
        ids = np.flatnonzero(np.bincount(flat))
    else:
        ids = np.unique(flat)
    return [data == v for v in ids if v != 0]


def _union(data: _Instances, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    if not isinstance(data, list):
        return data != 0
    out = np.zeros(shape, dtype=bool)
    for mask in data:
        np.logical_or(out, mask, out=out)
    return out


def _normalise(instances: InstancesLike, what: str) -> _Instances:
    if isinstance(instances, np.ndarray):
        arr = instances
        if arr.ndim == 3:
            return list(arr if arr.dtype == bool else arr != 0)
        if arr.ndim == 2:
            if arr.dtype == bool:
                raise ValueError(
                    f"{what} is a 2-D boolean array, a mask rather than instances "
                    "(pass [mask] for one instance, or an integer label image)"
                )
            if not np.issubdtype(arr.dtype, np.integer):
                raise ValueError(f"{what} as a label image must be integer, got {arr.dtype}")
            return cast("NDArray[np.integer]", arr)
        raise ValueError(f"{what} must have shape (N, H, W) or (H, W), got {arr.shape}")
    out: list[NDArray[np.bool_]] = []
    for k, item in enumerate(instances):
        mask = np.asarray(item)
        if mask.ndim != 2:
            raise ValueError(f"{what}[{k}] must be a 2-D mask, got shape {mask.shape}")
        out.append(mask if mask.dtype == bool else mask != 0)
    if len({m.shape for m in out}) > 1:
        raise ValueError(f"{what} masks differ in shape: {sorted({m.shape for m in out})}")
    return out


def _shape_of(data: _Instances) -> tuple[int, ...] | None:
    if not isinstance(data, list):
        return tuple(data.shape)
    return tuple(data[0].shape) if data else None


def _as_mask(mask: ArrayLike, what: str) -> NDArray[np.bool_]:
    arr = np.asarray(mask)
    if arr.ndim != 2:
        raise ValueError(f"{what} must be a 2-D mask, got shape {arr.shape}")
    return arr if arr.dtype == bool else arr != 0


def _natural_key(text: str) -> tuple[tuple[int, int | str], ...]:
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"(\d+)", text) if part
    )
