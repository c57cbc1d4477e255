"""Skeleton → paths, intersections and path ends: §III-A of CVF-DLO.

The cable mask ``M_dlo`` is thinned to a one-pixel skeleton ``M_sk``; convolving it with the
kernel ``K`` of Eq. 1 classifies its pixels (11 = endpoint, 12 = path pixel, > 12 =
intersection); intersection pixels closer than ``KS = max(W, H) // 200`` are merged into one
intersection; a disc of radius equal to the intersection's distance to the background is cut
out of the skeleton around each, which splits it into disjoint curves; each curve is walked
into an ordered *path* whose two ends either touch an intersection's disc or are free ends of
a cable ("isolated endpoints" in the paper). The endpoint pairing of Eqs. 2–7 and the route
search of Algorithm 1 work on what :func:`skeletonize_mask` returns.

Coordinates are ``(row, col)`` everywhere.

References
----------
.. [CVF-DLO] CVF-DLO: cross-visual-field route estimation of branched DLOs (the seed paper
   ``000_960795ffa2cb823f``), §III-A, Eq. 1.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final, Literal

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from perception.image.thinning import thin

__all__ = [
    "ENDPOINT",
    "ISOLATED",
    "KERNEL",
    "PATH_PIXEL",
    "Intersection",
    "Path",
    "PathEnd",
    "Skeleton",
    "classify_pixels",
    "merge_distance",
    "skeletonize_mask",
]

#: The skeleton pixel classification kernel K of Eq. 1 (symmetric, so K = Kᵀ).
KERNEL: Final = np.array([[1, 1, 1], [1, 10, 1], [1, 1, 1]], dtype=np.uint8)
KERNEL.setflags(write=False)
#: ``M_sk ⊗ K`` of a skeleton pixel with no neighbour (a one-pixel skeleton of a tiny blob).
ISOLATED: Final = 10
#: ``M_sk ⊗ K`` of an endpoint (one neighbour).
ENDPOINT: Final = 11
#: ``M_sk ⊗ K`` of a path ("transition") pixel (two neighbours); more is an intersection.
PATH_PIXEL: Final = 12

# the 8 neighbour offsets (row, col)
_OFFSETS: Final = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.intp
)


@dataclass(frozen=True, slots=True)
class PathEnd:
    """One end of an open path.

    Attributes
    ----------
    path : int
        Index of the path in :attr:`Skeleton.paths`.
    side : {0, 1}
        ``0`` for ``pixels[0]``, ``1`` for ``pixels[-1]``.
    pixel : (int, int)
        ``(row, col)`` of the end pixel.
    intersection : int or None
        Index in :attr:`Skeleton.intersections` of the intersection whose disc the end touches,
        or ``None`` for a free end of a cable (an "isolated endpoint" of §III-A).
    """

    path: int
    side: Literal[0, 1]
    pixel: tuple[int, int]
    intersection: int | None

    @property
    def is_free(self) -> bool:
        """Whether the end is a free end of a cable (touches no intersection)."""
        return self.intersection is None


@dataclass(frozen=True, slots=True, eq=False)
class Path:
    """A skeleton curve between two ends, or a closed loop.

    Attributes
    ----------
    index : int
        Index in :attr:`Skeleton.paths`.
    pixels : (N, 2) ndarray of intp
        ``(row, col)``, ordered from one end to the other: consecutive pixels are 8-neighbours.
        Read-only. For a closed path the last pixel is a neighbour of the first (which is not
        repeated).
    closed : bool
        A loop with no end: a ring of cable that touches no intersection.
    ends : tuple of PathEnd
        ``(start, end)`` for an open path (a one-pixel path has both at its pixel), ``()`` for
        a closed one.
    """

    index: int
    pixels: NDArray[np.intp]
    closed: bool
    ends: tuple[PathEnd, ...]

    def __len__(self) -> int:
        return int(self.pixels.shape[0])


@dataclass(frozen=True, slots=True, eq=False)
class Intersection:
    """Merged intersection pixels, with the disc that was cut around them.

    Attributes
    ----------
    index : int
        Index in :attr:`Skeleton.intersections`.
    center : (int, int)
        ``(row, col)`` of the centre: the rounded mean of the merged pixels (the paper's
        "centre point"), or the merged pixel nearest to it where the mean falls off the mask.
    radius : float
        Radius of the disc cut out of the skeleton: the distance from the centre to the
        background, or more where needed to cover every merged pixel (see
        :func:`skeletonize_mask`).
    pixels : (M, 2) ndarray of intp
        The skeleton pixels of class > 12 merged into this intersection. Read-only.
    ends : tuple of PathEnd
        The path ends touching the disc, in path order. Their number is the intersection's
        degree: 3 for a bifurcation, 4 for a crossing of two cables, more where several meet.
    """

    index: int
    center: tuple[int, int]
    radius: float
    pixels: NDArray[np.intp]
    ends: tuple[PathEnd, ...]

    @property
    def degree(self) -> int:
        """Number of path ends at the intersection."""
        return len(self.ends)


@dataclass(frozen=True, slots=True, eq=False)
class Skeleton:
    """What §III-A extracts from one mask. All arrays are read-only and full-size.

    Attributes
    ----------
    mask : (H, W) ndarray of bool
        The mask ``M_dlo`` it was computed from.
    skeleton : (H, W) ndarray of bool
        The one-pixel skeleton ``M_sk``, before the disc cut.
    classes : (H, W) ndarray of uint8
        ``M_sk ⊗ K`` (Eq. 1) on skeleton pixels, 0 elsewhere: :data:`ISOLATED`,
        :data:`ENDPOINT`, :data:`PATH_PIXEL` or more (intersection pixel).
    distance : (H, W) ndarray of float32
        Distance of each mask pixel to the nearest background pixel (OpenCV's 5×5 chamfer
        approximation of the Euclidean distance, relative error < 2 %; pixels beyond the image
        border are not background, so a cable leaving the image keeps its true half-width).
    paths : tuple of Path
    intersections : tuple of Intersection
    merge_distance : int
        ``KS`` used to merge intersection pixels.
    """

    mask: NDArray[np.bool_]
    skeleton: NDArray[np.bool_]
    classes: NDArray[np.uint8]
    distance: NDArray[np.float32]
    paths: tuple[Path, ...]
    intersections: tuple[Intersection, ...]
    merge_distance: int

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the mask."""
        return (int(self.mask.shape[0]), int(self.mask.shape[1]))

    @property
    def ends(self) -> tuple[PathEnd, ...]:
        """Every path end, path by path (start, then end)."""
        return tuple(end for path in self.paths for end in path.ends)

    @property
    def free_ends(self) -> tuple[PathEnd, ...]:
        """The ends touching no intersection: the free ends of cables."""
        return tuple(end for end in self.ends if end.intersection is None)

    def iter_path_pixels(self) -> Iterator[tuple[int, NDArray[np.intp]]]:
        """Yield ``(path index, pixels)`` for every path."""
        for path in self.paths:
            yield path.index, path.pixels

    def path_labels(self) -> NDArray[np.int32]:
        """``(H, W)`` image: ``i + 1`` on the pixels of path ``i``, 0 elsewhere."""
        labels = np.zeros(self.shape, dtype=np.int32)
        for path in self.paths:
            labels[path.pixels[:, 0], path.pixels[:, 1]] = path.index + 1
        return labels


