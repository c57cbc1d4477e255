"""Loaders for the evaluation sets of [CVF-DLO]_ (BWH, EWD, SBHC, LABD), one sample at a time.

Each set keeps the layout its authors published (``shared/data/README.md``); a loader finds
the files by pattern, pairs each image with its ground truth, and yields :class:`Sample`
values lazily, so that a whole set is never in memory. Files that miss a partner are
skipped and reported in :attr:`Dataset.warnings` (and logged); a folder without the layout,
an unreadable file or a size mismatch is an error that names the path.

Layouts (``root`` is the set's own folder, e.g. ``…/cvf-dlo/BWH``):

==========  ==========================================  =====================================
set         image / ground truth                        instances
==========  ==========================================  =====================================
``bwh``     ``imgs/b{2,3,4}_{k}.jpg``, ``masks/``        ``labels/{stem}_{i}.png``, one file
            (0/255); alternative ``masks_r101/``         per route (routes overlap)
``ewd``     ``test_imgs/c{1,2,3}_{k}.png``;              one per distinct non-black colour of
            alternatives ``test_masks_r50/``, ``_r101/``  ``test_labels/`` (BGRA); GT mask is
                                                        every non-black label pixel
``sbhc``    ``S{n}/images/img{k}.jpg``                   ids of ``S{n}/gt_labels/img{k}.npy``
                                                        (0 background); GT mask is ids > 0
``labd``    ``imgs/{stem}.png|jpg``, ``masks/{stem}``    ``labels/{stem}_{i}.png|jpg``, one
                                                        file per route (overlapping)
==========  ==========================================  =====================================

Images are read with OpenCV's default colour flag, so EXIF orientation applies (SBHC
``S2/img8.jpg`` is stored landscape and shown portrait, like its labels).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.errors import LoomError

__all__ = [
    "DATASET_NAMES",
    "SOFT_MASK_THRESHOLD",
    "Dataset",
    "DatasetError",
    "LayoutNotFound",
    "Sample",
    "SizeMismatch",
    "load_dataset",
    "open_dataset",
    "read_soft_mask",
]

_LOG = logging.getLogger(__name__)

#: The CVF-DLO authors binarise the DeepLabv3+ soft masks as ``value >= 31``
#: (``Evaluation/DICE_*.py``: ``pred[pred < 31] = 0``).
SOFT_MASK_THRESHOLD = 31


class DatasetError(LoomError):
    """A data-set folder whose files cannot be read as its layout."""

    status = 422
    title = "Invalid data set"


class LayoutNotFound(DatasetError):
    """A folder that does not hold the expected layout (the message names the folder)."""

    title = "Data-set layout not found"


class SizeMismatch(DatasetError):
    """An image and its ground truth differ in size (the message names the file)."""

    title = "Image and ground truth differ in size"


@dataclass(frozen=True, slots=True, eq=False)
class Sample:
    """One image of a set with its ground truth; arrays are read-only.

    Attributes
    ----------
    name : str
        The file stem, unique in the set (``b2_0``, ``c1_13``, ``S2_img8``, ``temp9``).
    tier : str
        Lower-case group: ``b2``–``b4`` (BWH, at most that many cables), ``c1``–``c3`` (EWD,
        background complexity), ``s1``–``s3`` (SBHC, number of cables), ``temp`` (LABD).
    image : (H, W, 3) ndarray of uint8
        BGR, as OpenCV reads it.
    gt_mask : (H, W) ndarray of bool
        Ground-truth DLO mask ``t`` of Eq. 12. On BWH it is the shipped mask, which is wider
        than the union of the route labels.
    instances : list of (H, W) ndarray of bool
        Ground-truth instances ``t_j`` of Eq. 13: one per route, possibly overlapping.
    masks : dict of str to Path
        Alternative (soft, 0–255) mask files by model, e.g. ``"r101"``, ``"r50"``; read them
        with :func:`read_soft_mask`.
    """

    name: str
    tier: str
    image: NDArray[np.uint8]
    gt_mask: NDArray[np.bool_]
    instances: list[NDArray[np.bool_]]
    masks: dict[str, Path] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the image.

        Returns
        -------
        (int, int)
        """
        return (int(self.image.shape[0]), int(self.image.shape[1]))


