"""Mask sources: every way Loom turns a station's image into a cable mask.

A station names its default source (``schemas.station.MASK_SOURCES``); each has one function
here, and all return an ``(H, W)`` bool array, ``True`` on the cable, cleaned alike:

* ``"given"`` — :func:`given_mask`: a mask image sent with the photo, binary (level 127) or
  soft (DeepLabv3+ probabilities 0–255, level 31 as the CVF-DLO authors use);
* ``"color"`` — :func:`color_mask`: coloured cables on a plain background (SBHC);
* ``"background"`` — :func:`background_mask`: subtraction of the station's empty-scene image
  (the background subtraction of [Topo23]_ Eq. 2);
* ``"model"`` — :class:`~perception.image.model.OnnxMaskModel`: a segmentation network
  exported to ONNX (its own module: it needs onnxruntime).

Clean-up (:func:`clean_mask`, the same for every source and data set): holes of at most
:data:`MAX_HOLE_AREA` = 16 px are filled — label masks such as EWD's carry 1–4 px pinholes,
and each pinhole becomes a loop in the skeleton of [CVF-DLO]_ §III-A — and foreground specks
below :data:`MIN_AREA` = 32 px are removed (a speck becomes a stray path with two free ends).

An empty result (no cable left) raises :class:`~perception.image.io.EmptyMask` unless
``allow_empty=True``: downstream steps need a cable, and an empty mask usually means a wrong
threshold or a wrong background rather than an empty scene.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.image.io import (
    DEFAULT_MAX_PIXELS,
    EmptyMask,
    ImageSource,
    InvalidImage,
    as_bgr,
    binarize,
    read_mask,
)

__all__ = [
    "MAX_HOLE_AREA",
    "MIN_AREA",
    "SBHC_HSV_RANGES",
    "HsvRange",
    "background_mask",
    "clean_mask",
    "color_mask",
    "given_mask",
    "require_foreground",
]

#: Background holes (4-connected, not touching the image border) up to this area are filled.
MAX_HOLE_AREA: Final = 16
#: Foreground components (8-connected) smaller than this area are removed.
MIN_AREA: Final = 32

#: An OpenCV HSV box ``((h, s, v), (h, s, v))``, inclusive; H runs 0–180 (degrees / 2).
HsvRange = tuple[tuple[int, int, int], tuple[int, int, int]]
#: The CVF-DLO authors' SBHC colour mask (``run_test_SBHC.py``, ``detect_pink_green_teal``):
#: pink (two boxes across the hue wrap) and green from V ≥ 75, teal from V ≥ 20, all S ≥ 20.
#: The SBHC ground truth matches it (IoU 0.999), not any one contrast level: a rule blind to
#: hue cannot follow its teal rim, kept 1–2 px wider than the others' (see :func:`color_mask`).
SBHC_HSV_RANGES: Final[tuple[HsvRange, ...]] = (
    ((0, 20, 75), (20, 255, 255)),
    ((160, 20, 75), (180, 255, 255)),
    ((25, 20, 75), (50, 255, 255)),
    ((50, 20, 20), (120, 255, 255)),
)


def clean_mask(
    mask: NDArray[np.generic],
    *,
    max_hole_area: int = MAX_HOLE_AREA,
    min_area: int = MIN_AREA,
) -> NDArray[np.bool_]:
    """Fill pinholes and drop specks, alike for every mask source.

    Parameters
    ----------
    mask : (H, W) array_like of bool
        Foreground ``True`` (anything non-zero).
    max_hole_area : int, optional
        Background components of at most this many pixels that do not touch the image border
        are filled. Background is taken 4-connected, the dual of an 8-connected foreground, so
        a diagonal gap between two cable pixels is not a hole. ``0`` disables.
    min_area : int, optional
        8-connected foreground components of fewer pixels are removed. ``0`` disables.

    Returns
    -------
    cleaned : (H, W) ndarray of bool

    Notes
    -----
    Holes are filled before specks are removed, so a speck with a pinhole is judged by its
    filled area. A 1 px pinhole in a cable becomes, after thinning, a ring around it: two
    paths and two spurious intersections in [CVF-DLO]_ §III-A.

    Examples
    --------
    >>> m = np.ones((5, 5), bool); m[2, 2] = False
    >>> bool(clean_mask(m, min_area=0)[2, 2])
    True
    """
    if max_hole_area < 0 or min_area < 0:
        raise ValueError(
            f"max_hole_area and min_area must be ≥ 0, got {max_hole_area!r}, {min_area!r}"
        )
    fg = np.asarray(mask).astype(bool, copy=True)
    if fg.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {fg.shape}")
    rows = np.flatnonzero(fg.any(axis=1))
    if rows.size == 0:
        return fg
    # Only the foreground's bounding box, with a one-pixel margin, is labelled: the same
    # result (outside it all is background, one piece with the image border), faster.
    cols = np.flatnonzero(fg.any(axis=0))
    r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, fg.shape[0])
    c0, c1 = max(cols[0] - 1, 0), min(cols[-1] + 2, fg.shape[1])
    box = fg[r0:r1, c0:c1]
    if max_hole_area > 0:
        box |= _small_components(~box, max_hole_area, connectivity=4, keep_border=False)
    if min_area > 0:
        box &= ~_small_components(box, min_area - 1, connectivity=8, keep_border=True)
    return fg


def given_mask(
    source: ImageSource | NDArray[np.generic],
    *,
    soft: bool = False,
    threshold: int | None = None,
    shape: tuple[int, int] | None = None,
    max_hole_area: int = MAX_HOLE_AREA,
    min_area: int = MIN_AREA,
    allow_empty: bool = False,
    field: str = "mask",
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> NDArray[np.bool_]:
    """The ``"given"`` source: a mask image sent beside the photo.

    Parameters
    ----------
    source : path, bytes or ndarray
        An encoded mask (see :func:`perception.image.io.read_mask` for formats) or an already
        decoded array (see :func:`perception.image.io.binarize`).
    soft : bool, optional
        ``True`` for probability masks (DeepLabv3+ ``masks_r101``): default level
        :data:`~perception.image.io.SOFT_LEVEL` = 31 of 255, the CVF-DLO authors' level.
        ``False`` (default) for binary masks: level 127.
    threshold : int, optional
        8-bit level at or above which a pixel is foreground, overriding the default; ``1``
        reads colour-coded instance labels (EWD ``test_labels``) as any non-black pixel.
    shape : (int, int), optional
        ``(H, W)`` of the photo the mask belongs to; a different size is an error.
    max_hole_area, min_area : int, optional
        Clean-up, see :func:`clean_mask`.
    allow_empty : bool, optional
        Return an all-``False`` mask instead of raising :class:`EmptyMask`.
    field : str, optional
        Name of the input in error messages.
    max_pixels : int, optional
        Most pixels an encoded mask may declare (checked before decoding; an array given
        in memory is already decoded).

    Returns
    -------
    mask : (H, W) ndarray of bool

    Raises
    ------
    InvalidImage
        Undecodable input, or a size other than ``shape``.
    ImageTooLarge
        An encoded mask declaring more than ``max_pixels``.
    EmptyMask
        No foreground after clean-up (unless ``allow_empty``).
    """
    if isinstance(source, np.ndarray):
        mask = binarize(source, soft=soft, threshold=threshold, field=field)
    else:
        mask = read_mask(source, soft=soft, threshold=threshold, field=field, max_pixels=max_pixels)
    if shape is not None and tuple(mask.shape) != tuple(shape[:2]):
        raise InvalidImage(
            f"mask is {mask.shape[0]}×{mask.shape[1]} (H×W) but the image is {shape[0]}×{shape[1]}",
            field=field,
        )
    cleaned = clean_mask(mask, max_hole_area=max_hole_area, min_area=min_area)
    return require_foreground(cleaned, allow_empty=allow_empty, field=field)


def color_mask(
    image: NDArray[np.generic],
    *,
    border: float = 0.02,
    edge_fraction: float = 0.4,
    min_contrast: int = 20,
    min_saturation: int = 0,
    hsv_ranges: Sequence[HsvRange] | None = None,
    max_hole_area: int = MAX_HOLE_AREA,
    min_area: int = MIN_AREA,
    allow_empty: bool = False,
    field: str = "image",
) -> NDArray[np.bool_]:
    """The ``"color"`` source: cables that stand out from a plain background (SBHC).

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR.
    border : float, optional
        Width of the image border used to estimate the background colour, as a fraction of
        ``min(H, W)`` (at least 1 px).
    edge_fraction : float, optional
        A pixel is cable where its contrast reaches this fraction of the typical contrast of
        cable interiors (see Notes). 0.4 places the edge a little outside the half-maximum.
    min_contrast : int, optional
        Contrast (0–255) below which a pixel is never cable, whatever the image: sensor noise
        and JPEG ringing on the background stay below it.
    min_saturation : int, optional
        HSV saturation (0–255) a cable pixel needs. ``0`` (default) disables the gate; on light
        backgrounds with grey shadows, e.g. 40 keeps only coloured pixels.
    hsv_ranges : sequence of HsvRange, optional
        Known cable colours instead of the contrast rule: a pixel is cable inside any of these
        OpenCV HSV boxes, then a 3×3 closing and opening (the CVF-DLO authors' SBHC rule, see
        :data:`SBHC_HSV_RANGES`). ``border``, ``edge_fraction``, ``min_contrast`` and
        ``min_saturation`` are then unused. ``None`` (default): the contrast rule.
    max_hole_area, min_area : int, optional
        Clean-up, see :func:`clean_mask`.
    allow_empty : bool, optional
        Return an all-``False`` mask instead of raising :class:`EmptyMask`.
    field : str, optional
        Name of the input in error messages.

    Returns
    -------
    mask : (H, W) ndarray of bool

    Notes
    -----
    The contrast rule, for a background of one colour (dark as in SBHC or light) and cables
    that differ from it in any channel:

    1. the background colour ``b`` is the per-channel median of a border strip (cables may
       leave the image, but they cover far less than half of its border);
    2. the contrast of a pixel is its Chebyshev distance from the background in BGR,
       ``d = max_c |I_c − b_c|`` — on a black background that is HSV value, on a white one
       ``255 − min_c I_c``, which grows with saturation;
    3. Otsu's threshold on ``d`` separates cable interiors from background; their median
       contrast ``P`` measures how bright the cables are in this image;
    4. cable = ``d ≥ max(min_contrast, edge_fraction · P)``: the dim, blurred rim of a cable is
       kept down to a fixed fraction of its interior contrast, so the mask's width follows
       the cable, not the exposure.

    On the SBHC development split (90 images, ground truth ``gt_labels > 0``) this gives a mean
    IoU of 0.980 (minimum 0.92); :data:`SBHC_HSV_RANGES` gives 0.999. The ground truth was made
    with those ranges: pink and green edges cut at V ≥ 75 (about half their interior), teal
    edges at V ≥ 20, 1–2 px further out on each side. A level blind to hue errs on one of them
    (the best single level per image still averages 0.988): 98 % of the disagreeing pixels lie
    on the ground truth's outline (anti-aliased edge pixels, not shadows or highlights), and
    teal cables score an IoU of about 0.90 against 0.97 for the others.
    """
    if hsv_ranges is not None:
        bgr = as_bgr(image, field=field)
        mask = _in_hsv_ranges(bgr, hsv_ranges)
    else:
        if not 0 < border < 0.5:
            raise ValueError(f"border must be within (0, 0.5), got {border!r}")
        if not 0 < edge_fraction <= 1:
            raise ValueError(f"edge_fraction must be within (0, 1], got {edge_fraction!r}")
        bgr = as_bgr(image, field=field)
        mask = _contrast_mask(
            bgr,
            border=border,
            edge_fraction=edge_fraction,
            min_contrast=min_contrast,
            min_saturation=min_saturation,
        )
    cleaned = clean_mask(mask, max_hole_area=max_hole_area, min_area=min_area)
    return require_foreground(cleaned, allow_empty=allow_empty, field=field)


def background_mask(
    image: NDArray[np.generic],
    background: NDArray[np.generic],
    *,
    threshold: float = 25.0,
    low_threshold: float | None = 15.0,
    sigma: float = 1.0,
    open_radius: int = 1,
    close_radius: int = 1,
    max_hole_area: int = MAX_HOLE_AREA,
    min_area: int = MIN_AREA,
    allow_empty: bool = False,
    field: str = "image",
) -> NDArray[np.bool_]:
    """The ``"background"`` source: what differs from the station's empty scene.

    Parameters
    ----------
    image, background : (H, W, 3) ndarray of uint8
        BGR photos from the same, fixed camera; the background without the harness.
    threshold : float, optional
        CIE76 colour difference ΔE*ab above which a pixel has changed. About 2.3 is a just
        noticeable difference; 25 clears sensor noise, JPEG artefacts and small exposure
        drifts, while a cable against its background differs by far more.
    sigma : float, optional
        Gaussian smoothing (px) of both images before differencing; ``0`` disables.
    open_radius, close_radius : int, optional
        Radii of the elliptic opening (removes changed pixels thinner than the element: noise
        lines) and then closing (bridges cracks across a cable) applied to the changed pixels;
        ``0`` disables either.
    max_hole_area, min_area : int, optional
        Clean-up, see :func:`clean_mask`.
    allow_empty : bool, optional
        Return an all-``False`` mask instead of raising :class:`EmptyMask`.
    field : str, optional
        Name of the image in error messages (the background is ``"background"``).

    Returns
    -------
    mask : (H, W) ndarray of bool

    Raises
    ------
    InvalidImage
        Image and background of different sizes.
    EmptyMask
        Nothing changed (unless ``allow_empty``).

    Notes
    -----
    The difference is taken in CIELAB (OpenCV's 8-bit encoding rescaled to L* ∈ [0, 100],
    a*, b* centred on 0), where equal distances are roughly equally visible, so one threshold
    suits dark and light cables alike. This is the background subtraction of [Topo23]_ Eq. 2,
    with a colour distance instead of a grey one.
    """
    if threshold <= 0:
        raise ValueError(f"threshold must be > 0, got {threshold!r}")
    if low_threshold is not None and not 0 < low_threshold <= threshold:
        raise ValueError(f"low_threshold must be in (0, threshold], got {low_threshold!r}")
    img = as_bgr(image, field=field)
    bg = as_bgr(background, field="background")
    if img.shape != bg.shape:
        raise InvalidImage(
            f"image is {img.shape[0]}×{img.shape[1]} (H×W) but the background is "
            f"{bg.shape[0]}×{bg.shape[1]}",
            field="background",
        )
    # ΔE² by a lookup of each channel's squared 8-bit difference (L* is 100/255 per unit):
    # all in OpenCV's 8-bit Lab, no float image but the one sum (8× faster than float Lab)
    delta = cv2.absdiff(_lab8(img, sigma), _lab8(bg, sigma))
    squared = cv2.transform(cv2.LUT(delta, _SQUARED_LAB), np.ones((1, 3), np.float32))
    strong = squared > threshold * threshold
    if low_threshold is None:
        mask = strong.astype(np.uint8)
    else:
        weak = (squared > low_threshold * low_threshold).astype(np.uint8)
        count, found = cv2.connectedComponents(weak, connectivity=8)
        if count <= 2:  # one weak piece (the usual: the harness) holds every strong pixel
            grown = weak if strong.any() else np.zeros_like(weak)
        else:
            labels = np.asarray(found, dtype=np.int32)
            kept = np.zeros(count, dtype=bool)
            kept[labels[strong]] = True
            kept[0] = False
            grown = kept[labels].astype(np.uint8)
        # the weak pixels on the outline are the blur of the cable's edge, not cable
        mask = cv2.erode(grown, _disc(1)) | strong.astype(np.uint8)
    if open_radius > 0:
        mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_OPEN, _disc(open_radius)), np.uint8)
    if close_radius > 0:
        mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _disc(close_radius)), np.uint8)
    cleaned = clean_mask(mask > 0, max_hole_area=max_hole_area, min_area=min_area)
    return require_foreground(cleaned, allow_empty=allow_empty, field=field)


def require_foreground(
    mask: NDArray[np.bool_], *, allow_empty: bool, field: str
) -> NDArray[np.bool_]:
    """``mask`` itself, refused where it holds no cable (unless ``allow_empty``).

    Parameters
    ----------
    mask : (H, W) ndarray of bool
        A cleaned cable mask.
    allow_empty : bool
        Return an empty mask instead of raising.
    field : str
        Name of the input in the error message.

    Returns
    -------
    (H, W) ndarray of bool
        ``mask``, not copied.

    Raises
    ------
    EmptyMask
        No foreground pixel (unless ``allow_empty``).
    """
    if not allow_empty and not mask.any():
        raise EmptyMask("the mask has no foreground pixel (no cable found)", field=field)
    return mask


# ---------------------------------------------------------------------------------------------
# private helpers


def _small_components(
    fg: NDArray[np.bool_], max_area: int, *, connectivity: int, keep_border: bool
) -> NDArray[np.bool_]:
    """Pixels of components of ``fg`` with at most ``max_area`` pixels.

    With ``keep_border=False`` components touching the image border are never "small" (they
    are the outer background, not holes). The areas are counted over ``fg``'s labels
    (OpenCV's labelling with statistics takes several times as long as without).
    """
    count, found = cv2.connectedComponents(fg.astype(np.uint8), connectivity=connectivity)
    if count <= 1:
        return np.zeros(fg.shape, dtype=bool)
    labels = np.asarray(found, dtype=np.int32)  # OpenCV's labels (typed as any Mat)
    small = np.bincount(labels[fg], minlength=count) <= max_area
    small[0] = False  # label 0 is the complement of fg
    if not keep_border:
        small[labels[0]] = small[labels[-1]] = False
        small[labels[:, 0]] = small[labels[:, -1]] = False
    if not small.any():
        return np.zeros(fg.shape, dtype=bool)
    return np.asarray(small[labels])


def _contrast_mask(
    bgr: NDArray[np.uint8],
    *,
    border: float,
    edge_fraction: float,
    min_contrast: int,
    min_saturation: int,
) -> NDArray[np.bool_]:
    """Steps 1–4 of :func:`color_mask`'s contrast rule, before clean-up."""
    contrast = _background_contrast(bgr, border=border)
    if min_saturation > 0:
        saturation = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[..., 1]
        contrast[saturation < min_saturation] = 0
    otsu, _ = cv2.threshold(contrast, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    strong = contrast > otsu
    if not strong.any():
        return np.zeros(contrast.shape, dtype=bool)
    interior = float(np.median(contrast[strong]))
    level = max(float(min_contrast), edge_fraction * interior)
    return np.asarray(contrast >= level)


def _background_contrast(bgr: NDArray[np.uint8], *, border: float) -> NDArray[np.uint8]:
    """Chebyshev distance of every pixel from the median colour of the border strip."""
    h, w = bgr.shape[:2]
    b = max(1, round(border * min(h, w)))
    strip = np.concatenate(
        [
            bgr[:b].reshape(-1, 3),
            bgr[-b:].reshape(-1, 3),
            bgr[b:-b, :b].reshape(-1, 3),
            bgr[b:-b, -b:].reshape(-1, 3),
        ]
    )
    colour = np.median(strip, axis=0).round().astype(np.uint8)
    # all in 8-bit OpenCV: an int16 image and a NumPy max over channels cost 5× more
    blue, green, red = cv2.split(cv2.absdiff(bgr, np.full(bgr.shape, colour, np.uint8)))
    return np.asarray(cv2.max(cv2.max(blue, green), red), dtype=np.uint8)


def _in_hsv_ranges(bgr: NDArray[np.uint8], ranges: Sequence[HsvRange]) -> NDArray[np.bool_]:
    """Pixels inside any HSV box, closed then opened 3×3 (the CVF-DLO authors' SBHC mask)."""
    try:
        boxes = [np.asarray(box, dtype=np.int64) for box in ranges]
    except (TypeError, ValueError):  # ragged or non-numeric boxes
        boxes = []
    if not boxes or any(
        b.shape != (2, 3) or (b < 0).any() or (b > 255).any() or (b[0] > b[1]).any() for b in boxes
    ):
        raise ValueError(
            f"hsv_ranges must be a non-empty sequence of ((h, s, v), (h, s, v)) boxes within "
            f"0–255, low ≤ high, got {ranges!r}"
        )
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    inside = [cv2.inRange(hsv, low.astype(np.uint8), high.astype(np.uint8)) for low, high in boxes]
    mask = np.asarray(np.bitwise_or.reduce(inside), dtype=np.uint8)
    square = np.ones((3, 3), np.uint8)
    closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, square)
    return np.asarray(cv2.morphologyEx(closed, cv2.MORPH_OPEN, square) > 0)


def _lab8(bgr: NDArray[np.uint8], sigma: float) -> NDArray[np.uint8]:
    """OpenCV's 8-bit CIELAB (L*·255/100, a* + 128, b* + 128), after optional smoothing."""
    img = cv2.GaussianBlur(bgr, (0, 0), sigma) if sigma > 0 else bgr
    return np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2LAB), dtype=np.uint8)


#: Squared CIELAB difference per 8-bit channel difference: (ΔL·100/255)², Δa², Δb².
_SQUARED = np.arange(256, dtype=np.float32) ** 2
_SQUARED_LAB = np.stack([_SQUARED * (100.0 / 255.0) ** 2, _SQUARED, _SQUARED], axis=-1).reshape(
    256, 1, 3
)


def _disc(radius: int) -> NDArray[np.uint8]:
    size = (2 * radius + 1, 2 * radius + 1)
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, size), dtype=np.uint8)