def merge_distance(shape: tuple[int, ...]) -> int:
    """``KS = max(W, H) // 200`` of §III-A: intersection pixels closer than it are merged.

    Examples
    --------
    >>> merge_distance((504, 896))
    4
    """
    return int(max(shape[0], shape[1]) // 200)


def classify_pixels(skeleton: NDArray[np.generic]) -> NDArray[np.uint8]:
    """``M_sk ⊗ K`` of Eq. 1: the class of every skeleton pixel, 0 off the skeleton.

    Parameters
    ----------
    skeleton : (H, W) array_like of bool
        A one-pixel-wide skeleton (non-zero = skeleton).

    Returns
    -------
    classes : (H, W) ndarray of uint8
        ``10 + number of 8-neighbours`` on skeleton pixels: 11 endpoint, 12 path pixel,
        > 12 intersection, 10 an isolated pixel; 0 elsewhere. Pixels beyond the border count
        as background.

    Examples
    --------
    >>> classify_pixels(np.array([[1, 1, 1]], bool))
    array([[11, 12, 11]], dtype=uint8)
    """
    sk = np.asarray(skeleton).astype(bool)
    if sk.ndim != 2:
        raise ValueError(f"skeleton must be 2-D, got shape {sk.shape}")
    return _classify(sk)


def skeletonize_mask(
    mask: NDArray[np.generic],
    *,
    merge_dist: int | None = None,
    merge_touching: bool = True,
    min_spur_length: int = 0,
    distance: NDArray[np.float32] | None = None,
) -> Skeleton:
    """Paths, intersections and ends of a cable mask (§III-A of [CVF-DLO]_).

    Parameters
    ----------
    mask : (H, W) array_like of bool
        The cable mask ``M_dlo`` (non-zero = cable), e.g. from :mod:`perception.image.masks`.
    merge_dist : int, optional
        ``KS``; default ``max(W, H) // 200`` (:func:`merge_distance`), as in the paper.
    merge_touching : bool, optional
        Also merge intersections whose discs leave no skeleton between them (default): where
        a pixel removed by one disc is an 8-neighbour of a pixel removed by another. The paper
        does not say what happens there: the path joining the two would vanish and each would
        keep only some of the ends, so the connection between them would be lost. Merging
        makes, e.g., a crossing that thinning splits into two bifurcations a few pixels apart
        one intersection of four ends, as its Fig. 3 treats it. ``False`` merges by ``KS``
        only (the ends between such discs then go to the nearer centre).
    min_spur_length : int, optional
        Drop *spurs*: open paths of fewer pixels with one end at an intersection and the other
        free — stubs that thinning grows towards bumps of the mask's outline, which the disc
        cut leaves when they are longer than the disc's radius. ``0`` (default) keeps every
        path, as the paper's text does; the authors' code drops paths of at most 4 px
        (``kernel_size``). Dropped pixels stay in :attr:`Skeleton.skeleton` but belong to no
        path, and their intersection loses that end.
    distance : (H, W) ndarray of float32, optional
        The mask's distance to the background as :attr:`Skeleton.distance` defines it
        (``cv2.distanceTransform(mask, cv2.DIST_L2, 5)``), where the caller has it already;
        computed here otherwise.

    Returns
    -------
    Skeleton
        An all-background mask gives a skeleton with no path and no intersection.

    Raises
    ------
    ValueError
        ``mask`` is not 2-D, or ``merge_dist`` or ``min_spur_length`` is negative.

    Notes
    -----
    1. ``M_sk`` = :func:`skimage.morphology.skeletonize` of the mask, computed by
       :func:`perception.image.thinning.thin` (the same pixels, visiting only the outline; Zhang's
       thinning as scikit-image implements it: one pixel wide, 8-connected, no redundant
       corner pixels, so
       a pixel of class > 12 is a real branching of the skeleton; the paper follows FASTDLO
       and thins with its reference [31]).
    2. Pixel classes ``M_sk ⊗ K`` with ``K`` of Eq. 1 (:func:`classify_pixels`).
    3. Intersection pixels (class > 12) are linked when they are 8-neighbours or closer than
       ``KS`` (Euclidean); each linked group is one intersection with its centre at the mean.
       The disc radius is the distance transform of the mask at the centre (the paper's
       "distance to the nearest zero-valued pixel"), enlarged where necessary to the distance
       of the farthest merged pixel so that the cut removes every pixel of class > 12 — then
       no pixel left has more than two neighbours and every remaining piece is a simple curve.
    4. Skeleton pixels inside a disc are removed (the "zero-valued circular region"); with
       ``merge_touching``, discs that leave no skeleton between them are merged and steps 3–4
       repeated until none do.
    5. Each remaining 8-connected piece is walked from one end (a pixel with one neighbour)
       to the other; a piece with no end is a closed loop and is kept as a closed path.
    6. An end touches the intersection whose disc removed one of its skeleton neighbours
       (the nearest centre if there are several); other ends are free.

    Only the bounding box of the mask (plus a one-pixel margin) is processed, which gives the
    same result as the whole image. After the thinning, the skeleton is a list of its P pixels
    in row-major order with a (P, 8) neighbour table, found by binary search within each row
    (no image-sized index); the neighbour table, the disc cut (over the rows each disc spans),
    the merging of touching discs, the walk and the end ownership are numba loops over that
    list, so everything but the thinning is O(P log P) at most.

    References
    ----------
    .. [CVF-DLO] the seed paper ``000_960795ffa2cb823f``, §III-A, Eq. 1.

    Examples
    --------
    >>> m = np.zeros((9, 30), bool); m[3:6, 2:28] = True
    >>> sk = skeletonize_mask(m)
    >>> len(sk.paths), len(sk.intersections), len(sk.free_ends)
    (1, 0, 2)
    """
    fg = np.asarray(mask).astype(bool)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    if merge_dist is not None and merge_dist < 0:
        raise ValueError(f"merge_dist must be ≥ 0, got {merge_dist!r}")
    ks = merge_distance(fg.shape) if merge_dist is None else int(merge_dist)
    if min_spur_length < 0:
        raise ValueError(f"min_spur_length must be ≥ 0, got {min_spur_length!r}")
    if distance is not None and np.shape(distance) != fg.shape:
        raise ValueError(f"distance is {np.shape(distance)}, the mask {fg.shape}")
    return _skeletonize(
        fg,
        ks=ks,
        merge_touching=merge_touching,
        min_spur_length=int(min_spur_length),
        distance=distance,
    )


# ---------------------------------------------------------------------------------------------
# the kernel: valid input assumed from here on


def _classify(sk: NDArray[np.bool_]) -> NDArray[np.uint8]:
    response = cv2.filter2D(
        sk.astype(np.uint8), -1, KERNEL, borderType=cv2.BORDER_CONSTANT
    )  # max 18, no overflow
    return np.where(sk, response, 0).astype(np.uint8)


def _skeletonize(
    fg: NDArray[np.bool_],
    *,
    ks: int,
    merge_touching: bool,
    min_spur_length: int,
    distance: NDArray[np.float32] | None = None,
) -> Skeleton:
    """:func:`skeletonize_mask` on a valid mask; ``fg`` is the caller's own copy."""
    h, w = fg.shape
    full_skel = np.zeros((h, w), dtype=bool)
    full_cls = np.zeros((h, w), dtype=np.uint8)
    full_dist = np.zeros((h, w), dtype=np.float32)
    bx, by, bw, bh = cv2.boundingRect(fg.view(np.uint8))  # of the non-zero pixels
    if bw == 0:
        return _freeze(fg, full_skel, full_cls, full_dist, (), (), ks)

    # Strategy: work on the bounding box of the mask with a one-pixel background margin, so
    # the thinning, the distance transform and all look-ups see the same neighbourhoods as on
    # the whole image; offsets (r0, c0) bring coordinates back. From the thinning on, the
    # skeleton is a list of P pixels with a (P, 8) table of neighbour indices, and every step
    # (classes, disc cut, walk, end ownership) works on that list, never on whole images.
    r0, r1 = max(by - 1, 0), min(by + bh + 1, h)
    c0, c1 = max(bx - 1, 0), min(bx + bw + 1, w)
    sub = fg[r0:r1, c0:c1]
    skel = thin(sub)  # = skimage.morphology.skeletonize, pixel for pixel, 4× faster
    # 5×5 chamfer approximation of the Euclidean distance (relative error < 2 %), a quarter
    # of the cost of the exact transform
    if distance is None:
        dist = np.asarray(
            cv2.distanceTransform(sub.view(np.uint8), cv2.DIST_L2, 5), dtype=np.float32
        )
    else:
        dist = np.asarray(distance[r0:r1, c0:c1], dtype=np.float32)

    found = cv2.findNonZero(skel.view(np.uint8))  # (x, y) in row-major order, as argwhere
    pixels = (
        np.empty((0, 2), np.intp)
        if found is None
        else found.reshape(-1, 2)[:, ::-1].astype(np.intp)
    )
    row_start = _row_starts(pixels[:, 0], skel.shape[0])
    nb, degree = _neighbour_table(pixels, row_start)
    # Eq. 1: M_sk ⊗ K = 10 on the pixel itself + 1 per 8-neighbour on the skeleton
    full_cls[pixels[:, 0] + r0, pixels[:, 1] + c0] = ISOLATED + degree

    centers, radii, members, owner = _merge_intersections(
        pixels,
        row_start,
        nb,
        degree > PATH_PIXEL - ISOLATED,
        sub,
        dist,
        ks=ks,
        merge_touching=merge_touching,
    )
    pieces = _walk_pieces(nb, owner < 0)
    owners = _piece_end_owners(pieces, nb, owner, pixels, centers)
    offset = np.array([r0, c0], dtype=np.intp)
    paths: list[Path] = []
    by_intersection: list[list[PathEnd]] = [[] for _ in range(len(centers))]
    for (order, closed), (first, last) in zip(pieces, owners, strict=True):
        if not closed and len(order) < min_spur_length and (first is None) != (last is None):
            continue  # a spur: a short stub from an intersection to a free end
        index = len(paths)
        coords = pixels[order] + offset
        coords.setflags(write=False)
        ends: tuple[PathEnd, ...] = ()
        if not closed:
            ends = (
                PathEnd(index, 0, (int(coords[0, 0]), int(coords[0, 1])), first),
                PathEnd(index, 1, (int(coords[-1, 0]), int(coords[-1, 1])), last),
            )
            for end in ends:
                if end.intersection is not None:
                    by_intersection[end.intersection].append(end)
        paths.append(Path(index, coords, closed, ends))
    intersections = []
    for i, (center, radius, px) in enumerate(zip(centers, radii, members, strict=True)):
        px = px + offset
        px.setflags(write=False)
        intersections.append(
            Intersection(
                i,
                (int(center[0] + r0), int(center[1] + c0)),
                float(radius),
                px,
                tuple(by_intersection[i]),
            )
        )

    full_skel[r0:r1, c0:c1] = skel
    full_dist[r0:r1, c0:c1] = dist
    return _freeze(fg, full_skel, full_cls, full_dist, tuple(paths), tuple(intersections), ks)


def _freeze(
    fg: NDArray[np.bool_],
    skel: NDArray[np.bool_],
    cls: NDArray[np.uint8],
    dist: NDArray[np.float32],
    paths: tuple[Path, ...],
    intersections: tuple[Intersection, ...],
    ks: int,
) -> Skeleton:
    """The Skeleton, its arrays made read-only (``fg`` is :func:`skeletonize_mask`'s copy)."""
    for arr in (fg, skel, cls, dist):
        arr.setflags(write=False)
    return Skeleton(fg, skel, cls, dist, paths, intersections, ks)


def _merge_intersections(
    pixels: NDArray[np.intp],
    row_start: NDArray[np.intp],
    nb: NDArray[np.intp],
    is_inter: NDArray[np.bool_],
    fg: NDArray[np.bool_],
    dist: NDArray[np.float32],
    *,
    ks: int,
    merge_touching: bool,
) -> tuple[NDArray[np.intp], NDArray[np.float64], list[NDArray[np.intp]], NDArray[np.intp]]:
    """Group intersection pixels, centre and radius of each group, and the disc cut.

    Returns ``(centers, radii, members, owner)``: ``owner[p]`` is the disc that removes
    skeleton pixel ``p`` (−1 if none). Steps 3–4 of :func:`skeletonize_mask`.
    """
    points = pixels[is_inter]
    n = len(points)
    if n == 0:
        return np.zeros((0, 2), np.intp), np.zeros(0), [], np.full(len(pixels), -1, np.intp)
    # pixels closer than KS (or 8-neighbours) are one intersection: single linkage
    reach = max(ks - 1e-9, 1.5)
    pairs = cKDTree(points).query_pairs(reach, output_type="ndarray")
    groups = _components(n, pairs)
    while True:
        centers, radii, members = _discs(points, groups, fg, dist)
        owner = _cut_discs(pixels, row_start, centers, radii)
        if not merge_touching or len(centers) < 2:
            return centers, radii, members, owner
        # two discs whose removed pixels are 8-neighbours leave no path between them: the
        # skeleton runs from one straight into the other, so they are one intersection
        touch = _touching(nb, owner)
        if len(touch) == 0:
            return centers, radii, members, owner
        merged = _components(len(centers), touch)
        groups = merged[groups]


def _components(n: int, pairs: NDArray[np.intp]) -> NDArray[np.intp]:
    """Connected-component label (0, 1, … in order of first node) of ``n`` linked nodes."""
    if len(pairs) == 0:
        return np.arange(n, dtype=np.intp)
    return _union_find(n, np.ascontiguousarray(pairs, dtype=np.intp))


@njit(cache=True, nogil=True)
def _union_find(n: int, pairs: NDArray[np.intp]) -> NDArray[np.intp]:
    """:func:`_components` by union–find, each set rooted at its smallest node."""
    root = np.arange(n)
    for k in range(len(pairs)):
        a, b = pairs[k, 0], pairs[k, 1]
        while root[a] != a:
            a = root[a]
        while root[b] != b:
            b = root[b]
        if a < b:
            root[b] = a
        elif b < a:
            root[a] = b
    labels = np.empty(n, dtype=np.intp)
    count = 0
    for i in range(n):  # a root precedes its members: labels in order of first node
        r = i
        while root[r] != r:
            r = root[r]
        if r == i:
            labels[i] = count
            count += 1
        else:
            labels[i] = labels[r]
    return labels


def _discs(
    points: NDArray[np.intp],
    groups: NDArray[np.intp],
    fg: NDArray[np.bool_],
    dist: NDArray[np.float32],
) -> tuple[NDArray[np.intp], NDArray[np.float64], list[NDArray[np.intp]]]:
    """Centre (rounded mean, on the mask), radius and pixels of each group."""
    order = np.argsort(groups, kind="stable")
    sorted_points = np.ascontiguousarray(points[order])
    bounds = np.flatnonzero(np.diff(groups[order])) + 1
    members = np.split(sorted_points, bounds)
    edges = np.concatenate([[0], bounds, [len(points)]]).astype(np.intp)
    centers, radii = _disc_kernel(sorted_points, edges, fg, dist)
    return centers, radii, members


@njit(cache=True, nogil=True)
def _disc_kernel(
    points: NDArray[np.intp],
    edges: NDArray[np.intp],
    fg: NDArray[np.bool_],
    dist: NDArray[np.float32],
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """:func:`_discs` of the groups ``points[edges[g]:edges[g + 1]]``.

    Integer coordinate sums are exact, so each mean is the correctly rounded quotient, as
    numpy's; the nearest pixel is the first of least squared distance, as ``argmin``.
    """
    g_count = len(edges) - 1
    centers = np.empty((g_count, 2), dtype=np.intp)
    radii = np.empty(g_count, dtype=np.float64)
    for g in range(g_count):
        lo, hi = edges[g], edges[g + 1]
        sr = 0.0
        sc = 0.0
        for i in range(lo, hi):
            sr += points[i, 0]
            sc += points[i, 1]
        mr, mc = sr / (hi - lo), sc / (hi - lo)
        cr, cc = int(np.rint(mr)), int(np.rint(mc))
        if not fg[cr, cc]:
            best = np.inf
            for i in range(lo, hi):
                d = (points[i, 0] - mr) ** 2 + (points[i, 1] - mc) ** 2
                if d < best:
                    best = d
                    cr, cc = points[i, 0], points[i, 1]
        far = 0
        for i in range(lo, hi):
            far = max(far, (points[i, 0] - cr) ** 2 + (points[i, 1] - cc) ** 2)
        centers[g, 0], centers[g, 1] = cr, cc
        radii[g] = max(np.float64(dist[cr, cc]), np.sqrt(np.float64(far)))
    return centers, radii


@njit(cache=True, nogil=True)
def _cut_discs(
    pixels: NDArray[np.intp],
    row_start: NDArray[np.intp],
    centers: NDArray[np.intp],
    radii: NDArray[np.float64],
) -> NDArray[np.intp]:
    """Index of the disc that removes each skeleton pixel (nearest centre), −1 if none.

    A pixel is inside a disc where its distance to the centre is at most the radius (step 4;
    squared, with the 1e-9 of slack a k-d tree's ball query was given); a tie goes to the
    first disc. Only the rows a disc spans are visited, through ``row_start``.
    """
    n_rows = len(row_start) - 1
    owner = np.full(len(pixels), -1, dtype=np.intp)
    best = np.full(len(pixels), np.inf)
    for i in range(len(centers)):
        cr, cc = centers[i, 0], centers[i, 1]
        reach = radii[i] + 1e-9
        reach2 = reach * reach
        span = int(np.floor(reach))
        for r in range(max(cr - span, 0), min(cr + span, n_rows - 1) + 1):
            dr2 = (r - cr) ** 2
            for j in range(row_start[r], row_start[r + 1]):
                d2 = np.float64(dr2 + (pixels[j, 1] - cc) ** 2)
                if d2 <= reach2 and d2 < best[j]:
                    owner[j] = i
                    best[j] = d2
    return owner


@njit(cache=True, nogil=True)
def _touching(nb: NDArray[np.intp], owner: NDArray[np.intp]) -> NDArray[np.intp]:
    """``(K, 2)`` pairs of discs whose removed pixels are 8-neighbours."""
    out = np.empty((nb.size, 2), dtype=np.intp)
    k = 0
    for p in range(nb.shape[0]):
        here = owner[p]
        if here < 0:
            continue
        for j in range(8):
            q = nb[p, j]
            if q >= 0 and owner[q] >= 0 and owner[q] != here:
                out[k, 0], out[k, 1] = here, owner[q]
                k += 1
    return out[:k]


def _row_starts(rows: NDArray[np.intp], n_rows: int) -> NDArray[np.intp]:
    """``(n_rows + 1,)``: where each row's pixels begin in the row-major pixel list."""
    return np.searchsorted(rows, np.arange(n_rows + 1)).astype(np.intp)


@njit(cache=True, nogil=True)
def _neighbour_table(
    pixels: NDArray[np.intp], row_start: NDArray[np.intp]
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``(P, 8)`` index of each pixel's 8-neighbours among ``pixels``, −1 where none, and the
    number of neighbours.

    The pixels are in row-major order, so a pixel's neighbours in a row are found by a
    binary search of that row's columns: no image-sized index array.
    """
    n_rows = len(row_start) - 1
    n = len(pixels)
    nb = np.full((n, 8), -1, dtype=np.intp)
    degree = np.zeros(n, dtype=np.intp)
    for i in range(n):
        r, c = pixels[i, 0], pixels[i, 1]
        for dr in range(-1, 2):
            rr = r + dr
            if rr < 0 or rr >= n_rows:
                continue
            lo, hi = row_start[rr], row_start[rr + 1]
            while lo < hi:  # first pixel of the row at column ≥ c − 1
                mid = (lo + hi) // 2
                if pixels[mid, 1] < c - 1:
                    lo = mid + 1
                else:
                    hi = mid
            end = row_start[rr + 1]
            for dc in range(-1, 2):
                if dr == 0 and dc == 0:
                    continue
                while lo < end and pixels[lo, 1] < c + dc:
                    lo += 1
                if lo < end and pixels[lo, 1] == c + dc:
                    # slot in _OFFSETS order: row by row, the centre left out
                    slot = (dr + 1) * 3 + dc + 1
                    nb[i, slot if slot < 4 else slot - 1] = lo
                    degree[i] += 1
    return nb, degree


def _walk_pieces(
    nb: NDArray[np.intp], keep: NDArray[np.bool_]
) -> list[tuple[NDArray[np.intp], bool]]:
    """Order the kept pixels of every piece (each has at most two kept neighbours) (step 5).

    Strategy: dropping the removed pixels from the neighbour table leaves each kept pixel at
    most two neighbour indices ``a``, ``b``; the walk then only follows "the neighbour that is
    not where I came from". Open pieces start at their first end pixel in row-major order,
    closed ones at their first pixel, so the result depends on nothing but the mask.
    """
    if not keep.any():
        return []
    a_arr, b_arr, degree = _kept_neighbours(nb, keep)
    if (degree[keep] > 2).any():  # cannot happen after the disc cut; guards the walk
        raise AssertionError("a pixel with more than two neighbours survived the disc cut")
    kept = np.flatnonzero(keep)
    starts = np.concatenate([kept[degree[kept] <= 1], kept]).astype(np.intp)
    order, bounds, closed = _walk(a_arr, b_arr, np.ascontiguousarray(keep), starts)
    return [(order[bounds[k] : bounds[k + 1]], bool(closed[k])) for k in range(len(bounds) - 1)]


@njit(cache=True, nogil=True)
def _kept_neighbours(
    nb: NDArray[np.intp], keep: NDArray[np.bool_]
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The largest and second largest kept neighbour index of each pixel (−1 where none),
    and the number of kept neighbours."""
    n = nb.shape[0]
    a_nb = np.full(n, -1, dtype=np.intp)
    b_nb = np.full(n, -1, dtype=np.intp)
    degree = np.zeros(n, dtype=np.intp)
    for p in range(n):
        for j in range(8):
            q = nb[p, j]
            if q < 0 or not keep[q]:
                continue
            degree[p] += 1
            if q > a_nb[p]:
                b_nb[p] = a_nb[p]
                a_nb[p] = q
            elif q > b_nb[p]:
                b_nb[p] = q
    return a_nb, b_nb, degree


@njit(cache=True, nogil=True)
def _walk(
    a_nb: NDArray[np.intp],
    b_nb: NDArray[np.intp],
    keep: NDArray[np.bool_],
    starts: NDArray[np.intp],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """The walk of :func:`_walk_pieces`: pixel order of every piece, its bounds, closedness."""
    n = len(keep)
    seen = ~keep
    order = np.empty(n, dtype=np.intp)
    bounds = np.empty(n + 1, dtype=np.intp)
    closed = np.zeros(n, dtype=np.bool_)
    m = 0
    pieces = 0
    bounds[0] = 0
    for start in starts:
        if seen[start]:
            continue
        first = m
        order[m] = start
        m += 1
        seen[start] = True
        prev, cur = -1, start
        while True:
            nxt = b_nb[cur] if a_nb[cur] == prev else a_nb[cur]
            if nxt < 0:
                break
            if nxt == start:
                closed[pieces] = (m - first) > 2
                break
            if seen[nxt]:
                break
            order[m] = nxt
            m += 1
            seen[nxt] = True
            prev, cur = cur, nxt
        pieces += 1
        bounds[pieces] = m
    return order[:m], bounds[: pieces + 1], closed[:pieces]


def _piece_end_owners(
    pieces: list[tuple[NDArray[np.intp], bool]],
    nb: NDArray[np.intp],
    owner: NDArray[np.intp],
    pixels: NDArray[np.intp],
    centers: NDArray[np.intp],
) -> list[tuple[int | None, int | None]]:
    """The intersection each end of every piece touches, ``None`` if free (step 6).

    An end touches the disc that removed one of its skeleton neighbours; with several such
    discs, the one with the nearest centre (the lowest index on a tie). A one-pixel piece
    has at most two skeleton neighbours, all removed: each gives one of its ends (start the
    nearer), the missing ones are free. Closed pieces have no ends: ``(None, None)``.
    """
    out: list[tuple[int | None, int | None]] = [(None, None)] * len(pieces)
    long = [k for k, (order, closed) in enumerate(pieces) if not closed and len(order) > 1]
    if long and len(centers):
        ends = np.array([(pieces[k][0][0], pieces[k][0][-1]) for k in long], dtype=np.intp)
        found = _nearest_discs(ends.ravel(), nb, owner, pixels, centers).reshape(-1, 2)
        for k, (first, last) in zip(long, found.tolist(), strict=True):
            out[k] = (None if first < 0 else first, None if last < 0 else last)
    for k, (order, closed) in enumerate(pieces):
        if not closed and len(order) == 1:
            out[k] = _single_pixel_owners(int(order[0]), nb, owner, pixels, centers)
    return out


@njit(cache=True, nogil=True)
def _nearest_discs(
    ends: NDArray[np.intp],
    nb: NDArray[np.intp],
    owner: NDArray[np.intp],
    pixels: NDArray[np.intp],
    centers: NDArray[np.intp],
) -> NDArray[np.intp]:
    """For each end pixel, the disc with the nearest centre among those that removed one of
    its neighbours (the lowest index on a tie), −1 if none."""
    out = np.full(len(ends), -1, dtype=np.intp)
    for i in range(len(ends)):
        p = ends[i]
        best = -1
        best_d2 = 0
        for j in range(8):
            q = nb[p, j]
            if q < 0 or owner[q] < 0:
                continue
            o = owner[q]
            d2 = (centers[o, 0] - pixels[p, 0]) ** 2 + (centers[o, 1] - pixels[p, 1]) ** 2
            if best < 0 or d2 < best_d2 or (d2 == best_d2 and o < best):
                best, best_d2 = o, d2
        out[i] = best
    return out


def _single_pixel_owners(
    p: int,
    nb: NDArray[np.intp],
    owner: NDArray[np.intp],
    pixels: NDArray[np.intp],
    centers: NDArray[np.intp],
) -> tuple[int | None, int | None]:
    """:func:`_piece_end_owners` of a one-pixel piece: its removed neighbours' discs, the
    nearest first."""
    near = nb[p][nb[p] >= 0]
    discs = owner[near]
    discs = discs[discs >= 0]
    d2 = ((centers[discs] - pixels[p]) ** 2).sum(axis=1)
    ranked = [int(i) for i in discs[np.argsort(d2, kind="stable")]]
    first = ranked[0] if ranked else None
    second = ranked[1] if len(ranked) > 1 else None
    return first, second
