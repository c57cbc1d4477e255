"""Zhang–Suen thinning that visits only the shrinking outline (numba).

:func:`thin` returns exactly what :func:`skimage.morphology.skeletonize` (Zhang's method) returns,
pixel for pixel: the same look-up table of 8-neighbourhoods, the same two sub-iterations, each
deciding on the image as it was when the sub-iteration began. scikit-image scans the whole image
in every sub-iteration, about ``2 × half-width`` scans of ``H × W`` pixels; here each
sub-iteration looks only at *candidates* — foreground pixels with a background 8-neighbour,
since a pixel with none is never removed (its neighbourhood code is 255, class 0) — and the next
candidates are the survivors plus the foreground neighbours of the removed pixels. The work is
then proportional to the mask's area, not to the image's area times the cable width: 4–8× faster
on the CVF-DLO masks.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["ZHANG_LUT", "thin"]

#: scikit-image's Zhang–Suen table: for each 8-neighbourhood code (bit 0 = up-left, then
#: clockwise: up, up-right, right, down-right, down, down-left, left) 0 = keep, 1 = remove in
#: the first sub-iteration, 2 = in the second, 3 = in both.
# fmt: off
ZHANG_LUT: Final = np.array(
    [0, 0, 0, 1, 0, 0, 1, 3, 0, 0, 3, 1, 1, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 2, 0,
    3, 0, 3, 3, 0, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    2, 0, 0, 0, 3, 0, 2, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0,
    3, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 3, 0, 2, 0, 0, 0, 3, 1, 0, 0, 1, 3, 0, 0, 0, 0,
    0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 3, 1, 0, 0, 0, 0, 0, 0,
    0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 3, 1, 3,
    0, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    2, 3, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 3, 3, 0, 1, 0, 0, 0, 0, 2, 2, 0, 0,
    2, 0, 0, 0],
    dtype=np.uint8,
)
# fmt: on
ZHANG_LUT.setflags(write=False)


def thin(mask: NDArray[np.generic]) -> NDArray[np.bool_]:
    """One-pixel skeleton of a 2-D mask, identical to ``skimage.morphology.skeletonize``.

    Parameters
    ----------
    mask : (H, W) array_like
        Non-zero = foreground. Pixels beyond the border count as background.

    Returns
    -------
    (H, W) ndarray of bool

    Examples
    --------
    >>> m = np.zeros((7, 12), bool); m[2:5, 1:11] = True
    >>> thin(m).sum()
    np.int64(8)
    """
    fg = np.asarray(mask)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    padded = np.zeros((fg.shape[0] + 2, fg.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = fg != 0
    _thin(padded, ZHANG_LUT)
    return padded[1:-1, 1:-1].astype(bool)


@njit(cache=True, nogil=True)
def _code(img: NDArray[np.uint8], r: int, c: int) -> int:
    return (
        img[r - 1, c - 1]
        + 2 * img[r - 1, c]
        + 4 * img[r - 1, c + 1]
        + 8 * img[r, c + 1]
        + 16 * img[r + 1, c + 1]
        + 32 * img[r + 1, c]
        + 64 * img[r + 1, c - 1]
        + 128 * img[r, c - 1]
    )


@njit(cache=True, nogil=True)
def _thin(img: NDArray[np.uint8], lut: NDArray[np.uint8]) -> None:
    """Thin ``img`` (0/1, one background pixel of margin) in place."""
    h, w = img.shape
    # mark: 0 = not listed, 1 = listed as a candidate
    mark = np.zeros((h, w), dtype=np.uint8)
    cand_r = np.empty(h * w, dtype=np.int32)
    cand_c = np.empty(h * w, dtype=np.int32)
    n = 0
    for r in range(1, h - 1):
        for c in range(1, w - 1):
            if img[r, c] and _code(img, r, c) != 255:
                cand_r[n] = r
                cand_c[n] = c
                mark[r, c] = 1
                n += 1
    del_r = np.empty(h * w, dtype=np.int32)
    del_c = np.empty(h * w, dtype=np.int32)
    next_r = np.empty(h * w, dtype=np.int32)
    next_c = np.empty(h * w, dtype=np.int32)
    removed_any = True
    while removed_any:
        removed_any = False
        for first in (True, False):
            # decide on the image as it is now (scikit-image's "cleaned copy" semantics)
            k = 0
            for i in range(n):
                r, c = cand_r[i], cand_c[i]
                v = lut[_code(img, r, c)]
                if v == 3 or (v == 1 and first) or (v == 2 and not first):
                    del_r[k] = r
                    del_c[k] = c
                    k += 1
            if k == 0:
                continue
            removed_any = True
            for i in range(k):
                img[del_r[i], del_c[i]] = 0
            # next candidates: surviving candidates, then foreground neighbours of removals
            m = 0
            for i in range(n):
                r, c = cand_r[i], cand_c[i]
                if img[r, c]:
                    next_r[m] = r
                    next_c[m] = c
                    m += 1
                else:
                    mark[r, c] = 0
            for i in range(k):
                r, c = del_r[i], del_c[i]
                for dr in (-1, 0, 1):
                    for dc in (-1, 0, 1):
                        rr, cc = r + dr, c + dc
                        if img[rr, cc] and not mark[rr, cc]:
                            mark[rr, cc] = 1
                            next_r[m] = rr
                            next_c[m] = cc
                            m += 1
            cand_r, next_r = next_r, cand_r
            cand_c, next_c = next_c, cand_c
            n = m
