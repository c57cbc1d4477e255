"""The public data sets and the scores their papers report: [CVF-DLO]_ §IV-C.

============  =====================================================================================
``datasets``  loaders of BWH, EWD, SBHC and LABD in their published layouts, one sample at a time
``metrics``   DICE (Eq. 12), PQ_dlo (Eq. 13, as the authors' code computes it) and the standard PQ
============  =====================================================================================

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from perception.evaluation.datasets import (
    DATASET_NAMES,
    SOFT_MASK_THRESHOLD,
    Dataset,
    DatasetError,
    LayoutNotFound,
    Sample,
    SizeMismatch,
    load_dataset,
    open_dataset,
    read_soft_mask,
)
from perception.evaluation.metrics import (
    ImageScores,
    InstancesLike,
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

__all__ = [
    "DATASET_NAMES",
    "SOFT_MASK_THRESHOLD",
    "Dataset",
    "DatasetError",
    "ImageScores",
    "InstancesLike",
    "LayoutNotFound",
    "MaskOverlap",
    "MeanScores",
    "PanopticCounts",
    "Sample",
    "SizeMismatch",
    "dice",
    "foreground",
    "load_dataset",
    "mask_overlap",
    "mean_by_tier",
    "mean_scores",
    "open_dataset",
    "panoptic_counts",
    "panoptic_quality",
    "pooled_panoptic",
    "pq_dlo",
    "read_soft_mask",
    "score_image",
]
