"""A stereo sample → the observed 3-D skeleton graph, matched to a design ([Topo23]_ §II-C).

==================  ============================================================================
``sample``          the sample contract: a folder or a multipart upload → a checked
                    :class:`StereoSample` (image, disparity, calibration, background or mask, the
                    truth of synthetic samples), and back
``disparity_file``  the disparity file: a float32 TIFF or a 16-bit PNG, decoded and encoded;
                    the pixel-limit check every image part shares
``problems``        the errors of the sample contract (``InvalidSample``, ``InvalidCalibration``)
``depth``           disparity → depth → 3-D points of a rectified pinhole camera (invalid = NaN);
                    along a skeleton tree, window medians bridged over invalid pixels
``tree``            mask → the MST skeleton tree: thinning [Zha84]_, the minimum spanning tree over
                    the skeleton pixels, junctions merged, spurs dropped, leaves pruned to the
                    design's
``pathtree``        the mutable tree of pixel paths those merges and prunings edit
``graph``           the tree lifted to 3-D, its segments measured along the cable, and the observed
                    graph for the matcher (the one place the stereo pipeline makes a schema model:
                    :class:`schemas.graph.ObservedGraphSpec`)
``noise``           the error model of an observed length (measured on synthetic samples): each
                    segment's ``length_std``, wider at the border, merged junctions and loop cuts
``match``           the whole chain: the stereo graph matched to a design ([Topo23]_ Algorithms 1–2,
                    by :func:`graphs.optimal.match`), judged against a synthetic sample's truth
``overlay``         pictures of an observed graph or a match over the image
==================  ============================================================================

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
"""

from perception.stereo.depth import backproject, clean_disparity, disparity_to_depth
from perception.stereo.graph import (
    InvalidDisparity,
    StereoGraph,
    StereoOptions,
    farthest_point_length,
    sample_mask,
    stereo_graph,
)
from perception.stereo.match import (
    EXCHANGE_TOLERANCE_M,
    StereoMatch,
    Verdict,
    branch_count,
    graph_overlay,
    judge,
    leaf_count,
    match_overlay,
    match_sample,
    match_title,
    min_leaf_length,
    true_segments,
)
from perception.stereo.noise import LENGTH_NOISE, LengthNoise, SegmentEnds, segment_ends
from perception.stereo.overlay import colour_of, draw_graph, palette
from perception.stereo.sample import (
    FILE_NAMES,
    PARTS,
    InvalidCalibration,
    InvalidSample,
    StereoSample,
    decode_disparity,
    encode_disparity,
    read_sample,
    read_sample_files,
    stereo_calibration,
    write_sample,
)
from perception.stereo.tree import (
    NoSkeleton,
    SkeletonTree,
    TreeOptions,
    TreeSegment,
    drop_leaf,
    fit_leaves,
    merge_to_branches,
    pixel_length,
    polyline_length,
    prune_to_leaves,
    skeleton_tree,
)

__all__ = [
    "EXCHANGE_TOLERANCE_M",
    "FILE_NAMES",
    "LENGTH_NOISE",
    "PARTS",
    "InvalidCalibration",
    "InvalidDisparity",
    "InvalidSample",
    "LengthNoise",
    "NoSkeleton",
    "SegmentEnds",
    "SkeletonTree",
    "StereoGraph",
    "StereoMatch",
    "StereoOptions",
    "StereoSample",
    "TreeOptions",
    "TreeSegment",
    "Verdict",
    "backproject",
    "branch_count",
    "clean_disparity",
    "colour_of",
    "decode_disparity",
    "disparity_to_depth",
    "draw_graph",
    "drop_leaf",
    "encode_disparity",
    "farthest_point_length",
    "fit_leaves",
    "graph_overlay",
    "judge",
    "leaf_count",
    "match_overlay",
    "match_sample",
    "match_title",
    "merge_to_branches",
    "min_leaf_length",
    "palette",
    "pixel_length",
    "polyline_length",
    "prune_to_leaves",
    "read_sample",
    "read_sample_files",
    "sample_mask",
    "segment_ends",
    "skeleton_tree",
    "stereo_calibration",
    "stereo_graph",
    "true_segments",
    "write_sample",
]
