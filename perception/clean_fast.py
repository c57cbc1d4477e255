""":func:`perception.masks.clean_mask` with its default sizes, by capped flood fills (numba).

``clean_mask`` labels every connected component of the background and then of the foreground
(two full passes of OpenCV's labelling), although only components of at most 16 (holes) and
31 pixels (specks) change anything. Here a flood fill starts from each not yet visited pixel
and stops as soon as its component is known to be large: more pixels than the limit, a pixel
already known to belong to a large component, or (for holes) the image border. Large
components are therefore only entered a few pixels deep from each start, and a start is only
made from background pixels next to the foreground (a hole is enclosed by foreground, so each
hole has such a pixel). The result is the same mask, pixel for pixel (checked on every
development mask in the tests' data and on perturbed copies).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from perception.masks import MAX_HOLE_AREA, MIN_AREA

__all__ = ["clean_mask_fast"]

_SMALL = 1  # state: a pixel of a component found small
_LARGE = 2  # state: a pixel of a component found large


def clean_mask_fast(mask: NDArray[np.generic]) -> NDArray[np.bool_]:
    """The same as ``clean_mask(mask)`` (16 px holes filled, specks under 32 px removed)."""
    fg = np.ascontiguousarray(np.asarray(mask) != 0, dtype=np.uint8)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    if fg.any():
        _fill_holes(fg, MAX_HOLE_AREA)
        _drop_specks(fg, MIN_AREA - 1)
    return fg.astype(bool)


@njit(cache=True, nogil=True)
def _fill_holes(fg: NDArray[np.uint8], max_area: int) -> None:
    """Fill 4-connected background components of ≤ max_area px off the border, in place."""
    h, w = fg.shape
    state = np.zeros((h, w), dtype=np.uint8)
    stack = np.empty(max_area + 1, dtype=np.int64)
    seen = np.empty(max_area + 1, dtype=np.int64)
    dr = (-1, 1, 0, 0)
    dc = (0, 0, -1, 1)
    for r in range(h):
        for c in range(w):
            if fg[r, c] or state[r, c]:
                continue
            # start only next to the foreground: every hole has such a pixel
            near = False
            for k in range(4):
                rr, cc = r + dr[k], c + dc[k]
                if 0 <= rr < h and 0 <= cc < w and fg[rr, cc]:
                    near = True
            if not near:
                continue
            n_seen = 0
            top = 0
            large = False
            stack[top] = r * w + c
            top += 1
            state[r, c] = _SMALL
            seen[n_seen] = r * w + c
            n_seen += 1
            while top > 0 and not large:
                top -= 1
                p = stack[top]
                pr, pc = p // w, p % w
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
                        seen[n_seen] = rr * w + cc
                        n_seen += 1
                        stack[top] = rr * w + cc
                        top += 1
            for i in range(n_seen):
                p = seen[i]
                if large:
                    state[p // w, p % w] = _LARGE
                else:
                    fg[p // w, p % w] = 1


@njit(cache=True, nogil=True)
def _drop_specks(fg: NDArray[np.uint8], max_area: int) -> None:
    """Remove 8-connected foreground components of ≤ max_area px, in place."""
    h, w = fg.shape
    state = np.zeros((h, w), dtype=np.uint8)
    stack = np.empty(max_area + 1, dtype=np.int64)
    seen = np.empty(max_area + 1, dtype=np.int64)
    for r in range(h):
        for c in range(w):
            if not fg[r, c] or state[r, c]:
                continue
            n_seen = 0
            top = 0
            large = False
            stack[top] = r * w + c
            top += 1
            state[r, c] = _SMALL
            seen[n_seen] = r * w + c
            n_seen += 1
            while top > 0 and not large:
                top -= 1
                p = stack[top]
                pr, pc = p // w, p % w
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
                                seen[n_seen] = rr * w + cc
                                n_seen += 1
                                stack[top] = rr * w + cc
                                top += 1
                        if large:
                            break
                    if large:
                        break
            for i in range(n_seen):
                p = seen[i]
                if large:
                    state[p // w, p % w] = _LARGE
                else:
                    fg[p // w, p % w] = 0
