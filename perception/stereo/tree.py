"""Mask → the skeleton *tree* of a harness: the MST graph of [Topo23]_ §II-C.

[Topo23]_ §II-C thins the mask ([Zha84]_) and joins the skeleton pixels by a minimum spanning
tree: leaves are pixels with one tree edge, branch nodes pixels with three or more (the
undirected graph of [Topo23]_ §II-B), and the segments are the tree paths between them. The
MST is what makes the result a tree even where the mask is not: a pinhole that thinning turns
into a small loop is cut open, and a skeleton broken by a thin crack or an occluding strip is
bridged ([Topo23]_: "helps to connect the occluded image parts").

Here the MST is built from a sparse neighbour graph, never from all pairs: skeleton
pixels are joined to their 8-neighbours, and the free ends of each piece to the nearest
pixels of *other* pieces within ``gap`` cable widths. Where the spanning forest still has
several trees, the one with most pixels is the harness (the rest is clutter, counted).

Then three steps make the tree look like the harness rather than its thinning:

1. branch nodes joined by a segment shorter than ``junction_merge`` cable widths merge
   into one node of the true degree (thinning splits a node of degree 4–7 into several
   degree-3 nodes close together);
2. leaf segments shorter than ``spur`` cable widths are dropped (thinning grows stubs
   towards bumps of the outline), and so are nodes left with two segments;
3. optionally, the shortest leaf segments go until the leaf count is the design's
   (:func:`prune_to_leaves`, as [Topo23]_ §II-C prunes): attachments, clips and connectors
   make short extra leaves.

**Crossings.** A harness is a tree, so every cycle of its skeleton is an artefact of the view:
most often a harness lying across itself, whose X the MST would cut somewhere, leaving two
false leaves and one or two false branch points. Before the steps above, each junction on a
cycle whose ends pair into cables passing straight through is rewired so that both cables
pass it (:mod:`perception.stereo.crossings`); only what is left of the cycles (pinholes, small
rings, junctions whose ends do not pair) is cut open, as the MST would, with its cut ends
flagged as loose ends. A loop shorter than ``crossing_loop`` widths around is no crossing
(thinning's rings around pinholes): the MST's cut is kept as it is.

Everything is in pixels, ``(row, col)``; :mod:`perception.stereo.graph` lifts it to 3D.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, triu
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree
from scipy.spatial import cKDTree

from perception.dlo.crossing import CROSSING_RATIO, CROSSING_REACH, CROSSING_TURN
from perception.image.thinning import thin
from perception.stereo.crossings import Confirm, Crossing, JunctionReadings, resolve_crossings
from perception.stereo.partings import part_shallow_junctions
from perception.stereo.pathtree import LengthOf, PathTree
from schemas.errors import LoomError

__all__ = [
    "Crossing",
    "NoSkeleton",
    "SkeletonTree",
    "TreeOptions",
    "TreeSegment",
    "drop_leaf",
    "fit_leaves",
    "mask_distance",
    "merge_to_branches",
    "pixel_length",
    "polyline_length",
    "prune_to_leaves",
    "skeleton_tree",
]


class NoSkeleton(LoomError):
    """The mask thins to nothing a tree can be made of (empty, or a single dot)."""

    status = 422
    title = "No harness in the mask"


@dataclass(frozen=True, slots=True)
class TreeOptions:
    """How the skeleton tree is built; distances in cable widths (the median width).

    Attributes
    ----------
    gap : float
        Free skeleton ends are bridged to other pieces this close (cracks, occlusions).
    junction_merge : float
        Branch nodes closer than this along the tree are one node; in cable widths or, where
        it is wider, in widths of the junction itself (twice its distance to the background).
    spur : float
        Leaf segments shorter than this are thinning artefacts.
    border_px : int
        A segment with a pixel this close to the image border (plus half a cable width:
        thinning stops that short of it) is ``truncated``.
    crossings : bool
        Resolve junctions on skeleton cycles into cables passing through (module notes);
        ``False`` cuts every loop with the MST, as [Topo23]_ does.
    crossing_turn, crossing_ratio : float
        The crossing test (:func:`perception.dlo.crossing.straight_through`): the
        sharpest turn in degrees and the largest width ratio of a cable through a crossing;
        the instance pipeline's settings (``perception/dlo/crossing.py``).
    crossing_reach : float
        Two branch points joined by a path up to this many widths long are judged as one
        junction (a crossing at angle θ splits into two about width / tan(θ / 2) apart).
    crossing_loop : float
        Skeleton loops shorter than this many widths around are no crossing (rings around
        pinholes, staircases of the thinning): the MST cuts them.
    shallow_partings : bool
        Slide branch nodes back to where branches that part at a shallow angle meet, and
        merge the two halves of a node split so (:mod:`perception.stereo.partings`).
    """

    gap: float = 3.0
    junction_merge: float = 1.5
    spur: float = 0.75
    border_px: int = 2
    crossings: bool = True
    crossing_turn: float = CROSSING_TURN
    crossing_ratio: float = CROSSING_RATIO
    crossing_reach: float = CROSSING_REACH
    crossing_loop: float = 4.0
    shallow_partings: bool = True


@dataclass(frozen=True, slots=True)
class TreeSegment:
    """A tree path between two nodes, ``pixels`` ordered from node ``a`` to node ``b``."""

    a: int
    b: int
    pixels: NDArray[np.intp]
    truncated: bool = False


@dataclass(frozen=True)
class SkeletonTree:
    """The harness as a tree of pixel paths.

    Attributes
    ----------
    shape : (int, int)
        Image height and width.
    nodes : dict of int to (int, int)
        Node id → pixel ``(row, col)``.
    segments : tuple of TreeSegment
        The paths between the nodes.
    width_px : float
        Median cable width along the skeleton (2 × the distance to the background).
    skeleton_pixels : int
        Pixels of the thinned mask (all pieces, before pruning).
    tree_pixels : int
        Pixels of the harness's spanning tree (its piece, before pruning).
    dropped_pieces : int
        Spanning trees other than the harness's (clutter, specks).
    border_px : int
        A segment with a pixel this close to the image border is ``truncated``.
    cut_pixels : frozenset of (int, int)
        Leaves made by opening a loop of the skeleton (where cables overlap in the image,
        the skeleton has cycles; a tree must cut each that is no resolved crossing
        somewhere). They are not cable ends: :attr:`loose_ends` lists them.
    merged_pixels : frozenset of (int, int)
        Where branch points were contracted into one node (a junction of the true degree,
        :func:`merge_to_branches`); :attr:`merged_nodes` lists the nodes still there.
    crossings : tuple of Crossing
        Junctions of the skeleton resolved into cables passing through them (a harness lying
        across itself): no node; each cable's stretch across it is in ``passes``.
    junctions : tuple of (int, int)
        The centre of every junction on a cycle that passed the mask's test, resolved or not
        (:func:`perception.stereo.crossings.resolve_crossings`): the readings a rerun can
        change.
    """

    shape: tuple[int, int]
    nodes: dict[int, tuple[int, int]]
    segments: tuple[TreeSegment, ...]
    width_px: float
    skeleton_pixels: int
    tree_pixels: int = 0
    dropped_pieces: int = 0
    border_px: int = 2
    cut_pixels: frozenset[tuple[int, int]] = frozenset()
    merged_pixels: frozenset[tuple[int, int]] = frozenset()
    crossings: tuple[Crossing, ...] = ()
    junctions: tuple[tuple[int, int], ...] = ()

    def degree(self) -> dict[int, int]:
        """The degree of every node.

        Returns
        -------
        dict of int to int
            Node id → number of segments at it.
        """
        deg = dict.fromkeys(self.nodes, 0)
        for s in self.segments:
            deg[s.a] += 1
            deg[s.b] += 1
        return deg

    @property
    def leaves(self) -> list[int]:
        """The nodes with one segment.

        Returns
        -------
        list of int
            Node ids.
        """
        return [n for n, d in self.degree().items() if d == 1]

    @property
    def loose_ends(self) -> list[int]:
        """Leaves that are cuts of a skeleton loop, not ends of a cable.

        Returns
        -------
        list of int
            Node ids.
        """
        return [n for n in self.leaves if self.nodes[n] in self.cut_pixels]

    @property
    def merged_nodes(self) -> list[int]:
        """Branch nodes made by contracting several branch points into one.

        Returns
        -------
        list of int
            Node ids.
        """
        return [
            n for n, d in self.degree().items() if d >= 3 and self.nodes[n] in self.merged_pixels
        ]

    @property
    def branch_nodes(self) -> list[int]:
        """The nodes with three segments or more.

        Returns
        -------
        list of int
            Node ids.
        """
        return [n for n, d in self.degree().items() if d >= 3]

    def covered_pixels(self) -> int:
        """The skeleton pixels the tree's segments run through.

        Returns
        -------
        int
            Distinct pixels (a node shared by segments counts once).
        """
        if not self.segments:
            return 0
        rc = np.concatenate([s.pixels for s in self.segments])
        return int(np.unique(rc[:, 0] * self.shape[1] + rc[:, 1]).size)


def pixel_length(pixels: NDArray[np.intp]) -> float:
    """Length (px) of an 8-connected pixel path, corrected for its staircase.

    A digital straight line at 22.5° alternates unit and diagonal steps and the raw sum
    overestimates its length by up to 8 %; chords over every 4th pixel of the path smoothed
    at σ = 1 px come within 1 % for the gentle bends of a cable.

    Parameters
    ----------
    pixels : (N, 2) ndarray of intp
        An ordered 8-connected path ``(row, col)``; its ends are kept in place.

    Returns
    -------
    float
        Pixels.

    Examples
    --------
    >>> pixel_length(np.array([[0, c] for c in range(11)]))
    10.0
    """
    return polyline_length(_smooth(pixels.astype(np.float64), 1.0), step=4)


def polyline_length(points: NDArray[np.float64], *, step: int = 8) -> float:
    """Chord length over every ``step``-th point (and the last) of a dense polyline.

    Parameters
    ----------
    points : (N, D) ndarray of float64
        An ordered polyline, any units.
    step : int
        Points between two chord ends.

    Returns
    -------
    float
        In the points' units; 0 for fewer than two points.
    """
    n = len(points)
    if n < 2:
        return 0.0
    idx = np.arange(0, n, step)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return float(np.linalg.norm(np.diff(points[idx], axis=0), axis=1).sum())


def skeleton_tree(
    mask: NDArray[np.generic],
    *,
    options: TreeOptions | None = None,
    length_of: LengthOf | None = None,
    confirm_crossing: Confirm | None = None,
    dist: NDArray[np.float32] | None = None,
    readings: JunctionReadings | None = None,
) -> SkeletonTree:
    """The skeleton tree of a harness mask (see the module notes).

    Parameters
    ----------
    mask : (H, W) array_like of bool
        True on the harness.
    options : TreeOptions, optional
        The defaults when omitted.
    length_of : callable, optional
        Segment length from its pixels for the merge and spur thresholds; default
        :func:`pixel_length`. The thresholds are always in pixels (cable widths).
    confirm_crossing : callable, optional
        What else must bear a crossing out (the depth,
        :func:`perception.stereo.depth.lifted_crossing`); see
        :func:`perception.stereo.crossings.resolve_crossings`.
    dist : (H, W) ndarray of float32, optional
        The mask's distance transform (:func:`mask_distance`), where the caller has it.
    readings : JunctionReadings, optional
        Junctions to leave as nodes or to resolve first, by their centres
        (:attr:`SkeletonTree.junctions` of an earlier run on the same mask).

    Returns
    -------
    SkeletonTree
        The harness's piece, merged and without spurs (not pruned to a leaf count).

    Raises
    ------
    NoSkeleton
        The mask has no skeleton of two pixels or more.
    """
    opts = options or TreeOptions()
    fg = np.asarray(mask).astype(bool)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    h, w = fg.shape
    # Zhang–Suen thinning [Zha84]_ (as scikit-image's skeletonize, pixel for pixel) on the mask's
    # bounding box: pixels beyond the border count as background either way
    rows = np.flatnonzero(fg.any(axis=1))
    cols = np.flatnonzero(fg.any(axis=0))
    if rows.size == 0:
        raise NoSkeleton("the mask is empty: nothing cable-like was seen", field="mask")
    r0, c0 = int(rows[0]), int(cols[0])
    offset = np.array([r0, c0], dtype=np.intp)
    pixels = np.argwhere(thin(fg[r0 : rows[-1] + 1, c0 : cols[-1] + 1])) + offset
    if len(pixels) < 2:
        raise NoSkeleton("the mask has no skeleton: nothing cable-like was seen", field="mask")
    if dist is None:
        dist = mask_distance(fg)
    width = float(2.0 * np.median(dist[pixels[:, 0], pixels[:, 1]]))
    width = max(width, 1.0)

    edges, weights, skeleton_degree = _neighbour_graph(pixels, gap=opts.gap * width)
    n = len(pixels)
    graph = coo_matrix((weights, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph)
    tree = (tree + tree.T).tocsr()
    count, labels = connected_components(tree, directed=False)
    keep = int(np.argmax(np.bincount(labels)))
    in_tree = labels == keep
    tree_degree = np.diff(tree.indptr)
    cut = np.flatnonzero(in_tree & (tree_degree == 1) & (skeleton_degree >= 2))
    cut_pixels = {(int(pixels[i, 0]), int(pixels[i, 1])) for i in cut}
    length = length_of or pixel_length
    resolved = None
    junctions: tuple[tuple[int, int], ...] = ()
    if opts.crossings:
        loops = _loop_closures(edges, tree, in_tree, max(8, round(opts.crossing_loop * width)))
        if len(loops):
            resolved, junctions = _resolved(
                pixels, tree, in_tree, loops, dist, width, opts, length, confirm_crossing, readings
            )
    crossings: tuple[Crossing, ...] = ()
    if resolved is not None:
        work, found, cuts = resolved
        crossings = tuple(found)
        cut_pixels -= {(int(pixels[i, 0]), int(pixels[i, 1])) for i in loops.ravel()}
        cut_pixels |= {p for pair in cuts for p in pair}
    else:
        nodes, segments = _walk(tree, in_tree)
        if not segments:
            raise NoSkeleton("the mask's skeleton is a single dot", field="mask")
        work = PathTree(
            {i: (int(pixels[i, 0]), int(pixels[i, 1])) for i in nodes},
            [(a, b, pixels[np.asarray(path)]) for a, b, path in segments],
        )

    def merge_limit(a: tuple[int, int], b: tuple[int, int]) -> float:
        # the wider of the cable and the junction's own blob (where many cables meet, the
        # thinning's branch points spread over the blob, not over one cable width)
        local = 2.0 * max(float(dist[a]), float(dist[b]))
        return opts.junction_merge * max(width, local)

    work.merge_junctions(length, merge_limit)
    work.drop_spurs(length, opts.spur * width)
    if opts.shallow_partings and part_shallow_junctions(work, dist):
        # a node slid back along a short segment may now be within a merge of the next one
        work.merge_junctions(length, merge_limit)
    # thinning stops about a radius short of where the mask meets the border
    border = opts.border_px + int(np.ceil(width / 2))
    out_nodes, out_segments = _frozen(work, (h, w), border)
    return SkeletonTree(
        shape=(h, w),
        nodes=out_nodes,
        segments=out_segments,
        width_px=width,
        skeleton_pixels=n,
        tree_pixels=int(in_tree.sum()),
        dropped_pieces=count - 1,
        border_px=border,
        cut_pixels=frozenset(cut_pixels),
        merged_pixels=frozenset(work.merged),
        crossings=crossings,
        junctions=junctions,
    )


def drop_leaf(tree: SkeletonTree, index: int) -> SkeletonTree:
    """The tree without its leaf segment ``tree.segments[index]``.

    A node left with two segments joins them into one.

    Parameters
    ----------
    tree : SkeletonTree
    index : int
        Of a leaf segment in ``tree.segments``.

    Returns
    -------
    SkeletonTree
        Renumbered.
    """
    work = _editable(tree)
    work.remove_leaf(index)
    return _refrozen(tree, work)


def merge_to_branches(
    tree: SkeletonTree, branches: int, *, cap: float, length_of: LengthOf | None = None
) -> SkeletonTree:
    """Contract the shortest segments between branch nodes until ``branches`` remain.

    Thinning can split a node where many cables meet into branch points further apart than
    the fixed merge radius; where the design says how many branch nodes there are, the
    surplus is merged, shortest first, as long as the segment is shorter than ``cap`` (a
    real segment between two branch nodes is longer).

    Parameters
    ----------
    tree : SkeletonTree
    branches : int
        The design's branch-node count.
    cap : float
        Longest segment merged, in the units of ``length_of``.
    length_of : callable, optional
        Segment length from its pixels; default :func:`pixel_length`.

    Returns
    -------
    SkeletonTree
        Renumbered.
    """
    length = length_of or pixel_length
    work = _editable(tree)
    while True:
        deg = work.degrees()
        if sum(1 for d in deg.values() if d >= 3) <= branches:
            break
        inner = [
            (length(p), k)
            for k, (a, b, p) in work.segs.items()
            if a != b and deg[a] >= 3 and deg[b] >= 3
        ]
        if not inner or min(inner)[0] >= cap:
            break
        work.contract(min(inner)[1])
    return _refrozen(tree, work)


def fit_leaves(
    tree: SkeletonTree, leaves: int, *, length_of: LengthOf | None = None
) -> tuple[SkeletonTree, str | None]:
    """The tree pruned to a design's ``leaves`` (:func:`prune_to_leaves`), warning when fewer.

    Parameters
    ----------
    tree : SkeletonTree
    leaves : int
        The design's leaf count.
    length_of : callable, optional
        Segment length from its pixels; default :func:`pixel_length`.

    Returns
    -------
    tree : SkeletonTree
        Pruned when it had more leaves, else ``tree`` itself.
    warning : str or None
        Set when fewer leaves were seen: then part of the harness is hidden, and the match is
        partial.
    """
    seen = len(tree.leaves)
    if seen > leaves:
        return prune_to_leaves(tree, leaves, length_of=length_of), None
    if seen < leaves:
        return tree, (
            f"{seen} leaves seen, the design has {leaves}: part of the harness is hidden or "
            "outside the image"
        )
    return tree, None


def prune_to_leaves(
    tree: SkeletonTree, leaves: int, *, length_of: LengthOf | None = None
) -> SkeletonTree:
    """Drop the shortest leaf segments until ``leaves`` remain (no-op when fewer).

    A leaf segment is dropped whole; a node left with two segments joins them into one.
    [Topo23]_ §II-C prunes so, by length, before matching; lengths are ``length_of`` (3D in
    :mod:`perception.stereo.graph`).

    Parameters
    ----------
    tree : SkeletonTree
    leaves : int
        ≥ 2, the leaf count wanted.
    length_of : callable, optional
        Segment length from its pixels; default :func:`pixel_length`.

    Returns
    -------
    SkeletonTree
        Renumbered.

    Raises
    ------
    ValueError
        ``leaves`` below 2.
    """
    if leaves < 2:
        raise ValueError(f"a tree has at least 2 leaves, asked for {leaves}")
    length = length_of or pixel_length
    work = _editable(tree)
    while True:
        deg = work.degrees()
        leaf_segs = [k for k, (a, b, _) in work.segs.items() if deg[a] == 1 or deg[b] == 1]
        if sum(1 for d in deg.values() if d == 1) <= leaves or len(work.segs) <= 1:
            break
        shortest = min(leaf_segs, key=lambda k: length(work.segs[k][2]))
        work.remove_leaf(shortest)
    return _refrozen(tree, work)


# ---------------------------------------------------------------------------------------------


def _neighbour_graph(
    pixels: NDArray[np.intp], *, gap: float
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.intp]]:
    """8-adjacency of skeleton pixels, plus bridges from piece ends across gaps ≤ ``gap``;
    and each pixel's count of 8-neighbours on the skeleton."""
    kd = cKDTree(pixels)
    pairs = kd.query_pairs(r=1.5, output_type="ndarray")
    n = len(pixels)
    if len(pairs):
        d = np.linalg.norm(pixels[pairs[:, 0]] - pixels[pairs[:, 1]], axis=1)
    else:
        d = np.zeros(0)
    count, labels = connected_components(
        coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        if len(pairs)
        else coo_matrix((n, n)),
        directed=False,
    )
    extra_e: list[NDArray[np.intp]] = []
    extra_w: list[NDArray[np.float64]] = []
    if count > 1 and gap > 1.5:
        adjacent = np.bincount(pairs.ravel(), minlength=n) if len(pairs) else np.zeros(n, int)
        ends = np.flatnonzero(adjacent <= 1)
        k = min(32, n)
        dd, ii = kd.query(pixels[ends], k=k, distance_upper_bound=gap)
        dd = np.atleast_2d(dd)
        ii = np.atleast_2d(ii)
        for row, end in enumerate(ends):
            ok = np.isfinite(dd[row]) & (ii[row] < n)
            cand = ii[row][ok]
            other = cand[labels[cand] != labels[end]]
            if other.size:
                j = other[0]  # the query is sorted by distance
                extra_e.append(np.array([[end, j]]))
                extra_w.append(np.array([float(np.linalg.norm(pixels[end] - pixels[j]))]))
    edges = np.concatenate([pairs.reshape(-1, 2), *extra_e]) if extra_e else pairs.reshape(-1, 2)
    weights = np.concatenate([d, *extra_w]) if extra_w else d
    # a zero weight would be read as "no edge" by the sparse matrix
    degree = np.bincount(pairs.ravel(), minlength=n) if len(pairs) else np.zeros(n, np.intp)
    return edges.astype(np.intp), np.maximum(weights, 1e-6), degree


