"""The cable mask of an uploaded image by its mask source, as the image job kinds read it.

``instances`` and the image and stereo matches take the same sources (``given``,
``background``, ``color``) from the same parts; they differ only in how they name a missing
part, what they say of an unknown source, and whether an empty mask is an answer (instances:
"nothing found") or an error (a match needs cables).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from schemas.errors import LoomError

__all__ = ["MaskWording", "mask_from"]


@dataclass(frozen=True, slots=True)
class MaskWording:
    """How a job kind words the errors of :func:`mask_from`."""

    error: type[LoomError]
    part: Callable[[str], str]  # "mask" -> "the form field 'mask'"
    unknown: Callable[[str], str]  # the source asked for -> the message
    background_hint: str = ""  # after the background part's name (" (or a station with one)")


def mask_from(
    image: np.ndarray,
    files: dict[str, bytes],
    source: str,
    *,
    max_pixels: int,
    allow_empty: bool,
    wording: MaskWording,
) -> np.ndarray:
    """The cable mask from ``source``: the mask sent, the background difference, the colours."""
    from perception.image.io import read_image
    from perception.image.masks import background_mask, color_mask, given_mask

    needed = {"given": "mask", "background": "background"}.get(source)
    if needed is not None and needed not in files:
        hint = wording.background_hint if needed == "background" else ""
        raise wording.error(
            f"mask_source {source!r} needs {wording.part(needed)}{hint}",
            field=needed,
            location="form",
        )
    if source == "given":
        return given_mask(
            files["mask"],
            shape=image.shape[:2],
            allow_empty=allow_empty,
            field="mask",
            max_pixels=max_pixels,
        )
    if source == "background":
        background = read_image(files["background"], field="background", max_pixels=max_pixels)
        return background_mask(image, background, allow_empty=allow_empty)
    if source == "color":
        return color_mask(image, allow_empty=allow_empty)
    raise wording.error(wording.unknown(source), field="mask_source", location="form")
