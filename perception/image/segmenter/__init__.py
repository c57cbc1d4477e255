"""Loom's own cable segmenter: the network shipped in ``perception/image/models/``.

``mask_source="model"`` with no file named runs :data:`DEFAULT_MODEL` through
:class:`~perception.image.model.OnnxMaskModel` (onnxruntime only); the file says how to feed it
(:mod:`~perception.image.segmenter.metadata`). How it was trained, on what, and how well it
does is in ``docs/SEGMENTER.md``; ``make segmenter`` rebuilds it (:mod:`.training`, torch, the
training extra).

Submodules: :mod:`.network` (the architecture, torch), :mod:`.composite` (training crops and
composites), :mod:`.pairs` (image/mask pairs and their checks), :mod:`.training` (the loop and
the export), :mod:`.metadata` (what a file says of itself).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    from perception.image.model import OnnxMaskModel

__all__ = ["DEFAULT_MODEL", "load_segmenter"]

#: The shipped model (package data).
DEFAULT_MODEL: Final = Path(__file__).resolve().parent.parent / "models" / "cable_segmenter.onnx"


def load_segmenter(
    path: str | os.PathLike[str] | None = None, *, threads: int | None = None
) -> OnnxMaskModel:
    """The segmenter in ``path``, or the shipped one; loaded once per (file, threads).

    Raises
    ------
    InvalidModel
        The file is missing, not ONNX, or not a one-channel image network (422, ``model``).
    """
    from perception.image.model import InvalidModel

    target = Path(path) if path is not None else DEFAULT_MODEL
    if not target.is_file():
        where = "the shipped segmenter" if path is None else "the model file"
        raise InvalidModel(f"{where} {target} does not exist")
    stat = target.stat()
    return _load(str(target.resolve()), stat.st_mtime_ns, stat.st_size, threads)


@lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int, size: int, threads: int | None) -> OnnxMaskModel:
    """Sessions are costly to build (tens of ms): keep the last few, keyed by file version."""
    from perception.image.model import OnnxMaskModel

    del mtime_ns, size  # part of the cache key: a rewritten file is loaded anew
    return OnnxMaskModel(path, threads=threads)
