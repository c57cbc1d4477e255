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

from perception.skeleton import PathEnd, Skeleton

__all__ = ["ElementMasks"]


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
        rows = np.flatnonzero(skeleton.mask.any(axis=1))
        cols = np.flatnonzero(skeleton.mask.any(axis=0))
        self.r0, self.c0 = max(int(rows[0]) - 1, 0), max(int(cols[0]) - 1, 0)
        r1, c1 = min(int(rows[-1]) + 2, h), min(int(cols[-1]) + 2, w)
        fg = skeleton.mask[self.r0 : r1, self.c0 : c1]
        labels = np.full(fg.shape, -1, dtype=np.int32)
        off = np.array([self.r0, self.c0])
        for k, (a, b) in enumerate(connections):
            assert isinstance(a, PathEnd) and isinstance(b, PathEnd)
            line = _segment(np.array(a.pixel) - off, np.array(b.pixel) - off)
            labels[line[:, 0], line[:, 1]] = self.n_paths + k
        for p in skeleton.paths:  # paths win over bridges where they meet
            labels[p.pixels[:, 0] - self.r0, p.pixels[:, 1] - self.c0] = p.index
        fg8 = np.ascontiguousarray(fg, dtype=np.uint8)
        reached = _grow(labels, fg8)  # every labelled pixel, in the order reached
        reached = reached[fg8.ravel()[reached] > 0]
        self.n_elements = self.n_paths + len(connections)
        self.shape = fg.shape
        self.flat = reached.astype(np.intp)
        self.element = labels.ravel()[reached]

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
        paths' pixels. Where the two cables differ by more than ``min_contrast``, each of the
        bridges' pixels goes to the bridge whose cable's colour is nearer to its own;
        otherwise they stay split by nearness.
        """
        if not crossings:
            return
        w = self.shape[1]

        def lab_of(idx: NDArray[np.intp]) -> NDArray[np.float64]:
            flat = self.flat[idx]
            bgr = image[self.r0 + flat // w, self.c0 + flat % w].reshape(-1, 1, 3)
            out = cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2LAB)
            return out.reshape(-1, 3).astype(np.float64)

        colour_of: dict[tuple[int, ...], NDArray[np.float64] | None] = {}

        def cable_colour(paths: Sequence[int]) -> NDArray[np.float64] | None:
            key = tuple(sorted(set(paths)))
            if key not in colour_of:
                lut = np.zeros(self.n_elements + 1, dtype=bool)
                lut[list(key)] = True
                idx = np.flatnonzero(lut[self.element])[::4]  # every 4th pixel is plenty
                colour_of[key] = np.median(lab_of(idx), axis=0) if idx.size else None
            return colour_of[key]

        is_bridge = np.zeros(self.n_elements + 1, dtype=bool)
        for a, b, _, _ in crossings:
            is_bridge[[a, b]] = True
        at = np.flatnonzero(is_bridge[self.element])
        at = at[np.argsort(self.element[at], kind="stable")]
        bounds = np.searchsorted(self.element[at], np.arange(self.n_elements + 1))
        for a, b, cable_a, cable_b in crossings:
            ca, cb = cable_colour(cable_a), cable_colour(cable_b)
            if ca is None or cb is None or float(np.linalg.norm(ca - cb)) <= min_contrast:
                continue
            centre = np.concatenate([at[bounds[a] : bounds[a + 1]], at[bounds[b] : bounds[b + 1]]])
            if centre.size == 0:
                continue
            px = lab_of(centre)
            nearer_a = np.linalg.norm(px - ca, axis=1) <= np.linalg.norm(px - cb, axis=1)
            self.element[centre] = np.where(nearer_a, a, b)

    def mask(self, elements: Iterable[int]) -> NDArray[np.bool_]:
        """Full-size mask of the foreground pixels nearest to any of ``elements``."""
        lut = np.zeros(self.n_elements + 1, dtype=bool)
        idx = np.fromiter(elements, dtype=np.intp)
        if idx.size:
            lut[idx] = True
        crop = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        crop[self.flat[lut[self.element]]] = True
        out = np.zeros(self.skeleton.shape, dtype=bool)
        h, w = self.shape
        out[self.r0 : self.r0 + h, self.c0 : self.c0 + w] = crop.reshape(self.shape)
        return out


def _segment(a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """The pixels of the straight 8-connected line from ``a`` to ``b``, both included."""
    n = int(max(abs(int(b[0]) - int(a[0])), abs(int(b[1]) - int(a[1]))))
    t = np.arange(n + 1) / max(n, 1)
    rows = np.rint(a[0] + t * (b[0] - a[0]))
    cols = np.rint(a[1] + t * (b[1] - a[1]))
    return np.stack([rows, cols], axis=1).astype(np.intp)


@njit(cache=True, nogil=True)
def _grow(labels: NDArray[np.int32], fg: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Multi-source breadth-first labelling of the foreground from the labelled pixels.

    Returns the flat indices of every labelled pixel (the sources first).
    """
    h, w = labels.shape
    queue = np.empty(h * w, dtype=np.int64)
    n = 0
    for r in range(h):
        for c in range(w):
            if labels[r, c] >= 0:
                queue[n] = r * w + c
                n += 1
    head = 0
    while head < n:
        p = queue[head]
        head += 1
        r, c = p // w, p % w
        lab = labels[r, c]
        for dr in (-1, 0, 1):
            rr = r + dr
            if rr < 0 or rr >= h:
                continue
            for dc in (-1, 0, 1):
                cc = c + dc
                if cc < 0 or cc >= w:
                    continue
                if fg[rr, cc] and labels[rr, cc] < 0:
                    labels[rr, cc] = lab
                    queue[n] = rr * w + cc
                    n += 1
    return queue[:n]
