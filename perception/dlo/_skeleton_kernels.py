"""The skeleton as a list of pixels: the numba loops behind ``skeletonize_mask``.

After the thinning, the skeleton is a list of its P pixels in row-major order with a (P, 8)
neighbour table found by binary search within each row (no image-sized index); the merging of
intersection pixels and the disc cut (steps 3–4 of [CVF-DLO]_ §III-A as
:func:`~perception.dlo.skeleton.skeletonize_mask` lists them), the walk of each remaining piece
(step 5) and the intersection each end touches (step 6) are loops over that list, O(P log P) at
most. Every function assumes valid input; ``tests/perception/test_kernels.py`` checks each loop
against its plain numpy / scipy definition.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = [
    "OFFSETS",
    "components",
    "cut_discs",
    "merge_intersections",
    "neighbour_table",
    "piece_end_owners",
    "row_starts",
    "walk_pieces",
]

#: The 8 neighbour offsets (row, col), in the order of the neighbour table's columns.
OFFSETS: Final = np.array(
    [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.intp
)


def merge_intersections(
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

    Parameters
    ----------
    pixels : (P, 2) ndarray of intp
        The skeleton pixels ``(row, col)`` in row-major order (box coordinates).
    row_start : (n_rows + 1,) ndarray of intp
        :func:`row_starts` of ``pixels``.
    nb : (P, 8) ndarray of intp
        :func:`neighbour_table` of ``pixels``.
    is_inter : (P,) ndarray of bool
        The intersection pixels (class > 12).
    fg : (h, w) ndarray of bool
        The mask's box.
    dist : (h, w) ndarray of float32
        Its distance to the background.
    ks : int
        ``KS``, px: intersection pixels closer than it are one intersection.
    merge_touching : bool
        Also merge discs whose removed pixels are 8-neighbours, until none are.

    Returns
    -------
    centers : (K, 2) ndarray of intp
    radii : (K,) ndarray of float64
    members : list of (M, 2) ndarray of intp
        The intersection pixels of each disc.
    owner : (P,) ndarray of intp
    """
    points = pixels[is_inter]
    n = len(points)
    if n == 0:
        return np.zeros((0, 2), np.intp), np.zeros(0), [], np.full(len(pixels), -1, np.intp)
    # pixels closer than KS (or 8-neighbours) are one intersection: single linkage
    reach = max(ks - 1e-9, 1.5)
    pairs = cKDTree(points).query_pairs(reach, output_type="ndarray")
    groups = components(n, pairs)
    while True:
        centers, radii, members = _discs(points, groups, fg, dist)
        owner = cut_discs(pixels, row_start, centers, radii)
        if not merge_touching or len(centers) < 2:
            return centers, radii, members, owner
        # two discs whose removed pixels are 8-neighbours leave no path between them: the
        # skeleton runs from one straight into the other, so they are one intersection
        touch = _touching(nb, owner)
        if len(touch) == 0:
            return centers, radii, members, owner
        merged = components(len(centers), touch)
        groups = merged[groups]


def components(n: int, pairs: NDArray[np.intp]) -> NDArray[np.intp]:
    """Connected-component label (0, 1, … in order of first node) of ``n`` linked nodes.

    Parameters
    ----------
    n : int
        Number of nodes.
    pairs : (K, 2) array_like of int
        The links.

    Returns
    -------
    (n,) ndarray of intp
    """
    if len(pairs) == 0:
        return np.arange(n, dtype=np.intp)
    return _union_find(n, np.ascontiguousarray(pairs, dtype=np.intp))