def _loop_closures(
    edges: NDArray[np.intp], tree: csr_matrix, in_tree: NDArray[np.bool_], min_hops: int
) -> NDArray[np.intp]:
    """The skeleton edges the MST left out that close a loop of ``min_hops`` pixels or more
    in the harness's piece (shorter ones close the pixel triangles and small rings of the
    thinning), as ``(k, 2)`` pixel indices."""
    n = tree.shape[0]
    lo = np.minimum(edges[:, 0], edges[:, 1]).astype(np.int64)
    hi = np.maximum(edges[:, 0], edges[:, 1]).astype(np.int64)
    upper = triu(tree, k=1).tocoo()
    in_mst = np.isin(lo * n + hi, upper.row.astype(np.int64) * n + upper.col)
    left = ~in_mst & (lo != hi) & in_tree[lo] & in_tree[hi]
    if not left.any():
        return np.zeros((0, 2), dtype=np.intp)
    pairs = np.unique(np.stack([lo[left], hi[left]], axis=1), axis=0)
    root = int(np.flatnonzero(in_tree)[0])
    hops, pred = dijkstra(
        tree, directed=False, indices=root, unweighted=True, return_predecessors=True
    )
    loops = []
    for u, v in pairs.tolist():
        a, b, steps = u, v, 0
        while a != b and steps < min_hops:  # climb to the common ancestor, a few steps only
            if hops[a] >= hops[b]:
                a = int(pred[a])
            else:
                b = int(pred[b])
            steps += 1
        if a != b:
            loops.append((u, v))
    return np.asarray(loops, dtype=np.intp).reshape(-1, 2)