class Dataset:
    """The samples of one set, discovered up front and loaded one per access.

    Build one with :func:`open_dataset`. Iterating (or indexing) reads that sample's files;
    nothing is cached, so memory stays at one sample.

    Attributes
    ----------
    name : str
        ``bwh``, ``ewd``, ``sbhc`` or ``labd``.
    root : Path
        The set's folder.
    warnings : list of str
        One line per file skipped or ignored during discovery (also logged).
    """

    __slots__ = ("_entries", "_index", "_read", "name", "root", "warnings")

    def __init__(
        self,
        name: str,
        root: Path,
        entries: list[_Entry],
        read: Callable[[_Entry], Sample],
        warnings: list[str],
    ) -> None:
        self.name = name
        self.root = root
        self.warnings = warnings
        self._entries = entries
        self._read = read
        self._index = {e.name: k for k, e in enumerate(entries)}

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[Sample]:
        for entry in self._entries:
            yield self._read(entry)

    def __getitem__(self, key: int | str) -> Sample:
        """The sample at a position, or by name (``dataset["b2_29"]``)."""
        if isinstance(key, str):
            if key not in self._index:
                raise KeyError(f"no sample {key!r} in {self.name} at {self.root}")
            return self._read(self._entries[self._index[key]])
        return self._read(self._entries[key])

    def __repr__(self) -> str:
        return f"Dataset({self.name!r}, {str(self.root)!r}, {len(self)} samples)"

    @property
    def names(self) -> tuple[str, ...]:
        """Sample names in iteration order (natural order of tier, then number).

        Returns
        -------
        tuple of str
        """
        return tuple(e.name for e in self._entries)

    @property
    def tiers(self) -> dict[str, int]:
        """Number of samples per tier, in natural tier order.

        Returns
        -------
        dict of str to int
        """
        counts = Counter(e.tier for e in self._entries)
        return {t: counts[t] for t in sorted(counts, key=_natural_key)}


#: The names :func:`load_dataset` accepts.
DATASET_NAMES = ("bwh", "ewd", "sbhc", "labd")


def open_dataset(name: str, root: Path | str) -> Dataset:
    """Discover the samples of a set under ``root``; read no image yet.

    Parameters
    ----------
    name : {'bwh', 'ewd', 'sbhc', 'labd'}
        The layout (case-insensitive).
    root : Path or str
        The set's own folder, e.g. ``…/cvf-dlo/BWH``; any copy of the layout works, with
        more or fewer images than the published one.

    Returns
    -------
    Dataset
        Samples in natural order of tier, then number; files without their partner are
        left out and listed in ``Dataset.warnings``.

    Raises
    ------
    ValueError
        If ``name`` is not a known set.
    LayoutNotFound
        If ``root`` lacks the layout's folders or holds no image of the pattern.
    """
    key = name.lower()
    if key not in _LAYOUTS:
        raise ValueError(f"name must be one of {', '.join(DATASET_NAMES)}, got {name!r}")
    folder = Path(root)
    if not folder.is_dir():
        raise LayoutNotFound(f"{folder}: no such folder (expected the {key.upper()} set)")
    discover, read = _LAYOUTS[key]
    warnings: list[str] = []
    entries = discover(folder, warnings)
    entries.sort(key=lambda e: (_natural_key(e.tier), _natural_key(e.name)))
    for line in warnings:
        _LOG.warning("%s", line)
    return Dataset(key, folder, entries, read, warnings)


def load_dataset(name: str, root: Path | str) -> Iterator[Sample]:
    """Iterate over the samples of a set, reading one at a time.

    The iterator form of :func:`open_dataset` (same parameters and errors, raised at the
    call, not at the first ``next``); use that one to see the warnings or the counts.

    Parameters
    ----------
    name : str
        One of :data:`DATASET_NAMES` (case-insensitive).
    root : Path or str
        The set's own folder.

    Returns
    -------
    iterator of Sample

    Examples
    --------
    >>> for sample in load_dataset("bwh", data / "cvf-dlo" / "BWH"):  # doctest: +SKIP
    ...     print(sample.name, sample.tier, len(sample.instances))
    """
    return iter(open_dataset(name, root))


