"""The pixel limit of uploaded images, as every job kind applies it before decoding.

A kind receives its files as bytes; before it decodes one, the size each image declares in its
header is checked against ``LOOM_MAX_PIXELS`` (:func:`perception.image.io.check_image_size`),
so a small file that would decode to gigabytes is refused with 413 naming its part, at the cost
of reading its first bytes. The readers of :mod:`perception` check again as they decode; this
check only makes sure no part is decoded while a later one is too large.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

__all__ = ["check_sizes", "image_limit"]


def image_limit(max_pixels: int | None) -> int:
    """``max_pixels``, or the service's ``LOOM_MAX_PIXELS`` setting where it is ``None``."""
    if max_pixels is not None:
        return max_pixels
    from service.settings import get_settings

    return get_settings().max_pixels


def check_sizes(
    files: Mapping[str, bytes], parts: Iterable[str], *, max_pixels: int, prefix: str = ""
) -> None:
    """Refuse an uploaded image among ``parts`` whose header declares above ``max_pixels``.

    Parameters
    ----------
    files : mapping of str to bytes
        The uploaded files by part name.
    parts : iterable of str
        The parts that are images (masks, disparity maps); absent ones are skipped.
    max_pixels : int
        Most pixels (width × height) accepted.
    prefix : str, optional
        Put before the part's name in the error's field (``"view1."``).

    Raises
    ------
    perception.image.io.ImageTooLarge
        Naming the form part (HTTP 413). A header that cannot be read is left for the part's
        reader to refuse in its own words.
    """
    from perception.image.io import ImageTooLarge, check_image_size

    for part in parts:
        data = files.get(part)
        if not data:
            continue
        try:
            check_image_size(data, max_pixels=max_pixels, field=prefix + part, require_header=False)
        except ImageTooLarge as exc:
            exc.location = "form"
            raise