def _resolved(
    pixels: NDArray[np.intp],
    tree: csr_matrix,
    in_tree: NDArray[np.bool_],
    loops: NDArray[np.intp],
    dist: NDArray[np.float32],
    width: float,
    opts: TreeOptions,
    length: LengthOf,
    confirm: Confirm | None = None,
    readings: JunctionReadings | None = None,
) -> tuple[
    tuple[PathTree, list[Crossing], list[tuple[tuple[int, int], tuple[int, int]]]] | None,
    tuple[tuple[int, int], ...],
]:
    """The skeleton's paths with its loops closed again, crossings resolved and what cycles
    remain cut open; with the crossings and the cuts (``None`` where no crossing was found:
    the MST's own tree stands); and the centres of the junctions met on cycles."""
    stops = np.unique(loops.ravel())
    nodes, segments = _walk(tree, in_tree, stops)
    work = PathTree(
        {i: (int(pixels[i, 0]), int(pixels[i, 1])) for i in nodes},
        [(a, b, pixels[np.asarray(path)]) for a, b, path in segments]
        + [(int(u), int(v), pixels[[u, v]]) for u, v in loops],
    )
    for node in stops.tolist():
        if node in work.nodes:
            work.join_at(int(node))
    # thinning's stubs at a crossing would be ends of it: drop them first
    work.drop_spurs(length, opts.spur * width)
    work, crossings, junctions = resolve_crossings(
        work,
        dist,
        width,
        reach=opts.crossing_reach,
        max_turn=opts.crossing_turn,
        max_ratio=opts.crossing_ratio,
        confirm=confirm,
        readings=readings,
    )
    if not crossings:
        return None, junctions
    return (work, crossings, work.cut_cycles()), junctions


