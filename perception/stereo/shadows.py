"""Shadows on the table: pixels that background subtraction takes for harness, and are not.

A harness under a lamp casts a shadow on the table beside itself. Background subtraction
([Topo23]_ Eq. 2) marks every pixel that differs from the empty table, so the shadow's fringe
widens the mask, runs a leaf's tip on past its end and can join two cables into one junction
(Loom's synthesizer with ``shadows=0.5``: the paper's harness right in 80 % of samples against
100 % without). A shadow pixel is told apart by two things, both needed:

* **It looks like the table, darker.** Its chromaticity (r, g, b over their sum) is the
  background's within :data:`MAX_CHROMA`, and its brightness is :data:`DARKEST`–
  :data:`LIGHTEST` of the background's: a shadow takes light away and leaves the colour
  ([Hor99]_'s brightness and chromaticity distortion).
* **It lies on the table.** Its disparity is the table plane's within :data:`TABLE_SIGMAS`
  of the plane fit's scatter. A camera sees a plane as disparity affine in the pixel
  coordinates, fitted to the pixels well away from the mask. A dark grey cable looks like a
  shadow of a grey table by its colour, but its body stands a diameter above the table.
  Where the table's disparity scatters by more than :data:`MAX_TABLE_SIGMA`, a thin wire is
  within the scatter too, and nothing is taken for shadow.

The silhouette's edge band of a cable is at the table's disparity too (the disparity there is
the table's, or a blend), so a dark cable's outermost pixel may go; the mask is closed again
by :func:`perception.image.masks.clean_mask`, which fills the holes that leaves.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [Hor99] T. Horprasert, D. Harwood and L. S. Davis, "A statistical approach for real-time
   robust background subtraction and shadow detection", ICCV Frame-Rate Workshop, 1999.
"""

from __future__ import annotations

from typing import Final, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DARKEST",
    "LIGHTEST",
    "MAX_CHROMA",
    "MAX_TABLE_SIGMA",
    "TABLE_SIGMAS",
    "TablePlane",
    "table_plane",
    "table_shadows",
]

#: Largest L1 distance of a shadow pixel's chromaticity from the background's (sum of three
#: shares; a coloured cable on a grey table differs by 0.2 or more, sensor noise by 0.01).
MAX_CHROMA: Final[float] = 0.06
#: A shadow keeps this share of the table's brightness at least (a black cable keeps less) ...
DARKEST: Final[float] = 0.35
#: ... and at most (what is darker by less is no change background subtraction marks).
LIGHTEST: Final[float] = 0.95
#: Within this many standard deviations of the table plane's disparity, a pixel is on it.
TABLE_SIGMAS: Final[float] = 3.0
#: The most scatter (px) of the table's disparity about its plane at which the depth can tell
#: a thin wire from the table: a 2 mm wire at 1.4 m stands 0.5–0.7 px of disparity above it
#: (Loom's synthesizer: 0.25 px of noise measured 0.25 here; with 1 px of noise the rule took
#: wires for shadow and movo fell from 75 to 50 % right).
MAX_TABLE_SIGMA: Final[float] = 0.35
#: Points of table (at least) for the plane fit, one per _GRID × _GRID block, taken at least
#: _AWAY_PX from the mask.
_MIN_TABLE_PIXELS: Final = 200

_GRID: Final = 8
_AWAY_PX: Final = 15

#: The table's disparity ``a · col + b · row + c`` as ``(a, b, c)`` and its scatter (px), or
#: ``None`` where too little table is seen (:func:`table_plane`).
TablePlane = tuple[NDArray[np.float64], float] | None


