"""Skeleton → paths, intersections and path ends: [CVF-DLO]_ §III-A, Eq. 1.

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
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.dlo._skeleton_kernels import (
    merge_intersections,
    neighbour_table,
    piece_end_owners,
    row_starts,
    walk_pieces,
)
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
        """Whether the end is a free end of a cable (touches no intersection).

        Returns
        -------
        bool
        """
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
        """Number of path ends at the intersection.

        Returns
        -------
        int
        """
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
        """``(H, W)`` of the mask.

        Returns
        -------
        (int, int)
        """
        return (int(self.mask.shape[0]), int(self.mask.shape[1]))

    @property
    def ends(self) -> tuple[PathEnd, ...]:
        """Every path end, path by path (start, then end).

        Returns
        -------
        tuple of PathEnd
        """
        return tuple(end for path in self.paths for end in path.ends)

    @property
    def free_ends(self) -> tuple[PathEnd, ...]:
        """The ends touching no intersection: the free ends of cables.

        Returns
        -------
        tuple of PathEnd
        """
        return tuple(end for end in self.ends if end.intersection is None)

    def iter_path_pixels(self) -> Iterator[tuple[int, NDArray[np.intp]]]:
        """Yield ``(path index, pixels)`` for every path.

        Yields
        ------
        (int, (N, 2) ndarray of intp)
        """
        for path in self.paths:
            yield path.index, path.pixels

    def path_labels(self) -> NDArray[np.int32]:
        """``(H, W)`` image: ``i + 1`` on the pixels of path ``i``, 0 elsewhere.

        Returns
        -------
        (H, W) ndarray of int32
        """
        labels = np.zeros(self.shape, dtype=np.int32)
        for path in self.paths:
            labels[path.pixels[:, 0], path.pixels[:, 1]] = path.index + 1
        return labels


def merge_distance(shape: tuple[int, ...]) -> int:
    """``KS = max(W, H) // 200`` of §III-A: intersection pixels closer than it are merged.

    Parameters
    ----------
    shape : tuple of int
        ``(H, W, ...)`` of the mask.

    Returns
    -------
    int
        ``KS`` in pixels.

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
       :func:`perception.image.thinning.thin` (the same pixels, visiting only the outline;
       the thinning of [Zha84]_ as scikit-image implements it: one pixel wide, 8-connected,
       no redundant corner pixels, so a pixel of class > 12 is a real branching of the
       skeleton; the paper follows FASTDLO and thins with its reference [31]).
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

    pixels = _skeleton_pixels(skel)
    row_start = row_starts(pixels[:, 0], skel.shape[0])
    nb, degree = neighbour_table(pixels, row_start)
    # Eq. 1: M_sk ⊗ K = 10 on the pixel itself + 1 per 8-neighbour on the skeleton
    full_cls[pixels[:, 0] + r0, pixels[:, 1] + c0] = ISOLATED + degree

    centers, radii, members, owner = merge_intersections(
        pixels,
        row_start,
        nb,
        degree > PATH_PIXEL - ISOLATED,
        sub,
        dist,
        ks=ks,
        merge_touching=merge_touching,
    )
    pieces = walk_pieces(nb, owner < 0)
    owners = piece_end_owners(pieces, nb, owner, pixels, centers)
    offset = np.array([r0, c0], dtype=np.intp)
    paths, by_intersection = _paths(pieces, owners, pixels, offset, len(centers), min_spur_length)
    intersections = _intersections(centers, radii, members, by_intersection, offset)

    full_skel[r0:r1, c0:c1] = skel
    full_dist[r0:r1, c0:c1] = dist
    return _freeze(fg, full_skel, full_cls, full_dist, paths, intersections, ks)


def _skeleton_pixels(skel: NDArray[np.bool_]) -> NDArray[np.intp]:
    """``(P, 2)`` ``(row, col)`` of the skeleton pixels in row-major order."""
    found = cv2.findNonZero(skel.view(np.uint8))  # (x, y) in row-major order, as argwhere
    if found is None:
        return np.empty((0, 2), np.intp)
    return found.reshape(-1, 2)[:, ::-1].astype(np.intp)


def _paths(
    pieces: list[tuple[NDArray[np.intp], bool]],
    owners: list[tuple[int | None, int | None]],
    pixels: NDArray[np.intp],
    offset: NDArray[np.intp],
    n_intersections: int,
    min_spur_length: int,
) -> tuple[tuple[Path, ...], list[list[PathEnd]]]:
    """The walked pieces as paths (spurs dropped), and the ends at each intersection."""
    paths: list[Path] = []
    by_intersection: list[list[PathEnd]] = [[] for _ in range(n_intersections)]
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
    return tuple(paths), by_intersection


def _intersections(
    centers: NDArray[np.intp],
    radii: NDArray[np.float64],
    members: list[NDArray[np.intp]],
    by_intersection: list[list[PathEnd]],
    offset: NDArray[np.intp],
) -> tuple[Intersection, ...]:
    """The merged intersection pixels with their discs, in image coordinates."""
    r0, c0 = int(offset[0]), int(offset[1])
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
    return tuple(intersections)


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