def read_soft_mask(path: Path | str, *, shape: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """Read an alternative (DeepLabv3+) soft mask, 0–255, fitted to an image's size.

    Parameters
    ----------
    path : Path or str
        A file of :attr:`Sample.masks`.
    shape : (int, int), optional
        ``(H, W)`` of the image. The EWD soft masks are all 640×360, also for the six
        images of 639×360 or 640×359; such a mask is resized (bilinear) to ``shape``, since
        it is a network output over the whole field of view.

    Returns
    -------
    (H, W) ndarray of uint8
        Binarise with ``>= SOFT_MASK_THRESHOLD`` to score as the authors did.

    Raises
    ------
    DatasetError
        If the file cannot be read.
    """
    file = Path(path)
    soft = cv2.imread(str(file), cv2.IMREAD_GRAYSCALE)
    if soft is None:
        raise DatasetError(f"{file}: not a readable image")
    if shape is not None and soft.shape != tuple(shape):
        soft = cv2.resize(soft, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    return np.asarray(soft, dtype=np.uint8)


# --------------------------------------------------------------------------- discovery


@dataclass(frozen=True, slots=True)
class _Entry:
    """Where one sample's files are; ``truth`` is the mask, label image or id map."""

    name: str
    tier: str
    image: Path
    truth: Path
    labels: tuple[Path, ...] = ()
    masks: Mapping[str, Path] = field(default_factory=dict)


_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_JPEG_SUFFIXES = (".jpg", ".jpeg")
_TIERED_STEM = re.compile(r"^([A-Za-z]+\d*)_(\d+)$")  # b2_13, c3_7
_ROUTE_STEM = re.compile(r"^(.+)_(\d+)$")  # {stem}_{i}
_SBHC_SET = re.compile(r"^[Ss](\d+)$")
_SBHC_STEM = re.compile(r"^img(\d+)$")


def _discover_bwh(root: Path, warnings: list[str]) -> list[_Entry]:
    _require(root, "BWH", ("imgs", "masks", "labels"))
    images = _files(root / "imgs", warnings, pattern=_TIERED_STEM, what="BWH image")
    masks = _files(root / "masks", warnings)
    soft = _files(root / "masks_r101", warnings) if (root / "masks_r101").is_dir() else {}
    routes = _routes(root / "labels", warnings)
    if not images:
        raise LayoutNotFound(f"{root / 'imgs'}: no BWH image named like b2_0.jpg")
    _orphans(warnings, "mask", masks, images)
    _orphans(warnings, "route labels", routes, images)
    entries = []
    for stem, image in images.items():
        if stem not in masks:
            _skip(warnings, image, f"no mask {root / 'masks' / stem}.png")
        elif stem not in routes:
            _skip(warnings, image, f"no route labels {root / 'labels' / stem}_<i>.png")
        else:
            extra = {"r101": soft[stem]} if stem in soft else {}
            if soft and stem not in soft:
                warnings.append(f"{image}: no soft mask in {root / 'masks_r101'}")
            entries.append(
                _Entry(stem, _tier(stem), image, masks[stem], routes[stem], extra),
            )
    return entries


def _discover_ewd(root: Path, warnings: list[str]) -> list[_Entry]:
    _require(root, "EWD", ("test_imgs", "test_labels"))
    images = _files(root / "test_imgs", warnings, pattern=_TIERED_STEM, what="EWD image")
    labels = _files(root / "test_labels", warnings)
    soft = {
        key: _files(root / folder, warnings)
        for key, folder in (("r50", "test_masks_r50"), ("r101", "test_masks_r101"))
        if (root / folder).is_dir()
    }
    if not images:
        raise LayoutNotFound(f"{root / 'test_imgs'}: no EWD image named like c1_0.png")
    _orphans(warnings, "label image", labels, images)
    entries = []
    for stem, image in images.items():
        if stem not in labels:
            _skip(warnings, image, f"no label image {root / 'test_labels' / stem}.png")
            continue
        extra = {key: files[stem] for key, files in soft.items() if stem in files}
        for key in soft.keys() - extra.keys():
            warnings.append(f"{image}: no {key} soft mask")
        entries.append(_Entry(stem, _tier(stem), image, labels[stem], (), extra))
    return entries


def _discover_sbhc(root: Path, warnings: list[str]) -> list[_Entry]:
    sets = sorted(
        (p for p in root.iterdir() if p.is_dir() and _SBHC_SET.match(p.name)),
        key=lambda p: _natural_key(p.name),
    )
    sets = [s for s in sets if (s / "images").is_dir() and (s / "gt_labels").is_dir()]
    if not sets:
        raise LayoutNotFound(
            f"{root}: no SBHC layout (expected S1/images/ and S1/gt_labels/, …)"
            + _hint(root, "SBHC")
        )
    entries = []
    found = 0
    for folder in sets:
        images = _files(folder / "images", warnings, pattern=_SBHC_STEM, what="SBHC image")
        found += len(images)
        ids = {p.stem: p for p in sorted((folder / "gt_labels").glob("*.npy"))}
        _orphans(warnings, "id map", ids, images)
        for stem, image in images.items():
            if stem not in ids:
                _skip(warnings, image, f"no id map {folder / 'gt_labels' / stem}.npy")
                continue
            name = f"{folder.name}_{stem}"
            entries.append(_Entry(name, folder.name.lower(), image, ids[stem]))
    if not found:
        raise LayoutNotFound(f"{root}: no SBHC image named like S1/images/img0.jpg")
    return entries


def _discover_labd(root: Path, warnings: list[str]) -> list[_Entry]:
    _require(root, "LABD", ("imgs", "masks", "labels"))
    images = _files(root / "imgs", warnings)
    masks = _files(root / "masks", warnings)
    routes = _routes(root / "labels", warnings)
    if not masks:
        raise LayoutNotFound(f"{root / 'masks'}: no LABD mask")
    _orphans(warnings, "route labels", routes, masks)
    entries = []
    for stem, mask in masks.items():
        if stem not in images:
            _skip(warnings, mask, f"no image {root / 'imgs' / stem}.png|jpg")
        elif stem not in routes:
            _skip(warnings, mask, f"no route labels {root / 'labels' / stem}_<i>.png|jpg")
        else:
            entries.append(_Entry(stem, _tier(stem), images[stem], mask, routes[stem]))
    for stem, image in images.items():
        if stem not in masks:
            _skip(warnings, image, f"no mask {root / 'masks' / stem}.png")
    return entries


def _require(root: Path, layout: str, folders: tuple[str, ...]) -> None:
    missing = [f for f in folders if not (root / f).is_dir()]
    if missing:
        raise LayoutNotFound(
            f"{root}: no {layout} layout (missing {', '.join(f + '/' for f in missing)})"
            + _hint(root, layout)
        )


def _hint(root: Path, layout: str) -> str:
    for child in (layout, f"{layout}_Syn"):
        if (root / child).is_dir():
            return f"; did you mean {root / child}?"
    return ""


def _files(
    folder: Path,
    warnings: list[str],
    *,
    pattern: re.Pattern[str] | None = None,
    what: str = "",
) -> dict[str, Path]:
    """Image files of ``folder`` by stem; names off the pattern are ignored with a warning."""
    out: dict[str, Path] = {}
    files = [p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES and p.is_file()]
    for path in sorted(files, key=lambda p: (p.stem, _IMAGE_SUFFIXES.index(p.suffix.lower()))):
        if pattern is not None and not pattern.match(path.stem):
            warnings.append(f"{path}: ignored, not named like a {what}")
        elif path.stem in out:  # the lossless suffix first: .png before .jpg
            warnings.append(f"{path}: ignored, {out[path.stem].name} has the same stem")
        else:
            out[path.stem] = path
    return out


def _routes(folder: Path, warnings: list[str]) -> dict[str, tuple[Path, ...]]:
    """Route label files ``{stem}_{i}`` grouped by stem, each group in order of ``i``."""
    groups: dict[str, list[tuple[int, Path]]] = {}
    for stem, path in _files(folder, warnings).items():
        match = _ROUTE_STEM.match(stem)
        if match is None:
            warnings.append(f"{path}: ignored, not named like a route label {{stem}}_{{i}}")
            continue
        groups.setdefault(match.group(1), []).append((int(match.group(2)), path))
    return {stem: tuple(p for _, p in sorted(items)) for stem, items in groups.items()}


def _orphans(
    warnings: list[str], what: str, files: Mapping[str, object], images: Mapping[str, Path]
) -> None:
    for stem in sorted(files.keys() - images.keys(), key=_natural_key):
        warnings.append(f"{what} {stem!r} ignored: no image of that name")


def _skip(warnings: list[str], path: Path, reason: str) -> None:
    warnings.append(f"{path}: skipped, {reason}")


def _tier(stem: str) -> str:
    """``b2`` of ``b2_13``; the leading letters otherwise (``temp`` of ``temp9``)."""
    match = _TIERED_STEM.match(stem)
    if match is not None:
        return match.group(1).lower()
    lead = re.match(r"\D+", stem)
    return (lead.group(0) if lead else stem).rstrip("_-").lower()


def _natural_key(text: str) -> tuple[tuple[int, int | str], ...]:
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"(\d+)", text) if part
    )