def mask_distance(mask: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Each pixel's Euclidean distance to the background (OpenCV's 5×5 mask), in pixels."""
    import cv2  # local: the distance transform only

    return np.asarray(cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5), np.float32)


def _walk(
    tree: csr_matrix, keep: NDArray[np.bool_], stops: NDArray[np.intp] | None = None
) -> tuple[list[int], list[tuple[int, int, list[int]]]]:
    """Nodes (pixel indices of degree ≠ 2, and ``stops``) and the pixel paths between them."""
    indptr, indices = tree.indptr, tree.indices
    degree = np.diff(indptr)
    is_node = keep & (degree != 2)
    if stops is not None:
        is_node[stops] = True
    nodes = [int(i) for i in np.flatnonzero(is_node)]
    node_set = set(nodes)
    seen_edges: set[tuple[int, int]] = set()
    segments: list[tuple[int, int, list[int]]] = []
    ptr, nbr = indptr.tolist(), indices.tolist()  # plain lists: the walk visits every pixel
    for start in nodes:
        for nxt in nbr[ptr[start] : ptr[start + 1]]:
            if (start, nxt) in seen_edges:
                continue
            path = [start, nxt]
            prev, cur = start, nxt
            while cur not in node_set:
                a, b = nbr[ptr[cur]], nbr[ptr[cur] + 1]
                prev, cur = cur, b if a == prev else a
                path.append(cur)
            seen_edges.add((path[-1], path[-2]))
            seen_edges.add((start, nxt))
            segments.append((start, cur, path))
    return nodes, segments


def _smooth(points: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    from scipy.ndimage import gaussian_filter1d

    if len(points) < 3 or sigma <= 0:
        return points
    out = gaussian_filter1d(points, sigma, axis=0, mode="nearest")
    out[0], out[-1] = points[0], points[-1]  # the ends are nodes: keep them
    return out


def _editable(tree: SkeletonTree) -> PathTree:
    """The tree's paths, to edit."""
    return PathTree(
        dict(tree.nodes), [(s.a, s.b, s.pixels) for s in tree.segments], tree.merged_pixels
    )


def _frozen(
    work: PathTree, shape: tuple[int, int], border_px: int
) -> tuple[dict[int, tuple[int, int]], tuple[TreeSegment, ...]]:
    """The edited paths as nodes and segments of a :class:`SkeletonTree`."""
    nodes, segments = work.freeze(shape, border_px)
    return nodes, tuple(TreeSegment(a, b, rc, cut) for a, b, rc, cut in segments)


def _refrozen(tree: SkeletonTree, work: PathTree) -> SkeletonTree:
    """``tree`` with the edited paths of ``work`` in place of its own."""
    nodes, segments = _frozen(work, tree.shape, tree.border_px)
    return replace(tree, nodes=nodes, segments=segments, merged_pixels=frozenset(work.merged))
