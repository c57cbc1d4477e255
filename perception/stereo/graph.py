"""A stereo sample → the observed graph in metres: [Topo23]_ §II-C.

Mask (background subtraction, [Topo23]_ Eq. 2, or a given mask) → skeleton tree (the MST of
[Topo23]_ §II-C, :mod:`perception.stereo.tree`) → 3D points of the tree's pixels from the
disparity map and the calibration → leaves pruned to the design's count, shortest first
([Topo23]_ §II-C) → segment lengths along the tree in 3D →
:class:`schemas.graph.ObservedGraphSpec` (``units="m"``, ``frame="camera"``) for
:func:`graphs.optimal.match`. ``_observed_spec`` is the one place where the stereo pipeline's
results become a schema model.

Why each step is as it is:

* **Disparity along the tree** is a window median, bridged over invalid pixels, never placed
  at infinity (:class:`perception.stereo.depth.TreeDepth`); the whole harness invalid is an
  error.
* **Crossings** (the harness lying across itself) are no nodes: both cables pass through
  (:mod:`perception.stereo.crossings`). The nearer one is on top; the depth of the one below
  is bridged across from both sides, not read off the upper cable. ``crossings`` says where
  they were, and which observed segment lies on which.
* **Lengths** are chords over every 8th point of the path smoothed along the tree
  (disparity at σ = ``smooth_px``, pixel coordinates at σ = 2 px): raw pixel steps
  overestimate a digital curve by up to 8 % (its staircase) and raw depth noise of
  σ = 0.25 px would add ~1 mm of zig-zag per pixel. A leaf segment gets back, at its free
  end, the stretch from where thinning stops (about half a width short) to where the
  mask ends along the cable's direction.
* **How sure each length is**: every segment reports ``length_std``, the standard deviation
  of its length from the error model measured on synthetic samples
  (:mod:`perception.stereo.noise`), wider for a segment that leaves the frame, one that ends
  at a junction merged from several branch points, one cut open at a skeleton loop, and one
  that passes a crossing.
* The estimate of [Topo23]_ §III — farthest point sampling of 10 points per segment, chords
  between them — is kept beside it (``features.length_fps_m``) for comparison: it cuts
  corners of bent segments, so it underestimates ([Topo23]_ Fig. 7 shows the spread).

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from perception.image.clean import clean_mask_fast
from perception.image.io import InvalidImage, binarize
from perception.image.masks import background_mask, require_foreground
from perception.stereo.crossings import JunctionReadings, meeting_point
from perception.stereo.depth import TreeDepth, backproject, lifted_crossing
from perception.stereo.housings import find_housing
from perception.stereo.noise import LENGTH_NOISE, LengthNoise, SegmentEnds, segment_ends
from perception.stereo.sample import StereoSample
from perception.stereo.shadows import TablePlane, table_plane, table_shadows
from perception.stereo.tree import (
    SkeletonTree,
    TreeOptions,
    TreeSegment,
    drop_leaf,
    fit_leaves,
    mask_distance,
    merge_to_branches,
    polyline_length,
    skeleton_tree,
)
from schemas.errors import LoomError
from schemas.graph import ObservedGraphSpec

__all__ = [
    "InvalidDisparity",
    "SeenCrossing",
    "StereoGraph",
    "StereoOptions",
    "farthest_point_length",
    "sample_mask",
    "stereo_graph",
]


class InvalidDisparity(LoomError):
    """No usable depth where the harness is."""

    status = 422
    title = "Invalid disparity"


@dataclass(frozen=True, slots=True)
class StereoOptions:
    """Parameters of the stereo graph; few, and the same for every sample.

    Attributes
    ----------
    tree : TreeOptions
        Skeleton tree (gap bridging, junction merge, spur removal), in cable widths.
    min_leaf_m : float
        Leaf segments shorter than this (3D) are dropped (clips and connectors make such
        leaves; real harness leaves are longer).
    smooth_px : float
        σ (px along the tree) of the disparity smoothing.
    background_threshold : float
        ΔE*ab of the background subtraction (:func:`perception.image.masks.background_mask`).
    length_noise : LengthNoise
        The error model behind each segment's ``length_std`` (:mod:`perception.stereo.noise`).
    """

    tree: TreeOptions = field(default_factory=TreeOptions)
    min_leaf_m: float = 0.025
    smooth_px: float = 4.0
    background_threshold: float = 25.0
    length_noise: LengthNoise = LENGTH_NOISE


@dataclass(frozen=True, slots=True)
class SeenCrossing:
    """Where the harness lies across itself, and which observed segment lies on which.

    Attributes
    ----------
    pixel : (int, int)
        Where the cables' lines meet, ``(row, col)``.
    upper : str or None
        The observed segment on top (the nearer); ``None`` where no depth could tell, or its
        cable was pruned.
    lower : tuple of str
        The observed segments below it (one for an X).
    """

    pixel: tuple[int, int]
    upper: str | None
    lower: tuple[str, ...]


@dataclass(frozen=True)
class StereoGraph:
    """What :func:`stereo_graph` saw: the graph for the matcher and how it was made.

    Attributes
    ----------
    spec : ObservedGraphSpec
        The observed graph (metres, camera frame); segment ``o{i}`` is ``tree.segments[i]``.
    tree : SkeletonTree
        The skeleton tree after pruning.
    mask : (H, W) ndarray of bool
        The harness mask it was made from.
    polylines_m : dict of str to (N, 3) ndarray of float64
        Segment id → its smoothed 3D points.
    pixels : dict of str to (N, 2) ndarray of intp
        Segment id → its skeleton pixels ``(row, col)``.
    warnings : tuple of str
        What a person should know (ignored clutter, fewer leaves than the design's).
    timings_ms : dict of str to float
        ``mask``, ``skeleton``, ``graph``.
    crossings : tuple of SeenCrossing
        The crossings resolved in the skeleton (``tree.crossings``), with the segments through
        each.
    table : TablePlane
        The table plane the shadows and crossings were judged on (``None`` where none was
        fitted): with ``mask``, what a rerun needs to see the sample alike.
    ends : tuple of SegmentEnds
        What each segment's ends are, in ``spec.segments`` order: what its ``length_std``
        was made of (:mod:`perception.stereo.noise`).
    """

    spec: ObservedGraphSpec
    tree: SkeletonTree
    mask: NDArray[np.bool_]
    polylines_m: dict[str, NDArray[np.float64]]
    pixels: dict[str, NDArray[np.intp]]
    warnings: tuple[str, ...]
    timings_ms: dict[str, float]
    crossings: tuple[SeenCrossing, ...] = ()
    table: TablePlane = None
    ends: tuple[SegmentEnds, ...] = ()


def sample_mask(sample: StereoSample, *, threshold: float = 25.0) -> NDArray[np.bool_]:
    """The sample's harness mask: its given ``mask``, else background subtraction.

    Parameters
    ----------
    sample : StereoSample
    threshold : float
        ΔE*ab of the background subtraction ([Topo23]_ Eq. 2's ``t_B``).

    Returns
    -------
    (H, W) ndarray of bool
        True on the harness, cleaned.

    Raises
    ------
    InvalidImage
        The sample has neither a mask nor a background.
    """
    return _mask_and_table(sample, threshold)[0]


def _mask_and_table(sample: StereoSample, threshold: float) -> tuple[NDArray[np.bool_], TablePlane]:
    """:func:`sample_mask`, and the table plane its shadows were judged on (``None`` where
    none was fitted: a given mask, or too little table seen)."""
    if sample.mask is not None:
        return clean_mask_fast(binarize(sample.mask, field="mask")), None
    if sample.background is None:
        raise InvalidImage(
            "the sample has neither a mask nor a background image to subtract",
            field="background",
        )
    # cleaned once, after the shadows are out, by capped flood fills (clean_mask's pixels, 2
    # ms against 5 on movo): holes and specks are judged on what is left of the cable. No
    # opening: a thin, faint wire (2 px across, its tip 1 px after the blur) is as thin as the
    # noise lines the opening is for, and it took the wire's last centimetres with them (movo,
    # seed 1017: Segment_22 14 mm short); what noise is left are specks, which the clean-up
    # drops.
    raw = background_mask(
        sample.image,
        sample.background,
        threshold=threshold,
        open_radius=0,
        max_hole_area=0,
        min_area=0,
        allow_empty=True,
    )
    table = table_plane(raw, sample.disparity)
    shadow = table_shadows(raw, sample.image, sample.background, sample.disparity, table=table)
    fg = require_foreground(clean_mask_fast(raw & ~shadow), allow_empty=False, field="image")
    return fg, table


def stereo_graph(
    sample: StereoSample,
    *,
    expected_leaves: int | None = None,
    options: StereoOptions | None = None,
    mask: NDArray[np.bool_] | None = None,
    min_leaf_m: float | None = None,
    expected_branches: int | None = None,
    table: TablePlane = None,
    readings: JunctionReadings | None = None,
) -> StereoGraph:
    """The observed 3D graph of a stereo sample (see the module notes).

    Parameters
    ----------
    sample : StereoSample
        Image, disparity, calibration, and a mask or a background.
    expected_leaves : int, optional
        The design's leaf count: the shortest leaf segments are pruned down to it. Fewer
        leaves seen than expected is reported in ``warnings`` (the matcher then treats
        the view as partial).
    expected_branches : int, optional
        The design's branch-node count: surplus branch nodes (a node where many cables meet,
        split by thinning) are merged along their shortest segments, up to ``min_leaf_m``
        long (:func:`perception.stereo.tree.merge_to_branches`).
    min_leaf_m : float, optional
        Leaf segments shorter than this (3D), not at the image border, are dropped first;
        default ``options.min_leaf_m``. With a design, :func:`perception.stereo.match.match_sample`
        bounds it by half the design's shortest leaf segment.
    options : StereoOptions, optional
        The defaults when omitted.
    mask : (H, W) ndarray of bool, optional
        A mask computed elsewhere (overrides the sample's mask source).
    table : TablePlane, optional
        With ``mask``: the table plane fitted with it (:attr:`StereoGraph.table` of an earlier
        run); ``None`` fits it to ``mask``.
    readings : JunctionReadings, optional
        Junctions on the skeleton's cycles to leave as nodes or to resolve first
        (:func:`perception.stereo.crossings.resolve_crossings`).

    Returns
    -------
    StereoGraph
        ``spec`` (the graph for the matcher, metres, camera frame), the pruned tree, the mask,
        each segment's 3D polyline and pixels, warnings and timings.

    Raises
    ------
    InvalidDisparity
        No valid disparity anywhere on the harness.
    NoSkeleton, EmptyMask
        Nothing harness-like in the mask.

    Examples
    --------
    A synthetic sample of the harness of [Topo23]_ Fig. 2 (9 segments, 6 leaves):

    >>> from graphs.examples import paper_harness
    >>> from perception.synthetic import synthesize
    >>> graph = stereo_graph(synthesize(paper_harness(), seed=1000), expected_leaves=6)
    >>> len(graph.spec.segments), len(graph.tree.leaves), len(graph.tree.branch_nodes)
    (9, 6, 4)
    >>> graph.spec.units, graph.spec.frame
    ('m', 'camera')
    """
    opts = options or StereoOptions()
    clock = time.perf_counter()
    timings: dict[str, float] = {}
    if mask is None:
        fg, table = _mask_and_table(sample, opts.background_threshold)
    else:
        fg = mask
    timings["mask"] = _lap(clock)
    disparity = sample.disparity
    calib = sample.calibration
    if disparity.shape != fg.shape:
        raise InvalidDisparity(
            f"disparity is {disparity.shape[0]}×{disparity.shape[1]} but the image is "
            f"{fg.shape[0]}×{fg.shape[1]}",
            field="disparity",
        )
    valid_fg = fg & np.isfinite(disparity) & (disparity > 0)
    if not valid_fg.any():
        raise InvalidDisparity(
            "no pixel of the harness has a valid disparity (all 0 or NaN)", field="disparity"
        )
    clock = time.perf_counter()
    dist = mask_distance(fg)
    if table is None:  # a given mask: the plane is fitted here (crossings are judged above it)
        table = table_plane(fg, disparity)
    tree = skeleton_tree(
        fg,
        options=opts.tree,
        confirm_crossing=lifted_crossing(
            disparity, fg, calib.fx, table=None if table is None else table[0]
        ),
        dist=dist,
        readings=readings,
    )
    timings["skeleton"] = _lap(clock)
    clock = time.perf_counter()
    depth = TreeDepth(tree, fg, disparity, calib, smooth_px=opts.smooth_px, dist=dist)
    warnings: list[str] = []
    if tree.dropped_pieces:
        warnings.append(
            f"{tree.dropped_pieces} piece(s) of the mask apart from the harness were ignored"
        )
    # clips and connectors make short leaves: drop them first, whatever the count, so a
    # view with design leaves out of frame does not keep them in their place
    tree = _prune_short_leaves(tree, depth, opts.min_leaf_m if min_leaf_m is None else min_leaf_m)
    if expected_leaves is not None:
        tree, warning = fit_leaves(tree, expected_leaves, length_of=depth.length)
        warnings.extend([warning] if warning else [])
    if expected_branches is not None and len(tree.branch_nodes) > expected_branches:
        cap = opts.min_leaf_m if min_leaf_m is None else min_leaf_m
        tree = merge_to_branches(tree, expected_branches, cap=cap, length_of=depth.length)
    timings["graph"] = _lap(clock)
    spec, polylines, pixels, ends = _observed_spec(tree, depth, fg, opts.length_noise)
    return StereoGraph(
        spec=spec,
        tree=tree,
        mask=fg,
        polylines_m=polylines,
        pixels=pixels,
        warnings=tuple(warnings),
        timings_ms=timings,
        crossings=_seen_crossings(tree, depth.upper, pixels),
        table=table,
        ends=tuple(ends),
    )


def farthest_point_length(points: NDArray[np.float64], *, samples: int = 10) -> float:
    """The length estimate of [Topo23]_ §III: ``samples`` farthest points, chords in path order.

    Parameters
    ----------
    points : (N, 3) ndarray of float64
        An ordered polyline (metres).
    samples : int
        Points kept: the two ends, then each the farthest from those kept so far.

    Returns
    -------
    float
        The summed chords between the kept points, in path order.

    Examples
    --------
    >>> farthest_point_length(np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]]))
    2.0
    """
    n = len(points)
    if n < 2:
        return 0.0
    chosen = [0, n - 1]

    def squared(i: int) -> NDArray[np.float64]:  # the farthest by squared distance: no roots
        d = points - points[i]
        return np.einsum("ij,ij->i", d, d)

    dist = np.minimum(squared(0), squared(n - 1))
    while len(chosen) < min(samples, n):
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, squared(i))
    ordered = points[np.sort(chosen)]
    return float(np.linalg.norm(np.diff(ordered, axis=0), axis=1).sum())


# ---------------------------------------------------------------------------------------------


def _lap(start: float) -> float:
    """Milliseconds since ``start`` (a ``perf_counter``), to 0.01 ms."""
    return round((time.perf_counter() - start) * 1000.0, 2)


def _prune_short_leaves(tree: SkeletonTree, depth: TreeDepth, min_leaf_m: float) -> SkeletonTree:
    """Drop leaf segments shorter than ``min_leaf_m``, shortest first, one at a time (a
    node left with two segments joins them, which may make a new, longer leaf segment).
    Segments at the image border are kept: their length is only a lower bound."""
    while len(tree.leaves) > 2:
        deg = tree.degree()
        short = [
            (depth.length(s.pixels), i)
            for i, s in enumerate(tree.segments)
            if (deg[s.a] == 1) != (deg[s.b] == 1) and not s.truncated
        ]
        short = [x for x in short if x[0] < min_leaf_m]
        if not short:
            break
        tree = drop_leaf(tree, min(short)[1])
    return tree


def _seen_crossings(
    tree: SkeletonTree, upper: tuple[int | None, ...], pixels: dict[str, NDArray[np.intp]]
) -> tuple[SeenCrossing, ...]:
    """Each crossing of ``tree`` with the observed segments through it: a pass belongs to the
    segment that runs through its pixel a quarter of the way across (the middle one may be
    shared with the other pass)."""
    if not tree.crossings:
        return ()
    where: dict[tuple[int, int], str] = {}
    for sid, rc in pixels.items():
        for r, c in rc.tolist():
            where[(r, c)] = sid
    out = []
    for crossing, top in zip(tree.crossings, upper, strict=True):
        owners = []
        for way in crossing.passes:
            r, c = way.pixels[len(way.pixels) // 4]
            owners.append(where.get((int(r), int(c))))
        for tip in crossing.tips:  # a cable ending on top: the pixel where it was cut
            owners.append(where.get((int(tip[0][0]), int(tip[0][1]))))
        up = owners[top] if top is not None else None
        below = tuple(o for k, o in enumerate(owners) if k != top and o is not None)
        out.append(SeenCrossing(crossing.centre, up, below))
    return tuple(out)


def _observed_spec(
    tree: SkeletonTree, depth: TreeDepth, fg: NDArray[np.bool_], noise: LengthNoise
) -> tuple[
    ObservedGraphSpec,
    dict[str, NDArray[np.float64]],
    dict[str, NDArray[np.intp]],
    list[SegmentEnds],
]:
    """The tree as the matcher's observed graph, with each segment's 3D polyline, pixels and ends.

    Lengths run along the smoothed 3D path, plus a leaf's tip beyond where thinning stops and a
    branch end's run to the junction centre; node positions are at the junction centres; each
    length's standard deviation is ``noise``'s for the segment's length and ends (an end at
    a branch node whose centre is not found counts as unlocated).
    Segments are ``o0…`` and nodes ``on0…``: never a design's ``s…`` / ``n…``, so a match
    report or an overlay cannot mistake an observed id for a designed one.
    """
    deg = tree.degree()
    centres = _junction_centres(tree, depth.dist)
    ends = segment_ends(tree, located=centres.keys())
    crossed = {(int(r), int(c)) for x in tree.crossings for way in x.passes for r, c in way.pixels}
    node_xyz: dict[int, list[float]] = {}
    segments = []
    polylines: dict[str, NDArray[np.float64]] = {}
    pixels: dict[str, NDArray[np.intp]] = {}
    for i, seg in enumerate(tree.segments):
        sid = f"o{i}"
        pts = depth.points(seg.pixels)
        housed, line, housing_m = _housed(seg, deg, depth, fg, tree.width_px, crossed)
        if housed is None:
            length = polyline_length(pts)
            fps = farthest_point_length(pts)
        else:
            length = polyline_length(line)
            fps = farthest_point_length(line)
        for node, end in ((seg.a, 0), (seg.b, -1)):
            away = seg.pixels if end == 0 else seg.pixels[::-1]  # from this node outwards
            z = float(pts[end][2])
            if node == housed:  # measured to the housing's face already, on the cable's line
                if node not in node_xyz:
                    node_xyz[node] = [round(float(v), 5) for v in line[end]]
                continue
            if deg[node] == 1 and len(pts) > 1:  # thinning stops short of the tip
                r = depth.tip_m(away[::-1], z)
                length += r
                fps += r
            elif node in centres:
                fix = _to_centre(away, centres[node]) * z / depth.calib.fx
                length += fix
                fps += fix
            if node not in node_xyz:
                at = centres[node][0] if node in centres else away[0].astype(np.float64)
                xyz = backproject([at[0]], [at[1]], [depth.node_disparity(away[0])], depth.calib)
                node_xyz[node] = [round(float(v), 5) for v in xyz[0]]
        width_m = _width_m(seg, depth, pts)
        features: dict[str, object] = {"length_fps_m": round(fps, 5), "pixels": len(seg.pixels)}
        if housed is not None:
            pts = line
            features["housing_m"] = round(housing_m, 5)
        polylines[sid] = pts
        pixels[sid] = seg.pixels
        segments.append(
            {
                "id": sid,
                "from": f"on{seg.a}",
                "to": f"on{seg.b}",
                "length": round(length, 5),
                "length_std": round(noise.std(length, ends[i]), 5),
                "diameter": width_m,
                "truncated": seg.truncated,
                "features": features,
            }
        )
    nodes = [{"id": f"on{k}", "position": node_xyz[k]} for k in sorted(node_xyz)]
    spec = ObservedGraphSpec.model_validate(
        {"units": "m", "frame": "camera", "nodes": nodes, "segments": segments}
    )
    # the polylines are attached after validation (finite by construction): checking some
    # 2,000 points one by one took a tenth of movo's perception time
    drawn = [s.model_copy(update={"polyline": _polyline(polylines[s.id])}) for s in spec.segments]
    return spec.model_copy(update={"segments": drawn}), polylines, pixels, ends


def _polyline(pts: NDArray[np.float64]) -> list[list[float]]:
    """At most about 64 of a path's 3D points, rounded to 10 µm, as the wire document's."""
    step = max(1, len(pts) // 64)
    rounded: list[list[float]] = np.round(pts[::step], 5).tolist()
    return rounded


def _housed(
    seg: TreeSegment,
    deg: dict[int, int],
    depth: TreeDepth,
    fg: NDArray[np.bool_],
    width_px: float,
    crossings: set[tuple[int, int]],
) -> tuple[int | None, NDArray[np.float64], float]:
    """A leaf segment that ends in a connector housing, measured along its cable.

    Returns the leaf node whose end is a housing (:func:`perception.stereo.housings.find_housing`;
    ``None`` where neither end is, and for a segment at the image border, whose end is no
    cable end), the segment's 3D points in ``seg.pixels`` order with the housing's stretch on
    the cable's line and depth (:meth:`TreeDepth.points_on_cable`), and that stretch's length
    (m). Of a segment with two free ends (a harness of one cable) the first housing found is
    taken. A wide end that holds a pixel of a resolved crossing (``crossings``) is the other
    cable across it, and one at the table's level (:meth:`TreeDepth.raised_like_a_housing`) a
    shadow or a stain beside the tip; neither is a housing.
    """
    none = np.zeros((0, 3))
    if seg.truncated:
        return None, none, 0.0
    for node, path in ((seg.b, seg.pixels), (seg.a, seg.pixels[::-1])):
        if deg[node] != 1:
            continue
        housing = find_housing(path, fg, width_px)
        if housing is None or _crosses(path[housing.start :], crossings):
            continue
        if not depth.raised_like_a_housing(path, housing.start, housing.cable_px, fg):
            continue  # a shadow or stain at the table's level, not a block on it
        line = depth.points_on_cable(path, housing.start, housing.end, housing.cable_px)
        stretch = polyline_length(line[housing.start :], step=1)
        return node, (line if node == seg.b else line[::-1]), stretch
    return None, none, 0.0


def _crosses(path: NDArray[np.intp], crossings: set[tuple[int, int]]) -> bool:
    """Whether a pixel path runs over any of the pixels in ``crossings``."""
    return bool(crossings) and any((int(r), int(c)) in crossings for r, c in path)


def _junction_centres(
    tree: SkeletonTree, dist: NDArray[np.float32]
) -> dict[int, tuple[NDArray[np.float64], float]]:
    """Branch node → (where its cables' centrelines meet (row, col), the junction radius).

    Thinning puts a branch point somewhere in the blob where cables meet, several pixels
    from where their centrelines cross when many cables meet; each segment's length would
    be off by that, with opposite signs on opposite sides. The centre is the point nearest,
    in least squares, to the lines of the incident segments fitted just outside the blob
    (radius ``R`` = the blob's inscribed radius, at least a cable width). It is used only
    where the fit is well posed and lands within ``R`` of the branch point.
    """
    centres: dict[int, tuple[NDArray[np.float64], float]] = {}
    ends: dict[int, list[NDArray[np.intp]]] = {}
    for seg in tree.segments:
        ends.setdefault(seg.a, []).append(seg.pixels)
        ends.setdefault(seg.b, []).append(seg.pixels[::-1])
    for node, paths in ends.items():
        if len(paths) < 3:
            continue
        origin = np.asarray(tree.nodes[node], dtype=np.float64)
        radius = max(float(dist[tree.nodes[node]]), tree.width_px)
        runs = []
        for path in paths:
            d = np.linalg.norm(path - origin, axis=1)
            far = path[(d >= radius) & (d <= radius + 2 * tree.width_px)]
            if len(far) >= 3:
                runs.append(far)
        centre = meeting_point(runs)
        if centre is not None and np.linalg.norm(centre - origin) <= radius:
            centres[node] = (centre, radius)
    return centres


def _to_centre(away: NDArray[np.intp], centre: tuple[NDArray[np.float64], float]) -> float:
    """Length change (px) of a segment whose end moves from the branch point to the centre:
    the straight run from the centre to the path's first pixel outside the junction, minus
    the path's own run from the branch point to it."""
    point, radius = centre
    d = np.linalg.norm(away - point, axis=1)
    outside = np.flatnonzero(d >= radius)
    if outside.size == 0:
        return 0.0
    k = int(outside[0])
    run = float(np.linalg.norm(np.diff(away[: k + 1].astype(np.float64), axis=0), axis=1).sum())
    return float(d[k]) - run


def _width_m(seg: TreeSegment, depth: TreeDepth, pts: NDArray[np.float64]) -> float | None:
    """Median cable width (m) along the segment's middle (ends touch nodes and tips)."""
    n = len(seg.pixels)
    inner = slice(n // 4, max(n // 4 + 1, 3 * n // 4))
    rc = seg.pixels[inner]
    z = pts[inner, 2]
    if not len(rc):
        return None
    w = 2.0 * depth.dist[rc[:, 0], rc[:, 1]] * z / depth.calib.fx
    value = float(np.median(w))
    return round(value, 5) if value > 0 else None
