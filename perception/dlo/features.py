"""The features of every path end: [CVF-DLO]_ §III-A, Fig. 2(b), Eq. 2.

Every path end of a :class:`~perception.dlo.skeleton.Skeleton` gets the three features that
the pairing costs (:mod:`perception.dlo.pairing`) compare: its location ``F_loc``, a direction
``F_dir = v = (X_sum, Y_sum)`` (the sum of the offsets of the path's pixels in a window centred
on the end, Fig. 2(b)) and a colour ``F_color`` (HSV from the source image, summarised in the
Cartesian coordinates ``P_color`` of Eq. 2 so that hue averages round its circle).

Coordinates are ``(row, col)`` everywhere; directions are ``(d_row, d_col)``.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.dlo.skeleton import Path, PathEnd, Skeleton

__all__ = [
    "DEFAULT_WINDOW",
    "EndFeature",
    "Reducer",
    "end_features",
    "hsv_point",
    "pixel_points",
]

#: Half-size, in pixels, of the square window centred on an end (Fig. 2(b)); the paper gives
#: no value. 10 px spans about two cable widths at the BWH resolution.
DEFAULT_WINDOW: Final = 10

#: How an end's colour samples are summarised, component by component.
Reducer = Literal["median", "mean"]

_REDUCERS: Final = ("median", "mean")


@dataclass(frozen=True, slots=True)
class EndFeature:
    """The features of one path end (§III-A).

    Attributes
    ----------
    end : PathEnd
    location : (int, int)
        ``F_loc``: ``(row, col)`` of the end pixel.
    direction : (float, float)
        ``F_dir = v`` normalised to unit length, ``(d_row, d_col)``; it points from the end
        *into* its path (away from the intersection). ``(0, 0)`` where the window holds no
        pixel but the end (a one-pixel path): the direction is then unknown and the cosines
        of Eqs. 5–6 that use it count as 0.
    hsv : (float, float, float)
        ``F_color = (hue, sat, val)``: hue in radians in ``[0, 2π)``, sat and val in
        ``[0, 1]``. The circular summary of the sampled pixels: the polar form of
        :attr:`color`.
    color : (float, float, float)
        ``P_color`` of Eq. 2, ``(val, sat·cos hue, sat·sin hue)``, summarised (median or mean,
        component by component) over the sampled pixels. Averaging in these Cartesian
        coordinates is what makes the hue circular: red at 2° and at 358° average to red.
    """

    end: PathEnd
    location: tuple[int, int]
    direction: tuple[float, float]
    hsv: tuple[float, float, float]
    color: tuple[float, float, float]


def hsv_point(hsv: Sequence[float] | NDArray[np.floating]) -> NDArray[np.float64]:
    """``P_color = (val, sat·cos hue, sat·sin hue)`` of Eq. 2 (Eq. 3 for the other end).

    Parameters
    ----------
    hsv : (..., 3) array_like of float
        ``(hue, sat, val)``: hue in radians, sat and val in ``[0, 1]``.

    Returns
    -------
    (..., 3) ndarray of float64

    Examples
    --------
    >>> hsv_point([np.pi, 1.0, 0.5]).round(6) + 0.0
    array([ 0.5, -1. ,  0. ])
    """
    a = np.asarray(hsv, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"hsv must have 3 components in its last axis, got shape {a.shape}")
    hue, sat, val = a[..., 0], a[..., 1], a[..., 2]
    return np.stack([val, sat * np.cos(hue), sat * np.sin(hue)], axis=-1)


def end_features(
    skeleton: Skeleton,
    image: NDArray[np.uint8],
    *,
    window: int = DEFAULT_WINDOW,
    color_samples: int | None = None,
    reducer: Reducer = "median",
) -> dict[PathEnd, EndFeature]:
    """Location, direction and colour of every path end (§III-A, Fig. 2(b)).

    Parameters
    ----------
    skeleton : Skeleton
        From :func:`perception.dlo.skeleton.skeletonize_mask`.
    image : (H, W, 3) ndarray of uint8
        The source image, BGR (OpenCV's order), of the mask's size.
    window : int, optional
        Half-size of the square window centred on the end (Fig. 2(b)): the direction sums the
        offsets of the path's pixels within Chebyshev distance ``window`` of the end, taken as
        the run of the path from the end until it first leaves the window (so a path that
        curls back into the window later does not count twice). Default
        :data:`DEFAULT_WINDOW`.
    color_samples : int, optional
        How many path pixels from the end give the colour. ``None`` (default): the pixels of
        the direction window; ``1``: the end pixel alone, as the paper's text has it (noisier:
        one pixel of a cable's skeleton may sit on a highlight or on the other cable's edge).
    reducer : {"median", "mean"}, optional
        How the samples' ``P_color`` (Eq. 2) are summarised, component by component. The
        median (default) ignores the few pixels that see the crossing cable.

    Returns
    -------
    dict of PathEnd to EndFeature
        Every end of every open path, free ends included (§III-C needs their colour).

    Raises
    ------
    ValueError
        ``image`` is not ``(H, W, 3)`` uint8 of the skeleton's size, ``window`` < 1,
        ``color_samples`` < 1, or an unknown ``reducer``.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"image must be (H, W, 3) uint8 BGR, got {img.dtype} {img.shape}")
    if img.shape[:2] != skeleton.shape:
        raise ValueError(f"image is {img.shape[:2]}, the skeleton's mask {skeleton.shape}")
    if window < 1:
        raise ValueError(f"window must be ≥ 1, got {window!r}")
    if color_samples is not None and color_samples < 1:
        raise ValueError(f"color_samples must be ≥ 1 or None, got {color_samples!r}")
    if reducer not in _REDUCERS:
        raise ValueError(f"reducer must be one of {_REDUCERS}, got {reducer!r}")
    return _end_features(
        skeleton, img, window=int(window), color_samples=color_samples, reducer=reducer
    )


