"""Image/mask pairs to train the segmenter on: a station's folders, and the held-out split.

A station's pairs are matched by file stem (``images/part_07.jpg`` with ``masks/part_07.png``);
every problem names its file, because the person who gathered the pictures has to fix it there:
an unreadable file, a mask of another size than its image, an empty mask (a picture without a
cable teaches nothing the backgrounds do not), or fewer than :data:`MIN_PAIRS` pairs in all.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.image.segmenter.composite import Pair
from schemas.errors import LoomError

__all__ = [
    "MIN_PAIRS",
    "TrainingDataError",
    "folder_pairs",
    "split_holdout",
]

#: The fewest pairs training accepts: one held out, the rest to learn from.
MIN_PAIRS: Final = 4
_SUFFIXES: Final = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class TrainingDataError(LoomError):
    """Training pictures that cannot be used; the message names the file or folder."""

    status = 422
    title = "Unusable training data"


def folder_pairs(images: Path, masks: Path, *, max_pixels: int) -> list[Pair]:
    """Every image of ``images`` with the mask of the same stem in ``masks``.

    Raises
    ------
    TrainingDataError
        A folder is missing, an image has no mask (or the other way round), a file cannot be
        read or exceeds ``max_pixels``, a mask's size differs from its image's, a mask is empty,
        or fewer than :data:`MIN_PAIRS` pairs remain.
    """
    found_images = _by_stem(images, "images")
    found_masks = _by_stem(masks, "masks")
    missing = sorted(set(found_images) - set(found_masks))
    if missing:
        raise TrainingDataError(
            f"{found_images[missing[0]]} has no mask in {masks} (a mask of the same stem)",
            field="masks",
        )
    pairs = []
    for stem in sorted(found_images):
        path, mask_path = found_images[stem], found_masks[stem]
        image = _read(path, max_pixels)
        gray = _read(mask_path, max_pixels)
        if gray.shape[:2] != image.shape[:2]:
            raise TrainingDataError(
                f"{mask_path} is {gray.shape[1]}×{gray.shape[0]} but its image {path.name} is "
                f"{image.shape[1]}×{image.shape[0]}",
                field="masks",
            )
        mask = gray.max(axis=2) > 127 if gray.ndim == 3 else gray > 127
        if not mask.any():
            raise TrainingDataError(f"{mask_path} is empty (no pixel above 127)", field="masks")
        pairs.append(Pair(stem, image, mask, group=images.name))
    if len(pairs) < MIN_PAIRS:
        raise TrainingDataError(
            f"{images} holds {len(pairs)} image/mask pair(s); training needs at least {MIN_PAIRS}",
            field="images",
        )
    return pairs


def split_holdout(pairs: Sequence[Pair], fraction: float) -> tuple[list[Pair], list[Pair]]:
    """``(train, held_out)``: every ``1/fraction``-th pair of each group, in name order, held out.

    Deterministic and spread over each set (its tiers and backgrounds), so the held-out score
    is the same on every run and covers every set.
    """
    if not 0 <= fraction < 1:
        raise ValueError(f"the held-out fraction must be within [0, 1), got {fraction!r}")
    train: list[Pair] = []
    held: list[Pair] = []
    groups: dict[str, list[Pair]] = {}
    for pair in pairs:
        groups.setdefault(pair.group, []).append(pair)
    for members in groups.values():
        members = sorted(members, key=lambda p: p.name)
        count = round(fraction * len(members))
        if fraction and len(members) > 1:
            count = max(count, 1)
        step = len(members) / count if count else 0
        chosen = {int(i * step + step / 2) for i in range(count)}
        for i, pair in enumerate(members):
            (held if i in chosen else train).append(pair)
    return train, held


def _by_stem(folder: Path, field: str) -> dict[str, Path]:
    if not folder.is_dir():
        raise TrainingDataError(f"{folder} is not a folder", field=field)
    found: dict[str, Path] = {}
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in _SUFFIXES:
            if path.stem in found:
                raise TrainingDataError(
                    f"{path} and {found[path.stem].name} share the stem {path.stem!r}", field=field
                )
            found[path.stem] = path
    return found


def _read(path: Path, max_pixels: int) -> NDArray[np.uint8]:
    from perception.image.io import read_image

    try:
        return read_image(path, field=path.name, max_pixels=max_pixels)
    except LoomError as exc:  # unreadable, not an image, or too large
        raise TrainingDataError(f"{path}: {exc}", field="images") from exc