# --------------------------------------------------------------------------- reading


def _read_routes_sample(entry: _Entry) -> Sample:
    """BWH and LABD: a binary mask file and one file per route."""
    image = _read_image(entry.image)
    gt_mask = _read_foreground(entry.truth)
    _check_size(entry.truth, gt_mask.shape, entry.image, image.shape)
    instances = []
    for path in entry.labels:
        route = _read_foreground(path)
        _check_size(path, route.shape, entry.image, image.shape)
        instances.append(route)
    return _sample(entry, image, gt_mask, instances)


def _read_ewd_sample(entry: _Entry) -> Sample:
    """EWD: one colour-coded label image; every distinct non-black colour is a wire."""
    image = _read_image(entry.image)
    label = cv2.imread(str(entry.truth), cv2.IMREAD_UNCHANGED)
    if label is None:
        raise DatasetError(f"{entry.truth}: not a readable image")
    _check_size(entry.truth, label.shape[:2], entry.image, image.shape)
    if label.ndim == 2:
        code = label.astype(np.int64)
    else:  # BGR(A): pack the colour channels into one integer; alpha is ignored
        bgr = label[..., :3].astype(np.int64)
        code = (bgr[..., 0] << 16) | (bgr[..., 1] << 8) | bgr[..., 2]
    gt_mask = code != 0
    colours = np.unique(code[gt_mask])
    return _sample(entry, image, gt_mask, [code == c for c in colours])


