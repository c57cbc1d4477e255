"""Zhang–Suen thinning [Zha84]_ that visits only the shrinking outline (numba).

:func:`thin` returns exactly what :func:`skimage.morphology.skeletonize` (Zhang's method) returns,
pixel for pixel: the same look-up table of 8-neighbourhoods, the same two sub-iterations, each
deciding on the image as it was when the sub-iteration began. scikit-image scans the whole image
in every sub-iteration, about ``2 × half-width`` scans of ``H × W`` pixels; here each
sub-iteration looks only at *candidates* — foreground pixels with a background 8-neighbour,
since a pixel with none is never removed (its neighbourhood code is 255, class 0) — and the next
candidates are the survivors plus the foreground neighbours of the removed pixels; a survivor
judged by both sub-iterations with its neighbourhood unchanged leaves the list until a neighbour
is removed (it would be kept every time). The work is then proportional to the mask's area, not
to the image's area times the cable width: 3–7× faster than scikit-image on the CVF-DLO masks'
bounding boxes.

References
----------
.. [Zha84] T. Y. Zhang and C. Y. Suen, "A fast parallel algorithm for thinning digital
   patterns", Communications of the ACM 27(3):236–239, 1984.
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
    >>> int(thin(m).sum())
    9
    >>> from skimage.morphology import skeletonize
    >>> bool((thin(m) == skeletonize(m)).all())
    True
    """
    fg = np.asarray(mask)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    padded = np.zeros((fg.shape[0] + 2, fg.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = fg != 0
    _thin(padded, ZHANG_LUT)
    return padded[1:-1, 1:-1].astype(bool)


# bits of a pixel of the working image: foreground, listed as a candidate, judged as it is
_FG: Final = 1
_LISTED: Final = 2
_AGED: Final = 4


@njit(cache=True, nogil=True)
def _code(img: NDArray[np.uint8], p: int, w: int) -> int:
    """8-neighbourhood code of flat pixel ``p`` of an image ``w`` pixels wide."""
    return (
        (img[p - w - 1] & _FG)
        + 2 * (img[p - w] & _FG)
        + 4 * (img[p - w + 1] & _FG)
        + 8 * (img[p + 1] & _FG)
        + 16 * (img[p + w + 1] & _FG)
        + 32 * (img[p + w] & _FG)
        + 64 * (img[p + w - 1] & _FG)
        + 128 * (img[p - 1] & _FG)
    )


@njit(cache=True, nogil=True)
def _thin(image: NDArray[np.uint8], lut: NDArray[np.uint8]) -> None:
    """Thin ``image`` (0/1, one background pixel of margin) in place.

    A candidate kept by both sub-iterations with its neighbourhood unchanged is kept by every
    later one until a neighbour is removed, so it leaves the list then (:data:`_AGED`: judged
    once since its neighbourhood last changed) and comes back with that neighbour's removal:
    the same removals as judging it every time. The bookkeeping lives in the image's own
    spare bits (no image-sized side arrays to allocate and zero), and the loops are branch
    free where the outcome is unpredictable.
    """
    h, w = image.shape
    img = image.ravel()
    n_fg = 0
    for p in range(img.size):
        n_fg += img[p]
    # + 1: the branch-free loops write one slot past the last listed pixel
    cand = np.empty(n_fg + 1, dtype=np.int32)
    n = 0
    for r in range(1, h - 1):
        row = r * w
        for c in range(1, w - 1):
            p = row + c
            if img[p] and _code(img, p, w) != 255:
                cand[n] = p
                img[p] = _FG | _LISTED
                n += 1
    dele = np.empty(n_fg + 1, dtype=np.int32)
    nxt = np.empty(n_fg + 1, dtype=np.int32)
    removed_any = True
    while removed_any:
        removed_any = False
        for bit in (1, 2):  # the LUT's bit of the first, then the second sub-iteration
            # decide on the image as it is now (scikit-image's "cleaned copy" semantics)
            k = 0
            for i in range(n):
                p = cand[i]
                dele[k] = p
                k += (lut[_code(img, p, w)] & bit) != 0
            if k == 0:
                continue
            removed_any = True
            for i in range(k):
                img[dele[i]] = 0
            # next candidates: survivors not yet judged by both sub-iterations as they are,
            # then the foreground neighbours of the removals (their neighbourhood changed)
            m = 0
            for i in range(n):
                p = cand[i]
                v = img[p]  # 0 if removed, else listed
                keep = v & ~(v >> 2) & _FG  # on the foreground and not aged
                img[p] = (_FG | _AGED | (keep << 1)) * (v & _FG)  # kept: listed; else not
                nxt[m] = p
                m += keep
            for i in range(k):
                p = dele[i]
                for q in (p - w - 1, p - w, p - w + 1, p - 1, p + 1, p + w - 1, p + w, p + w + 1):
                    v = img[q]
                    on = v & _FG
                    img[q] = (_FG | _LISTED) * on  # listed, not aged: its neighbour went
                    nxt[m] = q
                    m += on & ~(v >> 1)
            cand, nxt = nxt, cand
            n = m
    for p in range(img.size):
        img[p] &= _FG