@njit(cache=True, nogil=True)
def _union_find(n: int, pairs: NDArray[np.intp]) -> NDArray[np.intp]:
    """:func:`components` by union–find, each set rooted at its smallest node."""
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
def cut_discs(
    pixels: NDArray[np.intp],
    row_start: NDArray[np.intp],
    centers: NDArray[np.intp],
    radii: NDArray[np.float64],
) -> NDArray[np.intp]:
    """Index of the disc that removes each skeleton pixel (nearest centre), −1 if none.

    A pixel is inside a disc where its distance to the centre is at most the radius (step 4;
    squared, with the 1e-9 of slack a k-d tree's ball query was given); a tie goes to the
    first disc. Only the rows a disc spans are visited, through ``row_start``.

    Parameters
    ----------
    pixels : (P, 2) ndarray of intp
        Skeleton pixels in row-major order.
    row_start : (n_rows + 1,) ndarray of intp
        :func:`row_starts` of ``pixels``.
    centers : (K, 2) ndarray of intp
    radii : (K,) ndarray of float64

    Returns
    -------
    (P,) ndarray of intp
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


def row_starts(rows: NDArray[np.intp], n_rows: int) -> NDArray[np.intp]:
    """``(n_rows + 1,)``: where each row's pixels begin in the row-major pixel list.

    Parameters
    ----------
    rows : (P,) ndarray of intp
        The row of each pixel, ascending.
    n_rows : int
        Rows of the image.

    Returns
    -------
    (n_rows + 1,) ndarray of intp
    """
    return np.searchsorted(rows, np.arange(n_rows + 1)).astype(np.intp)


@njit(cache=True, nogil=True)
def neighbour_table(
    pixels: NDArray[np.intp], row_start: NDArray[np.intp]
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """``(P, 8)`` index of each pixel's 8-neighbours among ``pixels``, −1 where none, and the
    number of neighbours.

    The pixels are in row-major order, so a pixel's neighbours in a row are found by a
    binary search of that row's columns: no image-sized index array.

    Parameters
    ----------
    pixels : (P, 2) ndarray of intp
        ``(row, col)`` in row-major order.
    row_start : (n_rows + 1,) ndarray of intp
        :func:`row_starts` of ``pixels``.

    Returns
    -------
    nb : (P, 8) ndarray of intp
        Columns in :data:`OFFSETS` order.
    degree : (P,) ndarray of intp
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
                    # slot in OFFSETS order: row by row, the centre left out
                    slot = (dr + 1) * 3 + dc + 1
                    nb[i, slot if slot < 4 else slot - 1] = lo
                    degree[i] += 1
    return nb, degree


def walk_pieces(
    nb: NDArray[np.intp], keep: NDArray[np.bool_]
) -> list[tuple[NDArray[np.intp], bool]]:
    """Order the kept pixels of every piece (each has at most two kept neighbours) (step 5).

    Strategy: dropping the removed pixels from the neighbour table leaves each kept pixel at
    most two neighbour indices ``a``, ``b``; the walk then only follows "the neighbour that is
    not where I came from". Open pieces start at their first end pixel in row-major order,
    closed ones at their first pixel, so the result depends on nothing but the mask.

    Parameters
    ----------
    nb : (P, 8) ndarray of intp
        :func:`neighbour_table` of the skeleton pixels.
    keep : (P,) ndarray of bool
        The pixels the disc cut left.

    Returns
    -------
    list of ((N,) ndarray of intp, bool)
        Each piece's pixel indices in walking order, and whether it is closed.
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
    """The walk of :func:`walk_pieces`: pixel order of every piece, its bounds, closedness."""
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


def piece_end_owners(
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

    Parameters
    ----------
    pieces : list of ((N,) ndarray of intp, bool)
        From :func:`walk_pieces`.
    nb : (P, 8) ndarray of intp
    owner : (P,) ndarray of intp
        The disc that removed each pixel, −1 if none (:func:`cut_discs`).
    pixels : (P, 2) ndarray of intp
    centers : (K, 2) ndarray of intp

    Returns
    -------
    list of (int or None, int or None)
        The disc at the start and at the end of each piece.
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
    """:func:`piece_end_owners` of a one-pixel piece: its removed neighbours' discs, the
    nearest first."""
    near = nb[p][nb[p] >= 0]
    discs = owner[near]
    discs = discs[discs >= 0]
    d2 = ((centers[discs] - pixels[p]) ** 2).sum(axis=1)
    ranked = [int(i) for i in discs[np.argsort(d2, kind="stable")]]
    first = ranked[0] if ranked else None
    second = ranked[1] if len(ranked) > 1 else None
    return first, second
