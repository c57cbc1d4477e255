"""Pictures of an observed graph over its image: what a person checks at the station.

Each segment is drawn along its pixel path in its own colour over the dimmed image, with its
label at its middle; leaves are white rings, branch nodes filled yellow discs with their
degree. For a match, segments take the colour and the name of the design segment they were
assigned to, so the same design segment has the same colour on every sample.
"""

from __future__ import annotations

import colorsys
import hashlib
from collections.abc import Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["colour_of", "draw_graph"]

_GREY = (150, 150, 150)


def colour_of(name: str) -> tuple[int, int, int]:
    """A bright BGR colour fixed by ``name`` (same name, same colour, on every picture).

    Parameters
    ----------
    name : str
        A segment's name.

    Returns
    -------
    (int, int, int)
        BGR: a bright hue chosen by the hash of the name.
    """
    h = int.from_bytes(hashlib.blake2s(name.encode(), digest_size=2).digest(), "big") / 65535
    r, g, b = colorsys.hsv_to_rgb(h, 0.85, 1.0)
    return (round(b * 255), round(g * 255), round(r * 255))


def draw_graph(
    image: NDArray[np.uint8],
    segments: Mapping[str, NDArray[np.intp]],
    *,
    labels: Mapping[str, str | None] | None = None,
    leaves: Sequence[tuple[int, int]] = (),
    branches: Sequence[tuple[tuple[int, int], int]] = (),
    thickness: int = 3,
) -> NDArray[np.uint8]:
    """The overlay (BGR, the image's size).

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        BGR.
    segments : mapping of str to (N, 2) ndarray
        Segment id → ordered pixel path ``(row, col)``.
    labels : mapping of str to str or None, optional
        Segment id → the text (and colour key) drawn for it; ``None`` draws it grey and
        unlabelled (an observed segment the match left unassigned). Default: the id.
    leaves : list of (row, col)
        Drawn as white rings.
    branches : list of ((row, col), degree)
        Drawn as yellow discs with their degree.
    thickness : int
        Line width of the segments (px).

    Returns
    -------
    (H, W, 3) ndarray of uint8
        BGR: the image dimmed to 45 %, the graph over it.
    """
    out = (np.asarray(image, dtype=np.float32) * 0.45).astype(np.uint8)
    scale = max(0.4, min(out.shape[:2]) / 1400)
    names = dict(labels) if labels is not None else {k: k for k in segments}
    for sid, rc in segments.items():
        name = names.get(sid, sid)
        colour = _GREY if name is None else colour_of(name)
        pts = rc[:, ::-1].astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(out, [pts], False, colour, thickness, cv2.LINE_AA)
    for sid, rc in segments.items():
        name = names.get(sid, sid)
        if name is None or len(rc) == 0:
            continue
        r, c = (int(v) for v in rc[len(rc) // 2])
        _text(out, name, (c + 4, r - 4), colour_of(name), scale)
    for r, c in leaves:
        cv2.circle(out, (int(c), int(r)), thickness + 4, (255, 255, 255), 2, cv2.LINE_AA)
    for (r, c), degree in branches:
        cv2.circle(out, (int(c), int(r)), thickness + 4, (0, 220, 255), -1, cv2.LINE_AA)
        _text(out, str(degree), (int(c) + 8, int(r) + 14), (0, 220, 255), scale * 0.8)
    return out


def _text(
    img: NDArray[np.uint8],
    text: str,
    at: tuple[int, int],
    colour: tuple[int, int, int],
    scale: float,
) -> None:
    """Text with a dark outline, legible on any background."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, text, at, font, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, at, font, scale, colour, 1, cv2.LINE_AA)