def pixel_points(img: NDArray[np.uint8], rc: NDArray[np.intp]) -> NDArray[np.float64]:
    """``P_color`` (Eq. 2) of image pixels, from OpenCV's 8-bit HSV.

    Parameters
    ----------
    img : (H, W, 3) ndarray of uint8
        BGR.
    rc : (K, 2) ndarray of intp
        ``(row, col)`` of the pixels, inside the image.

    Returns
    -------
    (K, 3) ndarray of float64
        ``(val, sat·cos hue, sat·sin hue)`` of each pixel.
    """
    bgr = img[rc[:, 0], rc[:, 1]].reshape(-1, 1, 3)
    hsv = cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2HSV).reshape(-1, 3)
    # OpenCV's 8-bit HSV: hue in [0, 180) (half degrees), sat and val in [0, 255]
    h = hsv[:, 0].astype(np.float64) * (np.pi / 90.0)
    s = hsv[:, 1].astype(np.float64) / 255.0
    v = hsv[:, 2].astype(np.float64) / 255.0
    return np.stack([v, s * np.cos(h), s * np.sin(h)], axis=1)


def _end_features(
    skeleton: Skeleton,
    img: NDArray[np.uint8],
    *,
    window: int,
    color_samples: int | None,
    reducer: Reducer,
) -> dict[PathEnd, EndFeature]:
    out: dict[PathEnd, EndFeature] = {}
    for path in skeleton.paths:
        for end in path.ends:
            out[end] = _feature(path, end, img, window, color_samples, reducer)
    return out


def _feature(
    path: Path,
    end: PathEnd,
    img: NDArray[np.uint8],
    window: int,
    color_samples: int | None,
    reducer: Reducer,
) -> EndFeature:
    """Features of one end (Fig. 2(b)).

    Strategy: order the path from this end; the direction window is the leading run of
    pixels within Chebyshev distance ``window`` of the end (at least ``window + 1`` pixels of
    a long path, since a step moves at most one pixel); ``v`` is the sum of their offsets from
    the end. The colour samples are the same run (or the first ``color_samples`` pixels).
    """
    px = path.pixels if end.side == 0 else path.pixels[::-1]
    origin = px[0]
    offsets = px - origin
    outside = np.abs(offsets).max(axis=1) > window
    run = int(np.argmax(outside)) if outside.any() else len(px)
    v = offsets[:run].sum(axis=0).astype(np.float64)
    norm = float(np.hypot(v[0], v[1]))
    unit = v / norm if norm > 0 else np.zeros(2)
    samples = px[:run] if color_samples is None else px[:color_samples]
    points = pixel_points(img, samples)
    color = np.median(points, axis=0) if reducer == "median" else points.mean(axis=0)
    hue = float(np.arctan2(color[2], color[1]) % (2 * np.pi))
    sat = float(np.hypot(color[1], color[2]))
    return EndFeature(
        end,
        (int(origin[0]), int(origin[1])),
        (float(unit[0]), float(unit[1])),
        (hue, sat, float(color[0])),
        (float(color[0]), float(color[1]), float(color[2])),
    )
