"""Route masks taken from the cable mask itself: every foreground pixel to its nearest element.

The *elements* of an image are its skeleton paths and its connections (End Pairs), each
connection drawn as the straight run of pixels that bridges its junction's disc. A
breadth-first growth from every element pixel through the foreground (8-neighbour steps, numba,
on the mask's bounding box) gives each foreground pixel its nearest element *within the mask*
(so a pixel never goes to a cable across a gap of background); a route's mask is then the
foreground pixels whose element is on the route. Nothing is drawn with a radius, so a route is
exactly as wide as the mask around it, two touching parallel cables split along their middle,
a trunk shared by several routes belongs to each of them, and the routes of an image together
cover the mask (up to specks with no skeleton, which no growth reaches).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence

import cv2
import numpy as np
from numba import njit
from numpy.typing import NDArray

from perception.dlo.skeleton import PathEnd, Skeleton

__all__ = ["ElementMasks"]

#: A cable's colour is the median of every this-many-th pixel of its paths (thousands of
#: samples on a cable of tens of thousands of pixels; the median settles long before).
CABLE_SAMPLE_STEP: int = 16


class ElementMasks:
    """Nearest-element labelling of one image's foreground (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton
    connections : sequence of (PathEnd, PathEnd)
        The bridges (the route graph's ends, which must be PathEnds); connection ``k`` is
        element ``len(skeleton.paths) + k``.
    """

    def __init__(
        self,
        skeleton: Skeleton,
        connections: Sequence[tuple[Hashable, Hashable]],
    ) -> None:
        self.skeleton = skeleton
        self.n_paths = len(skeleton.paths)
        h, w = skeleton.shape
        bx, by, bw, bh = cv2.boundingRect(skeleton.mask.view(np.uint8))
        self.r0, self.c0 = max(by - 1, 0), max(bx - 1, 0)
        r1, c1 = min(by + bh + 1, h), min(bx + bw + 1, w)
        fg = skeleton.mask[self.r0 : r1, self.c0 : c1]
        # labels of the box with one more pixel all round: −1 unlabelled foreground, −2
        # background (the margin too, so the growth needs no bounds checks)
        labels = _blank_labels(fg.view(np.uint8))
        off = np.array([self.r0 - 1, self.c0 - 1])
        ends = np.empty((len(connections), 4), dtype=np.intp)
        for k, (a, b) in enumerate(connections):
            assert isinstance(a, PathEnd) and isinstance(b, PathEnd)
            ends[k] = (*a.pixel, *b.pixel)
        box = np.array([self.r0, self.c0, self.r0, self.c0])
        _draw_segments(labels, ends - box, self.n_paths)  # box coordinates: see its notes
        if skeleton.paths:  # paths win over bridges where they meet
            px = np.concatenate([p.pixels for p in skeleton.paths]) - off
            ids = np.repeat(
                np.arange(self.n_paths, dtype=np.int32), [len(p) for p in skeleton.paths]
            )
            _draw_pixels(labels, px, ids)
        # every labelled foreground pixel, in the order reached: its flat index in the box
        # and in the whole image (for mask()), and its element
        self.flat, self._full, self.element = _grow(labels, fg.view(np.uint8), self.r0, self.c0, w)
        self.n_elements = self.n_paths + len(connections)
        self.shape = fg.shape

    def give_crossings_to_top(
        self,
        image: NDArray[np.uint8],
        crossings: Sequence[tuple[int, int, Sequence[int], Sequence[int]]],
        *,
        min_contrast: float,
    ) -> None:
        """Give the pixels of each crossing to the cable they show, judged by colour.

        At a crossing the cable on top hides the other, so the pixels around its centre (those
        nearest to the two bridges) show its colour, and nearness to the bridges splits them
        wrongly. Each crossing is ``(bridge a, bridge b, paths of a's cable, paths of b's
        cable)`` (element numbers); a cable's colour is the median CIE Lab colour of its
        paths' pixels (every :data:`CABLE_SAMPLE_STEP`-th). Where the two cables differ by more
        than ``min_contrast``, each of the bridges' pixels goes to the bridge whose cable's
        colour is nearer to its own; otherwise they stay split by nearness.

        Parameters
        ----------
        image : (H, W, 3) ndarray of uint8
            The source image, BGR.
        crossings : sequence of (int, int, sequence of int, sequence of int)
            As above.
        min_contrast : float
            CIE Lab distance (OpenCV's 8-bit scale) the two cables' colours must exceed.
        """
        if not crossings:
            return
        # the samples of every cable and the bridges' pixels of every crossing, converted to
        # Lab in one call (the contrast and the reassignment below only read them)
        keys = list(dict.fromkeys(tuple(sorted(set(p))) for c in crossings for p in c[2:]))
        samples = []
        for key in keys:
            lut = np.zeros(self.n_elements + 1, dtype=bool)
            lut[list(key)] = True
            samples.append(_every_nth(self.element, lut, CABLE_SAMPLE_STEP))
        is_bridge = np.zeros(self.n_elements + 1, dtype=bool)
        for a, b, _, _ in crossings:
            is_bridge[[a, b]] = True
        at = np.flatnonzero(is_bridge[self.element])
        at = at[np.argsort(self.element[at], kind="stable")]
        bounds = np.searchsorted(self.element[at], np.arange(self.n_elements + 1))
        centres = [
            np.concatenate([at[bounds[a] : bounds[a + 1]], at[bounds[b] : bounds[b + 1]]])
            for a, b, _, _ in crossings
        ]
        parts = samples + centres
        cuts = np.cumsum([len(p) for p in parts])[:-1]
        lab = np.split(self._lab(image, np.concatenate(parts)), cuts)
        colour_of = {
            key: np.median(part, axis=0) if len(part) else None
            for key, part in zip(keys, lab[: len(keys)], strict=True)
        }
        for (a, b, cable_a, cable_b), centre, px in zip(
            crossings, centres, lab[len(keys) :], strict=True
        ):
            ca = colour_of[tuple(sorted(set(cable_a)))]
            cb = colour_of[tuple(sorted(set(cable_b)))]
            if ca is None or cb is None or float(np.linalg.norm(ca - cb)) <= min_contrast:
                continue
            if centre.size == 0:
                continue
            nearer_a = np.linalg.norm(px - ca, axis=1) <= np.linalg.norm(px - cb, axis=1)
            self.element[centre] = np.where(nearer_a, a, b)

    def _lab(self, image: NDArray[np.uint8], idx: NDArray[np.intp]) -> NDArray[np.float64]:
        """CIE Lab (OpenCV's 8-bit scale) of the labelled pixels ``idx``, one row each."""
        bgr = np.take(image.reshape(-1, 3), self._full[idx], axis=0).reshape(-1, 1, 3)
        out = cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB)
        return out.reshape(-1, 3).astype(np.float64)

    def mask(self, elements: Iterable[int]) -> NDArray[np.bool_]:
        """Full-size mask of the foreground pixels nearest to any of ``elements``.

        Parameters
        ----------
        elements : iterable of int
            Element numbers (paths, then connections).

        Returns
        -------
        (H, W) ndarray of bool
        """
        lut = np.zeros(self.n_elements + 1, dtype=bool)
        idx = np.fromiter(elements, dtype=np.intp)
        if idx.size:
            lut[idx] = True
        out = np.zeros(self.skeleton.shape, dtype=bool)
        _paint(out.ravel(), self._full, self.element, lut)
        return out

    def pixels(self, element: int) -> NDArray[np.intp]:
        """``(N, 2)`` ``(row, col)`` of the foreground pixels nearest to one element.

        Parameters
        ----------
        element : int
            An element number.

        Returns
        -------
        (N, 2) ndarray of intp
        """
        full = self._full[self.element == element]
        w = self.skeleton.shape[1]
        return np.stack([full // w, full % w], axis=1).astype(np.intp)


@njit(cache=True, nogil=True)
def _every_nth(element: NDArray[np.int32], lut: NDArray[np.bool_], step: int) -> NDArray[np.intp]:
    """``np.flatnonzero(lut[element])[::step]`` in one pass."""
    out = np.empty((len(element) + step - 1) // step, dtype=np.intp)
    seen = 0
    k = 0
    for i in range(len(element)):
        if lut[element[i]]:
            if seen % step == 0:
                out[k] = i
                k += 1
            seen += 1
    return out[:k]


@njit(cache=True, nogil=True)
def _paint(
    out: NDArray[np.bool_],
    full: NDArray[np.intp],
    element: NDArray[np.int32],
    lut: NDArray[np.bool_],
) -> None:
    """Set ``out[full[i]]`` where ``lut[element[i]]``: one pass, no crop to copy."""
    for i in range(len(full)):
        if lut[element[i]]:
            out[full[i]] = True


@njit(cache=True, nogil=True)
def _draw_segments(labels: NDArray[np.int32], ends: NDArray[np.intp], first: int) -> None:
    """Label ``first + k`` on the straight 8-connected line of pixels ``ends[k]`` =
    ``(row a, col a, row b, col b)``, both ends included, in order (a later line wins).

    ``ends`` are in box coordinates, ``labels`` has one pixel of margin: the line is rounded
    (half to even) where the coordinates are the box's, as it always was, then shifted.
    """
    for k in range(len(ends)):
        ar, ac, br, bc = ends[k, 0], ends[k, 1], ends[k, 2], ends[k, 3]
        n = max(abs(br - ar), abs(bc - ac))
        div = max(n, 1)
        for i in range(n + 1):
            t = i / div
            r = int(np.rint(ar + t * (br - ar)))
            c = int(np.rint(ac + t * (bc - ac)))
            labels[r + 1, c + 1] = first + k


@njit(cache=True, nogil=True)
def _draw_pixels(labels: NDArray[np.int32], px: NDArray[np.intp], ids: NDArray[np.int32]) -> None:
    """``labels[px[i]] = ids[i]`` in order (a later pixel wins)."""
    for i in range(len(px)):
        labels[px[i, 0], px[i, 1]] = ids[i]


@njit(cache=True, nogil=True)
def _blank_labels(fg: NDArray[np.uint8]) -> NDArray[np.int32]:
    """``(h + 2, w + 2)`` labels: −1 on the foreground of ``fg`` (offset by one), −2 elsewhere."""
    h, w = fg.shape
    labels = np.full((h + 2, w + 2), -2, dtype=np.int32)
    for r in range(h):
        for c in range(w):
            if fg[r, c]:
                labels[r + 1, c + 1] = -1
    return labels


@njit(cache=True, nogil=True)
def _grow(
    labels: NDArray[np.int32], fg: NDArray[np.uint8], r0: int, c0: int, full_w: int
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.int32]]:
    """Multi-source breadth-first labelling of the foreground from the labelled pixels.

    ``labels`` is :func:`_blank_labels` with the sources drawn in (labels ≥ 0), ``fg`` the
    unpadded mask, whose box starts at ``(r0, c0)`` of an image ``full_w`` wide. Returns,
    for every labelled foreground pixel (the sources first, in row-major order; a bridge's
    pixels off the mask are sources but not returned), its flat index in ``fg``, in the
    image, and its label. With the background margin, a step is one flat offset and one
    test; the queue carries each pixel's row, so nothing is divided.
    """
    h, w = labels.shape
    flat = labels.ravel()
    queue = np.empty(h * w, dtype=np.int64)
    rows = np.empty(h * w, dtype=np.int64)
    n_fg = 0
    for r in range(h - 2):
        for c in range(w - 2):
            n_fg += fg[r, c] != 0
    box = np.empty(n_fg, dtype=np.intp)
    full = np.empty(n_fg, dtype=np.intp)
    element = np.empty(n_fg, dtype=np.int32)
    n = 0
    m = 0
    for r in range(1, h - 1):
        for c in range(1, w - 1):
            p = r * w + c
            if flat[p] >= 0:
                queue[n] = p
                rows[n] = r
                n += 1
                if fg[r - 1, c - 1]:
                    box[m] = (r - 1) * (w - 2) + c - 1
                    full[m] = (r - 1 + r0) * full_w + c - 1 + c0
                    element[m] = flat[p]
                    m += 1
    head = 0
    while head < n:
        p = queue[head]
        r = rows[head]
        head += 1
        lab = flat[p]
        for dr in (-1, 0, 1):
            rr = r + dr
            base = p + dr * w
            for dc in (-1, 0, 1):
                q = base + dc
                if flat[q] == -1:
                    flat[q] = lab
                    queue[n] = q
                    rows[n] = rr
                    n += 1
                    cc = q - rr * w
                    box[m] = (rr - 1) * (w - 2) + cc - 1
                    full[m] = (rr - 1 + r0) * full_w + cc - 1 + c0
                    element[m] = lab
                    m += 1
    return box[:m], full[:m], element[:m]
