"""[CVF-DLO]_ §III-A, shared by the instance and scene pipelines: skeleton paths and End Pairs.

================  =============================================================================
``skeleton``      the mask thinned and cut into paths at its intersections (Eq. 1): paths,
                  intersections with their discs, path ends
``features``      each path end's location, direction and colour (Fig. 2(b), Eq. 2)
``pairing``       the pairing costs (Eqs. 4–8) and the End Pairs of each intersection (Fig. 3)
================  =============================================================================

(``_skeleton_kernels`` holds the numba loops behind ``skeleton``.)

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from perception.dlo.features import DEFAULT_WINDOW, EndFeature, end_features, hsv_point
from perception.dlo.pairing import (
    EndPair,
    Pairing,
    connection_hue_cost,
    cost_matrix,
    greedy_pairs,
    pair_ends,
)
from perception.dlo.skeleton import (
    Intersection,
    Path,
    PathEnd,
    Skeleton,
    classify_pixels,
    merge_distance,
    skeletonize_mask,
)

__all__ = [
    "DEFAULT_WINDOW",
    "EndFeature",
    "EndPair",
    "Intersection",
    "Pairing",
    "Path",
    "PathEnd",
    "Skeleton",
    "classify_pixels",
    "connection_hue_cost",
    "cost_matrix",
    "end_features",
    "greedy_pairs",
    "hsv_point",
    "merge_distance",
    "pair_ends",
    "skeletonize_mask",
]