def table_shadows(
    mask: NDArray[np.bool_],
    image: NDArray[np.uint8],
    background: NDArray[np.uint8],
    disparity: NDArray[np.float32],
    *,
    table: TablePlane | Literal["fit"] = "fit",
) -> NDArray[np.bool_]:
    """The pixels of ``mask`` that are the table in shadow (module notes).

    Parameters
    ----------
    mask : (H, W) ndarray of bool
        Background subtraction's mask.
    image, background : (H, W, 3) ndarray of uint8
        The picture and the empty table (BGR).
    disparity : (H, W) ndarray of float32
        Pixels; NaN where invalid.
    table : TablePlane or "fit", optional
        :func:`table_plane` of ``mask`` and ``disparity`` where the caller has it already;
        ``"fit"`` (default) fits it here.

    Returns
    -------
    (H, W) ndarray of bool
        True where ``mask`` holds a shadow; all False where too little table is seen to fit
        its plane.
    """
    out = np.zeros(mask.shape, dtype=bool)
    rows, cols = np.nonzero(mask)
    fit = table_plane(mask, disparity) if isinstance(table, str) else table
    if fit is None or rows.size == 0:
        return out
    coef, sigma = fit
    if sigma > MAX_TABLE_SIGMA:
        return out  # the depth cannot tell a thin wire from the table: nothing is shadow
    predicted = coef[0] * cols + coef[1] * rows + coef[2]
    with np.errstate(invalid="ignore"):  # NaN disparity: not on the table
        on_table = np.abs(disparity[rows, cols] - predicted) <= TABLE_SIGMAS * sigma
    rows, cols = rows[on_table], cols[on_table]  # the colour test only where it can matter
    img = image[rows, cols].astype(np.float32) + 1.0
    bg = background[rows, cols].astype(np.float32) + 1.0
    img_sum, bg_sum = img.sum(axis=1), bg.sum(axis=1)
    chroma = np.abs(img / img_sum[:, None] - bg / bg_sum[:, None]).sum(axis=1)
    brightness = img_sum / bg_sum
    shadow = (chroma <= MAX_CHROMA) & (brightness >= DARKEST) & (brightness <= LIGHTEST)
    out[rows[shadow], cols[shadow]] = True
    return out


def table_plane(mask: NDArray[np.bool_], disparity: NDArray[np.float32]) -> TablePlane:
    """The table's disparity ``a · col + b · row + c`` as ``(a, b, c)`` and its scatter
    (a robust σ, px), or ``None`` where too little table is seen.

    Fitted to the pixels well away from ``mask`` (what lies on the table), twice, the second
    time without what lies off the first plane.
    """
    # the table on a grid of _GRID px blocks: a block holding any mask pixel, and its
    # neighbours out to _AWAY_PX, are not table (the fit needs a few thousand points)
    h, w = mask.shape
    bh, bw = h // _GRID, w // _GRID
    if bh < 3 or bw < 3:
        return None
    blocks = cv2.resize(
        mask[: bh * _GRID, : bw * _GRID].astype(np.uint8) * 255,  # 255: one pixel of 64 shows
        (bw, bh),
        interpolation=cv2.INTER_AREA,
    )
    reach = 2 * (-(-_AWAY_PX // _GRID)) + 1
    near = cv2.dilate((blocks > 0).astype(np.uint8), np.ones((reach, reach), np.uint8)) > 0
    rows, cols = np.nonzero(~near)
    rows, cols = rows * _GRID + _GRID // 2, cols * _GRID + _GRID // 2
    values = disparity[rows, cols].astype(np.float64)
    finite = np.isfinite(values)
    rows, cols, values = rows[finite], cols[finite], values[finite]
    if rows.size < _MIN_TABLE_PIXELS:
        return None
    design = np.column_stack([cols, rows, np.ones(rows.size)]).astype(np.float64)
    keep = np.ones(rows.size, dtype=bool)
    for _ in range(2):  # fit, drop what is off the plane (objects on the table), fit again
        coef, *_ = np.linalg.lstsq(design[keep], values[keep], rcond=None)
        residual = values - design @ coef
        sigma = 1.4826 * float(np.median(np.abs(residual[keep])))
        keep = np.abs(residual) <= max(TABLE_SIGMAS * sigma, 1e-6)
        if keep.sum() < _MIN_TABLE_PIXELS:
            return None
    return np.asarray(coef, dtype=np.float64), max(sigma, 1e-3)
