"""Connector housings at leaf ends: where a leaf's mask widens into a block, and how far it runs.

A harness's leaves end in connectors. A housing is wider and taller than its cable, so the
skeleton path runs onto it and the disparity along it climbs onto its top: measured as it is,
a leaf with a housing comes out 2–8 mm long (issue 16). The cable itself runs on, in the plane
it lay in, into the housing and to its face. :func:`find_housing` finds such a stretch from the
mask alone; :meth:`perception.stereo.depth.TreeDepth.points_on_cable` measures it along the
cable.

What counts as a housing, in the cable's own widths (no size of any particular connector):

* **Widths** are the mask's cross-sections perpendicular to the path (rays both ways from each
  path pixel to the background), not twice the distance transform: on a housing not much
  longer than it is wide the distance transform never reaches the block's half width.
* **The cable's width** is the median cross-section over the inner half of the leaf (the same
  stretch as the reported ``diameter``): a housing covers only the end of a leaf, and a
  junction blob only its start.
* **Wider.** The housing starts where the cross-sections exceed :data:`WIDER` = 1.3 × the
  cable's width (a mask's width varies by a pixel or so along a cable: ≤ ×1.15 on a 7-pixel
  cable), and it is a housing only if its median width is :data:`HOUSING_WIDER` = 1.5 × the
  cable's and at least :data:`MARGIN_PX` = 3 px more: a connector housing holds its wire's
  terminal in an insulating body with walls and a latch, half as wide again as the cable or
  more, while each edge of a cross-section carries a pixel or so of segmentation noise, which
  on a 4-pixel cable alone is ×1.5.
* **A stretch, at the tip.** The wide run must end within one housing width, and two cable
  widths, of the path's tip (the skeleton turns into a corner of a flat end face over the last
  half width, where the cross-sections are slanted; a wide run that stops farther from the tip
  is something else the cable passes, another cable across it), start in the
  leaf's outer half, and the housing, from where the run starts to where the mask ends along
  the cable's direction, must be at least :data:`LONGER` = 0.75 cable widths long: a housing is
  about as long as its cable is wide or longer (it holds a crimped terminal), and the run
  starts a little inside it (the block's corners are rounded in the mask).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d

__all__ = [
    "HOUSING_WIDER",
    "LONGER",
    "MARGIN_PX",
    "WIDER",
    "Housing",
    "cross_widths",
    "find_housing",
]

#: A housing is wider than this many cable widths (module notes).
WIDER = 1.3
#: A housing's median width is at least this many cable widths (module notes).
HOUSING_WIDER = 1.5
#: ... and at least this many pixels more than the cable's (module notes).
MARGIN_PX = 3.0
#: A housing is at least this many cable widths long (module notes).
LONGER = 0.75


@dataclass(frozen=True, slots=True)
class Housing:
    """A housing at the end of an ordered leaf path (the path runs towards the tip).

    Attributes
    ----------
    start : int
        Index into the path of its first pixel on the housing.
    end : (2,) ndarray of float64
        ``(row, col)`` where the cable's line from ``start`` leaves the mask: the housing's face.
    length_px : float
        From the path's pixel ``start`` to ``end``, pixels.
    cable_px : float
        The cable's width (median cross-section over the leaf's inner half), pixels.
    width_px : float
        The housing's width (median cross-section over its wide run), pixels.
    """

    start: int
    end: NDArray[np.float64]
    length_px: float
    cable_px: float
    width_px: float


def cross_widths(
    path: NDArray[np.intp], fg: NDArray[np.bool_], *, reach: float, start: int = 0
) -> NDArray[np.float64]:
    """The mask's width perpendicular to an ordered pixel path, at each of its pixels.

    Parameters
    ----------
    path : (N, 2) ndarray of intp
        ``(row, col)``, ordered.
    fg : (H, W) ndarray of bool
        The mask.
    reach : float
        Farthest look on each side (px): a width is at most ``2 · reach + 1``.
    start : int, optional
        Measure from this pixel on (the tangents still come from the whole path).

    Returns
    -------
    (N - start,) ndarray of float64
        Pixels: the inside run through each path pixel along its normal (tangent smoothed at
        σ = 2 px, as the 3D points are), counted in 0.5 px steps.
    """
    n = len(path)
    if n < 2:
        return np.zeros(max(n - start, 0))
    xy = path.astype(np.float64)
    tangent = np.gradient(gaussian_filter1d(xy, 2.0, axis=0, mode="nearest"), axis=0)[start:]
    xy = xy[start:]
    n = len(xy)
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    norm[norm == 0] = 1.0
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / norm[:, None]
    steps = np.arange(0.5, reach + 0.5, 0.5)
    fg8 = np.ascontiguousarray(fg, dtype=np.bool_)
    xy = np.ascontiguousarray(xy)
    width = np.full(n, 1.0)
    for sign in (1.0, -1.0):
        width += 0.5 * _runs(xy, sign * normal, steps, fg8)
    return width


@njit(cache=True, nogil=True)
def _runs(
    xy: NDArray[np.float64],
    normal: NDArray[np.float64],
    steps: NDArray[np.float64],
    fg: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """Per point, how many of ``steps`` along its ``normal`` stay on ``fg`` before one leaves.

    A loop that stops at the first step off the mask: most runs end within a cable's width,
    while a vectorised form samples every step of every point (about 5 ms a movo sample).
    """
    h, w = fg.shape
    out = np.zeros(len(xy))
    for i in range(len(xy)):
        k = 0
        while k < len(steps):
            r = int(np.rint(xy[i, 0] + steps[k] * normal[i, 0]))
            c = int(np.rint(xy[i, 1] + steps[k] * normal[i, 1]))
            if r < 0 or r >= h or c < 0 or c >= w or not fg[r, c]:
                break
            k += 1
        out[i] = k
    return out


def find_housing(path: NDArray[np.intp], fg: NDArray[np.bool_], width_px: float) -> Housing | None:
    """The housing at the end of a leaf path, if its mask ends in one (module notes).

    Parameters
    ----------
    path : (N, 2) ndarray of intp
        The leaf's skeleton pixels, ordered from its inner node to its tip.
    fg : (H, W) ndarray of bool
        The harness mask.
    width_px : float
        The harness's cable width (``SkeletonTree.width_px``): how far to look sideways
        (four of them each side).

    Returns
    -------
    Housing or None
        None where the leaf's end is no wider than its cable, or not for long enough.
    """
    n = len(path)
    if n < 8:
        return None
    # the cable's width is taken on the middle half, and a housing starts past the middle:
    # the first quarter is never looked at
    q = n // 4
    widths = np.r_[np.zeros(q), cross_widths(path, fg, reach=4.0 * width_px, start=q)]
    cable = float(np.median(widths[q : max(q + 1, 3 * n // 4)]))
    wide = widths > WIDER * cable
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T.astype(np.float64)))]
    last = np.flatnonzero(wide)
    if last.size == 0:
        return None
    stop = int(last[-1])
    start = stop
    while start > 0 and wide[start - 1]:
        start -= 1
    if start <= n // 2:  # most of the leaf wide: a thick leaf, not a housing at its end
        return None
    housing = float(np.median(widths[start : stop + 1]))
    if housing < max(HOUSING_WIDER * cable, cable + MARGIN_PX):
        return None
    if s[-1] - s[stop] > min(housing, 2.0 * cable):  # the wide run stops short of the tip
        return None
    end, length = _exit(path, start, fg, s[-1] - s[start] + housing, cable)
    if length < LONGER * cable:
        return None
    return Housing(start=start, end=end, length_px=length, cable_px=cable, width_px=housing)


def _exit(
    path: NDArray[np.intp], start: int, fg: NDArray[np.bool_], cap: float, cable: float
) -> tuple[NDArray[np.float64], float]:
    """Where the cable's line from ``path[start]`` leaves the mask, and how far that is (px).

    The line's direction is the path's from one cable width before ``start`` to where it has
    run on half its remaining way to the tip: the cable enters its housing along the housing's
    axis, and the path's last stretch turns into a corner of the face. ``cap`` bounds the walk.
    """
    xy = path.astype(np.float64)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    back = int(np.searchsorted(s, s[start] - cable))
    ahead = int(np.searchsorted(s, 0.5 * (s[start] + s[-1])))
    ahead = max(ahead, min(start + 1, len(xy) - 1))
    u = xy[ahead] - xy[back]
    norm = float(np.hypot(u[0], u[1]))
    origin = xy[start]
    if norm == 0:
        return origin, 0.0
    u /= norm
    h, w = fg.shape
    t = 0.0
    while t < cap:
        r, c = np.rint(origin + (t + 0.5) * u).astype(int)
        if not (0 <= r < h and 0 <= c < w) or not fg[r, c]:
            break
        t += 0.5
    t = min(t, cap)
    return origin + t * u, t
