"""Training crops for the cable segmenter: the data sets' pictures, and composites of their cables.

Why composites: the dev sets show cables on few backgrounds (a grey table, black cloth, a
rendered cabin), and a network trained on them alone learns those tables, not cables (Loom's
colour rule scored PQ_dlo 0.06 on loose cables over office and printed backgrounds). So most
crops paste the cables of one picture, by its mask, over another background: a photograph or
printed page of scikit-image's bundled data, a procedural texture, or another picture of the
sets with its own cables (the label is then the union of both masks). Every crop is then jittered
as a camera would: scale, flips, colour and white balance, lighting gradients and shadows, blur,
sensor noise and JPEG artefacts. All draws come from one ``numpy`` generator, so a seed fixes the
whole sequence.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["Pair", "background_photos", "training_crop"]

#: The share of crops whose background is replaced.
COMPOSITE_SHARE = 0.6


@dataclass(frozen=True, slots=True)
class Pair:
    """One training picture: BGR ``image``, its bool cable ``mask``, and where it comes from."""

    name: str
    image: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    group: str = ""


def background_photos() -> list[NDArray[np.uint8]]:
    """scikit-image's bundled photographs and printed pages as BGR arrays (public domain/CC0).

    Only the files shipped inside the ``skimage.data`` package are read (no download).
    """
    import skimage.data

    folder = Path(skimage.data.__file__).parent
    photos = []
    for path in sorted(folder.glob("*")):
        if path.suffix.lower() not in (".png", ".jpg"):
            continue
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is not None and min(image.shape[:2]) >= 64:
            photos.append(np.asarray(image, np.uint8))
    return photos


def training_crop(
    pair: Pair,
    rng: np.random.Generator,
    *,
    size: int,
    others: Sequence[Pair] = (),
    photos: Sequence[NDArray[np.uint8]] = (),
    composite_share: float = COMPOSITE_SHARE,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """A ``size``² BGR crop of ``pair`` and its mask, jittered, often over a new background."""
    image, mask = _scaled_crop(pair.image, pair.mask, rng, size, on_cable=0.85)
    if rng.random() < composite_share:
        image, mask = _composite(image, mask, rng, size, others, photos)
    image = _photometric(image, rng)
    k = int(rng.integers(4))
    image, mask = np.rot90(image, k), np.rot90(mask, k)
    if rng.random() < 0.5:
        image, mask = image[:, ::-1], mask[:, ::-1]
    return np.ascontiguousarray(image), np.ascontiguousarray(mask)


def _scaled_crop(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    rng: np.random.Generator,
    size: int,
    *,
    on_cable: float,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """A crop at a random scale (½–1½ of the picture's own), centred on a cable most times."""
    scale = float(np.exp(rng.uniform(np.log(0.5), np.log(1.5))))
    window = max(8, round(size / scale))
    h, w = mask.shape
    if rng.random() < on_cable and mask.any():
        ys, xs = np.nonzero(mask)
        i = int(rng.integers(len(ys)))
        cy = int(ys[i]) + int(rng.integers(-window // 3, window // 3 + 1))
        cx = int(xs[i]) + int(rng.integers(-window // 3, window // 3 + 1))
    else:
        cy, cx = int(rng.integers(h)), int(rng.integers(w))
    y0 = int(np.clip(cy - window // 2, 0, max(h - window, 0)))
    x0 = int(np.clip(cx - window // 2, 0, max(w - window, 0)))
    img: NDArray[Any] = image[y0 : y0 + window, x0 : x0 + window]
    msk: NDArray[Any] = mask[y0 : y0 + window, x0 : x0 + window]
    ph, pw = window - img.shape[0], window - img.shape[1]
    if ph or pw:  # a picture smaller than the window: mirror it out
        img = cv2.copyMakeBorder(img, 0, ph, 0, pw, cv2.BORDER_REFLECT_101)
        msk = cv2.copyMakeBorder(msk.astype(np.uint8), 0, ph, 0, pw, cv2.BORDER_REFLECT_101) > 0
    interp = cv2.INTER_AREA if window > size else cv2.INTER_LINEAR
    img = cv2.resize(img, (size, size), interpolation=interp)
    soft = cv2.resize(msk.astype(np.float32), (size, size), interpolation=cv2.INTER_LINEAR)
    return np.asarray(img, np.uint8), soft >= 0.5


def _composite(
    image: NDArray[np.uint8],
    mask: NDArray[np.bool_],
    rng: np.random.Generator,
    size: int,
    others: Sequence[Pair],
    photos: Sequence[NDArray[np.uint8]],
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """The crop's cables (feathered by their mask) over another background."""
    choice = rng.random()
    label = mask
    if choice < 0.4 and photos:
        photo = photos[int(rng.integers(len(photos)))]
        background, _ = _scaled_crop(photo, np.zeros(photo.shape[:2], bool), rng, size, on_cable=0)
    elif choice < 0.7 or not others:
        background = _procedural(rng, size)
    else:
        other = others[int(rng.integers(len(others)))]
        background, other_mask = _scaled_crop(other.image, other.mask, rng, size, on_cable=0.5)
        label = mask | other_mask
    cables: NDArray[Any] = image
    if rng.random() < 0.5:  # another cable colour: hue turned, saturation and value scaled
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(np.int32)
        hsv[..., 0] = (hsv[..., 0] + int(rng.integers(180))) % 180
        hsv[..., 1] = np.clip(hsv[..., 1] * rng.uniform(0.5, 1.5), 0, 255)
        hsv[..., 2] = np.clip(hsv[..., 2] * rng.uniform(0.5, 1.3), 0, 255)
        cables = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR)
    alpha = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 0.7)[..., None]
    mixed = alpha * cables.astype(np.float32) + (1 - alpha) * background.astype(np.float32)
    if rng.random() < 0.5:  # a soft shadow of the cables on the new table
        dy, dx = rng.integers(-6, 7, size=2)
        shade = np.roll(cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 3), (dy, dx), (0, 1))
        mixed *= 1 - rng.uniform(0.2, 0.5) * shade[..., None] * (1 - alpha)
    return np.clip(mixed, 0, 255).astype(np.uint8), label


def _procedural(rng: np.random.Generator, size: int) -> NDArray[np.uint8]:
    """A table-like texture: a colour field, noise at several scales, blobs and stripes."""
    low = rng.uniform(0, 255, size=(int(rng.integers(2, 6)), int(rng.integers(2, 6)), 3))
    field: NDArray[Any] = cv2.resize(
        low.astype(np.float32), (size, size), interpolation=cv2.INTER_CUBIC
    )
    for cells, amp in ((8, 30.0), (32, 15.0), (size, 8.0)):
        noise = rng.normal(0, amp * rng.uniform(0, 1), size=(cells, cells, 1)).astype(np.float32)
        field += cv2.resize(noise, (size, size), interpolation=cv2.INTER_CUBIC)[..., None]
    canvas: NDArray[Any] = np.clip(field, 0, 255).astype(np.uint8)
    for _ in range(int(rng.integers(0, 6))):  # objects lying on the table
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        centre = tuple(int(c) for c in rng.integers(0, size, 2))
        axes = tuple(int(a) for a in rng.integers(size // 16, size // 3, 2))
        if rng.random() < 0.5:
            cv2.ellipse(canvas, centre, axes, float(rng.uniform(0, 180)), 0, 360, colour, -1)
        else:
            corner = (centre[0] + axes[0], centre[1] + axes[1])
            cv2.rectangle(canvas, centre, corner, colour, -1)
    if rng.random() < 0.3:  # wood grain or a printed pattern
        yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
        angle = rng.uniform(0, np.pi)
        period = rng.uniform(6, 40)
        wave = np.sin((np.cos(angle) * xx + np.sin(angle) * yy) * 2 * np.pi / period)
        canvas = np.clip(canvas + rng.uniform(5, 30) * wave[..., None], 0, 255).astype(np.uint8)
    return canvas


def _photometric(image: NDArray[np.uint8], rng: np.random.Generator) -> NDArray[np.uint8]:
    """What another camera and lighting make of the same scene."""
    x: NDArray[Any] = image.astype(np.float32)
    x = x * rng.uniform(0.8, 1.2, size=3) * rng.uniform(0.6, 1.4) + rng.uniform(-30, 30)
    if rng.random() < 0.4:  # a lighting gradient across the crop
        h, w = x.shape[:2]
        lo, hi = rng.uniform(0.6, 1.0), rng.uniform(1.0, 1.4)
        if rng.random() < 0.5:
            ramp = np.linspace(lo, hi, w, dtype=np.float32)[None, :]
        else:
            ramp = np.linspace(lo, hi, h, dtype=np.float32)[:, None]
        x *= ramp[..., None]
    if rng.random() < 0.25:  # a hard-edged shadow
        h, w = x.shape[:2]
        pts = rng.integers(0, max(h, w), size=(int(rng.integers(3, 6)), 2)).astype(np.int32)
        shadow: NDArray[Any] = np.zeros((h, w), np.float32)
        cv2.fillPoly(shadow, [pts], 1.0)
        shadow = cv2.GaussianBlur(shadow, (0, 0), rng.uniform(1, 6))
        x *= (1 - rng.uniform(0.3, 0.6) * shadow)[..., None]
    x = 255.0 * (np.clip(x, 0, 255) / 255.0) ** rng.uniform(0.7, 1.4)
    if rng.random() < 0.1:
        x[:] = x.mean(axis=2, keepdims=True)
    if rng.random() < 0.3:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.5, 1.5))
    if rng.random() < 0.3:
        x += rng.normal(0, rng.uniform(2, 10), size=x.shape).astype(np.float32)
    out: NDArray[Any] = np.clip(x, 0, 255).astype(np.uint8)
    if rng.random() < 0.3:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(40, 91))])
        if ok:
            out = np.asarray(cv2.imdecode(buf, cv2.IMREAD_COLOR))
    return np.asarray(out, np.uint8)