def _read_sbhc_sample(entry: _Entry) -> Sample:
    """SBHC: an id map, 0 background and 1..N the cables."""
    image = _read_image(entry.image)
    try:
        ids = np.load(entry.truth, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{entry.truth}: not a readable .npy id map ({exc})") from exc
    if ids.ndim != 2 or not np.issubdtype(ids.dtype, np.integer):
        raise DatasetError(
            f"{entry.truth}: expected a 2-D integer id map, got {ids.dtype} of shape {ids.shape}"
        )
    _check_size(entry.truth, ids.shape, entry.image, image.shape)
    values = np.unique(ids)
    return _sample(entry, image, ids > 0, [ids == v for v in values if v > 0])


def _read_image(path: Path) -> NDArray[np.uint8]:
    # The default flag (IMREAD_COLOR) applies EXIF orientation, as the labels expect.
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise DatasetError(f"{path}: not a readable image")
    return np.asarray(image, dtype=np.uint8)


def _read_foreground(path: Path) -> NDArray[np.bool_]:
    """A mask or route file as bool: non-black for PNG, largest channel ≥ 128 for JPEG.

    JPEG compression smears colour into the black background, so JPEG labels need a
    threshold; lossless files are exact and any non-black pixel counts.
    """
    jpeg = path.suffix.lower() in _JPEG_SUFFIXES
    pixels = cv2.imread(str(path), cv2.IMREAD_COLOR if jpeg else cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise DatasetError(f"{path}: not a readable image")
    if pixels.ndim == 3:  # the largest colour channel; alpha is not foreground
        channels = [pixels[..., c] for c in range(min(3, pixels.shape[2]))]
        pixels = np.maximum.reduce(channels)  # ~20× faster than .max(axis=2)
    return np.asarray(pixels >= 128 if jpeg else pixels > 0)


def _check_size(
    path: Path, shape: tuple[int, ...], image_path: Path, image_shape: tuple[int, ...]
) -> None:
    if tuple(shape[:2]) != tuple(image_shape[:2]):
        h, w = shape[:2]
        ih, iw = image_shape[:2]
        raise SizeMismatch(f"{path}: {w}×{h} px, but its image {image_path} is {iw}×{ih} px")


def _sample(
    entry: _Entry,
    image: NDArray[np.uint8],
    gt_mask: NDArray[np.bool_],
    instances: list[NDArray[np.bool_]],
) -> Sample:
    for array in (image, gt_mask, *instances):
        array.setflags(write=False)
    return Sample(entry.name, entry.tier, image, gt_mask, instances, dict(entry.masks))


_Layout = tuple[Callable[[Path, list[str]], list[_Entry]], Callable[[_Entry], Sample]]

_LAYOUTS: dict[str, _Layout] = {
    "bwh": (_discover_bwh, _read_routes_sample),
    "ewd": (_discover_ewd, _read_ewd_sample),
    "sbhc": (_discover_sbhc, _read_sbhc_sample),
    "labd": (_discover_labd, _read_routes_sample),
}
