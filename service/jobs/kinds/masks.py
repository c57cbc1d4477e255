"""The cable mask of an uploaded image by its mask source, as the image job kinds read it.

``instances`` and the image and stereo matches take the same sources (``given``,
``background``, ``color``, ``model``) from the same parts; they differ only in how they name a
missing part, what they say of an unknown source, and whether an empty mask is an answer
(instances: "nothing found") or an error (a match needs cables).

``model`` runs Loom's shipped cable segmenter (:func:`perception.image.segmenter.load_segmenter`),
or the ONNX file sent as the part ``model`` instead. The shipped one is loaded once per job child
(children are warm and reused, so later jobs pay only the run); a sent one is written to a
temporary file in the child, loaded from there and dropped with the job. Either runs with
``LOOM_SEGMENTER_THREADS`` threads; a file that is no usable segmenter is a 422 naming
``model`` (:class:`perception.image.model.InvalidModel`).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from schemas.errors import LoomError

__all__ = ["MODEL_PART", "MaskWording", "Segmenter", "mask_from", "mask_source_of", "segmenter"]

#: The form part that carries an ONNX segmenter to use instead of the shipped one.
MODEL_PART = "model"


class Segmenter(Protocol):
    """What :func:`~perception.image.segmenter.load_segmenter` returns: image → cable mask."""

    def __call__(
        self, image: NDArray[np.generic], *, allow_empty: bool = ...
    ) -> NDArray[np.bool_]: ...


@dataclass(frozen=True, slots=True)
class MaskWording:
    """How a job kind words the errors of :func:`mask_from`."""

    error: type[LoomError]
    part: Callable[[str], str]  # "mask" -> "the form field 'mask'"
    unknown: Callable[[str], str]  # the source asked for -> the message
    background_hint: str = ""  # after the background part's name (" (or a station with one)")


def mask_source_of(
    files: dict[str, bytes], asked: str | None, *, fallback: str, wording: MaskWording
) -> str:
    """The mask source a job uses: the one asked for, else by the parts sent, else ``fallback``.

    With no source asked for, a ``mask`` part means ``given`` and a ``model`` part ``model``.
    A ``model`` part beside another source is refused (422 naming ``model``) rather than
    ignored: the caller meant the network to be used.
    """
    source = asked or ("given" if "mask" in files else "model" if MODEL_PART in files else fallback)
    if MODEL_PART in files and source != "model":
        raise wording.error(
            f"{wording.part(MODEL_PART)} is an ONNX segmenter, used only with mask_source "
            f"'model' (this request's mask_source: {source!r})",
            field=MODEL_PART,
            location="form",
        )
    return source


def mask_from(
    image: np.ndarray,
    files: dict[str, bytes],
    source: str,
    *,
    max_pixels: int,
    allow_empty: bool,
    wording: MaskWording,
) -> np.ndarray:
    """The cable mask from ``source``: the mask sent, the background difference, the colours,
    or the segmenter (the shipped one, or the part ``model``)."""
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
    if source == "model":
        try:
            return segmenter(files.get(MODEL_PART))(image, allow_empty=allow_empty)
        except LoomError as exc:
            if exc.location == "body":
                exc.location = "form"  # "model" and "image" are form parts, not body paths
            raise
    raise wording.error(wording.unknown(source), field="mask_source", location="form")


def segmenter(sent: bytes | None) -> Segmenter:
    """The segmenter of ``mask_source=model``: the ONNX file ``sent``, else the shipped one.

    Raises
    ------
    perception.image.model.InvalidModel
        ``sent`` is not an ONNX segmenter Loom can run (422 naming ``model``).
    """
    from service.settings import get_settings

    threads = get_settings().segmenter_threads
    if sent is None:
        from perception.image.segmenter import load_segmenter

        return load_segmenter(None, threads=threads)  # kept by the (warm) child once loaded
    # A sent file is one job's: loaded straight from its temporary file, not through
    # load_segmenter's cache, which would keep the last few uploads' sessions in the child.
    from perception.image.model import OnnxMaskModel

    with tempfile.TemporaryDirectory(prefix="loom-model-") as folder:
        path = Path(folder) / "model.onnx"
        path.write_bytes(sent)
        return OnnxMaskModel(path, threads=threads)  # the session holds the model: the file goes
