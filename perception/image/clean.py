""":func:`perception.image.masks.clean_mask` by capped flood fills (numba).

``clean_mask`` labels every connected component of the background and then of the foreground
(two full passes of OpenCV's labelling), although only components of at most ``max_hole_area``
(holes, default 16) and ``min_area`` − 1 pixels (specks, default 31) change anything. Here a
flood fill starts from each not yet visited pixel and stops as soon as its component is known
to be large: more pixels than the limit, a pixel
already known to belong to a large component, or (for holes) the image border. Large
components are therefore only entered a few pixels deep from each start. A hole fill starts
only at a background pixel whose left neighbour is foreground (the leftmost pixel of each row of
a hole is one), and a speck search not at all from a pixel next to one already found large,
which settles most of a large component in the raster scan itself. The result is the same mask,
pixel for pixel (checked on every development mask in the tests' data and on perturbed copies).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from perception.image.masks import MAX_HOLE_AREA, MIN_AREA

__all__ = ["clean_mask_fast"]

_SMALL = 1  # state: a pixel of a component found small
_LARGE = 2  # state: a pixel of a component found large


def clean_mask_fast(
    mask: NDArray[np.generic], *, max_hole_area: int = MAX_HOLE_AREA, min_area: int = MIN_AREA
) -> NDArray[np.bool_]:
    """The same as ``clean_mask(mask, max_hole_area=..., min_area=...)``, pixel for pixel.

    Parameters
    ----------
    mask : (H, W) array_like
        Non-zero = foreground.
    max_hole_area, min_area : int, optional
        As in :func:`perception.image.masks.clean_mask` (``0`` disables each).

    Returns
    -------
    (H, W) ndarray of bool
        A new array.
    """
    if max_hole_area < 0 or min_area < 0:
        raise ValueError(
            f"max_hole_area and min_area must be ≥ 0, got {max_hole_area!r}, {min_area!r}"
        )
    fg = np.ascontiguousarray(np.asarray(mask) != 0, dtype=np.uint8)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    if fg.any():
        if max_hole_area > 0:
            _fill_holes(fg, max_hole_area)
        if min_area > 1:
            _drop_specks(fg, min_area - 1)
    return fg.view(np.bool_)  # 0/1 bytes: a valid bool array, no copy


@njit(cache=True, nogil=True)
def _fill_holes(fg: NDArray[np.uint8], max_area: int) -> None:
    """Fill 4-connected background components of ≤ max_area px off the border, in place.

    A fill starts only at a background pixel whose left neighbour is foreground: the leftmost
    pixel of each row of a hole is one (its left neighbour is not in the hole, and a
    background one would be), filling only adds foreground, and which pixel a component is
    entered from does not change whether it is found small.
    """
    h, w = fg.shape
    state = np.zeros((h, w), dtype=np.uint8)
    stack_r = np.empty(max_area + 1, dtype=np.int64)
    stack_c = np.empty(max_area + 1, dtype=np.int64)
    seen_r = np.empty(max_area + 1, dtype=np.int64)
    seen_c = np.empty(max_area + 1, dtype=np.int64)
    dr = (-1, 1, 0, 0)
    dc = (0, 0, -1, 1)
    for r in range(1, h - 1):  # a component touching the border is no hole
        for c in range(1, w - 1):
            if fg[r, c] or not fg[r, c - 1] or state[r, c]:
                continue
            n_seen = 0
            top = 0
            large = False
            stack_r[0], stack_c[0] = r, c
            top = 1
            state[r, c] = _SMALL
            seen_r[0], seen_c[0] = r, c
            n_seen = 1
            while top > 0 and not large:
                top -= 1
                pr, pc = stack_r[top], stack_c[top]
                if pr == 0 or pc == 0 or pr == h - 1 or pc == w - 1:
                    large = True
                    break
                for k in range(4):
                    rr, cc = pr + dr[k], pc + dc[k]
                    if fg[rr, cc]:
                        continue
                    if state[rr, cc] == _LARGE:
                        large = True
                        break
                    if state[rr, cc] == 0:
                        if n_seen == max_area:
                            large = True
                            break
                        state[rr, cc] = _SMALL
                        seen_r[n_seen], seen_c[n_seen] = rr, cc
                        n_seen += 1
                        stack_r[top], stack_c[top] = rr, cc
                        top += 1
            for i in range(n_seen):
                if large:
                    state[seen_r[i], seen_c[i]] = _LARGE
                else:
                    fg[seen_r[i], seen_c[i]] = 1


@njit(cache=True, nogil=True)
def _drop_specks(fg: NDArray[np.uint8], max_area: int) -> None:
    """Remove 8-connected foreground components of ≤ max_area px, in place.

    A pixel next to a pixel already found large (left, or in the row above) is large
    without a fill: the raster scan reaches most of a large component that way.
    """
    h, w = fg.shape
    state = np.zeros((h, w), dtype=np.uint8)
    stack_r = np.empty(max_area + 1, dtype=np.int64)
    stack_c = np.empty(max_area + 1, dtype=np.int64)
    seen_r = np.empty(max_area + 1, dtype=np.int64)
    seen_c = np.empty(max_area + 1, dtype=np.int64)
    for r in range(h):
        for c in range(w):
            if not fg[r, c] or state[r, c]:
                continue
            if (c > 0 and state[r, c - 1] == _LARGE) or (
                r > 0
                and (
                    state[r - 1, c] == _LARGE
                    or (c > 0 and state[r - 1, c - 1] == _LARGE)
                    or (c < w - 1 and state[r - 1, c + 1] == _LARGE)
                )
            ):
                state[r, c] = _LARGE
                continue
            n_seen = 0
            top = 0
            large = False
            stack_r[0], stack_c[0] = r, c
            top = 1
            state[r, c] = _SMALL
            seen_r[0], seen_c[0] = r, c
            n_seen = 1
            while top > 0 and not large:
                top -= 1
                pr, pc = stack_r[top], stack_c[top]
                for dr in (-1, 0, 1):
                    rr = pr + dr
                    if rr < 0 or rr >= h:
                        continue
                    for dc in (-1, 0, 1):
                        cc = pc + dc
                        if cc < 0 or cc >= w or not fg[rr, cc]:
                            continue
                        if state[rr, cc] == _LARGE:
                            large = True
                        elif state[rr, cc] == 0:
                            if n_seen == max_area:
                                large = True
                            else:
                                state[rr, cc] = _SMALL
                                seen_r[n_seen], seen_c[n_seen] = rr, cc
                                n_seen += 1
                                stack_r[top], stack_c[top] = rr, cc
                                top += 1
                        if large:
                            break
                    if large:
                        break
            for i in range(n_seen):
                if large:
                    state[seen_r[i], seen_c[i]] = _LARGE
                else:
                    fg[seen_r[i], seen_c[i]] = 0
