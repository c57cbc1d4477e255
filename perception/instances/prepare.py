"""What both methods do to the input first: check it, clean the mask, measure the cable width.

Everything here works on the mask's bounding box with a one-pixel margin of background: outside
it all is background, so the box gives the same holes, specks and distances as the whole image,
at a fraction of the cost on the data sets' large, mostly empty images.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.image.clean import clean_mask_fast
from perception.image.io import InvalidImage

__all__ = ["cable_width", "checked_inputs", "clean_in_box", "mask_box"]


def checked_inputs(
    image_bgr: NDArray[np.uint8], mask: NDArray[np.generic]
) -> tuple[NDArray[np.uint8], NDArray[np.generic]]:
    """The image and mask as arrays, refused where they cannot be one image's.

    Parameters
    ----------
    image_bgr : (H, W, 3) array_like of uint8
        The source image, BGR.
    mask : (H, W) array_like
        The cable mask (non-zero = cable).

    Returns
    -------
    image : (H, W, 3) ndarray of uint8
    mask : (H, W) ndarray
        Not converted: the caller cleans or binarizes it.

    Raises
    ------
    InvalidImage
        ``image_bgr`` is not ``(H, W, 3)`` uint8, or ``mask`` is not 2-D of the image's size
        (the message names both sizes).
    """
    img = np.asarray(image_bgr)
    fg = np.asarray(mask)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InvalidImage(
            f"image must be (H, W, 3) uint8 BGR, got {img.dtype} {img.shape}", field="image"
        )
    if fg.ndim != 2 or fg.shape != img.shape[:2]:
        raise InvalidImage(
            f"mask size {tuple(fg.shape)} differs from image size {tuple(img.shape[:2])}",
            field="mask",
        )
    return img, fg


def cable_width(mask: NDArray[np.bool_]) -> float:
    """Typical cable width (px) of a mask: 4 × the mean distance to the background.

    For a band of half-width r the mean distance of its pixels to the edge is r / 2, so
    this is 2r; it needs no skeleton, and thin specks barely move it.

    Parameters
    ----------
    mask : (H, W) ndarray of bool
        The cable mask.

    Returns
    -------
    float
        The width in pixels; ``0.0`` for an empty mask.

    Examples
    --------
    A band 10 px wide (distances are counted to pixel centres, so a little more):

    >>> m = np.zeros((40, 60), bool); m[10:20, 5:55] = True
    >>> round(cable_width(m))
    11
    """
    box = mask_box(mask)
    if box is None:
        return 0.0
    sub = mask[box]  # the bounding box + 1 px of background: the same distances, cheaper
    distance = cv2.distanceTransform(sub.astype(np.uint8), cv2.DIST_L2, 5)
    return 4.0 * float(distance[sub].mean())


def mask_box(mask: NDArray[np.generic]) -> tuple[slice, slice] | None:
    """The mask's bounding box with a one-pixel margin (clipped to the image).

    Parameters
    ----------
    mask : (H, W) ndarray
        Non-zero = foreground.

    Returns
    -------
    (slice, slice) or None
        Row and column slices; ``None`` for an empty mask.
    """
    fg: NDArray[np.generic]
    if mask.dtype == np.bool_ or mask.dtype == np.uint8:
        fg = mask.view(np.uint8)  # no copy: bool is one byte
    else:
        fg = (mask != 0).view(np.uint8)
    x, y, bw, bh = cv2.boundingRect(np.ascontiguousarray(fg))
    if bw == 0:
        return None
    h, w = mask.shape
    return slice(max(y - 1, 0), min(y + bh + 1, h)), slice(max(x - 1, 0), min(x + bw + 1, w))


def clean_in_box(mask: NDArray[np.generic]) -> NDArray[np.bool_]:
    """:func:`~perception.image.masks.clean_mask` on the bounding box only: the same result.

    Outside the box everything is background and reaches the image border, so the holes and
    specks ``clean_mask`` finds are the same in the box with its one-pixel margin (which is
    background and touches the box's border) as in the whole image. The box is cleaned by
    :func:`~perception.image.clean.clean_mask_fast` (capped flood fills, the same pixels).

    Parameters
    ----------
    mask : (H, W) ndarray
        Non-zero = cable.

    Returns
    -------
    (H, W) ndarray of bool
        A new array.
    """
    out = np.zeros(mask.shape, dtype=bool)
    box = mask_box(mask)
    if box is not None:
        out[box] = clean_mask_fast(mask[box])
    return out
