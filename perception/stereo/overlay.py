"""Pictures of an observed graph over its image: what a person checks at the station.

Each segment is drawn along its pixel path in its own colour over the dimmed image, with its
label at its middle; leaves are white rings, branch nodes filled yellow discs with their
degree. For a match, segments take the colour and the name of the design segment they were
assigned to. A title line (the caller's: cost, margin, solution count) runs along the top and
a legend (name → colour) down the right edge.

Colours come from :func:`palette`: 40 distinct colours (20 hues, saturated then pale), given
in the natural order of the names (``s2`` before ``s10``), so the same design gets the same
colours on every sample and no two of up to 40 segments share one. Doubtful segments (the
caller says which; :func:`graphs.optimal.doubtful_segments` for a match) are drawn outlined
in white and hatched with black cross strokes, and marked ``?`` in the legend.
"""

from __future__ import annotations

import colorsys
import hashlib
import re
from collections.abc import Collection, Iterable, Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["PALETTE", "colour_of", "draw_graph", "palette"]

_GREY = (150, 150, 150)
_WHITE = (255, 255, 255)
_BLACK = (0, 0, 0)
_HUES = 20


def _palette() -> tuple[tuple[int, int, int], ...]:
    """20 saturated hues 126° apart in turn, then the same 20 pale and shifted by 9°."""
    colours = []
    for k in range(2 * _HUES):
        pale, step = divmod(k, _HUES)
        hue = ((step * 7) % _HUES) / _HUES + (0.5 / _HUES if pale else 0.0)
        r, g, b = colorsys.hsv_to_rgb(hue, 0.45 if pale else 0.9, 1.0)
        colours.append((round(b * 255), round(g * 255), round(r * 255)))
    return tuple(colours)


#: The overlay palette (BGR): 40 distinct colours, none grey (grey is "unassigned").
PALETTE: tuple[tuple[int, int, int], ...] = _palette()


def palette(names: Iterable[str]) -> dict[str, tuple[int, int, int]]:
    """Name → BGR colour: :data:`PALETTE` in the natural order of the (distinct) names.

    No two of the first ``len(PALETTE)`` (40) names share a colour; beyond that, colours
    come round again.

    Examples
    --------
    >>> colours = palette(["s10", "s2", "s1"])
    >>> [name for name in colours], len(set(colours.values()))
    (['s1', 's2', 's10'], 3)
    """
    ordered = sorted(set(names), key=_natural)
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(ordered)}


def colour_of(name: str) -> tuple[int, int, int]:
    """A bright BGR colour fixed by ``name`` alone (same name, same colour, on every picture).

    For one picture of many segments use :func:`palette`, which never repeats a colour
    within 40 names; hashed hues may.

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
    title: str | None = None,
    legend: bool = True,
    doubtful: Collection[str] = (),
    names: Sequence[str] | None = None,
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
    title : str, optional
        One line along the top (ASCII: OpenCV's fonts have no other glyphs), e.g. a match's
        cost, margin and solution count.
    legend : bool
        Draw the legend: each label's colour and name (``?`` after a doubtful one).
    doubtful : collection of str
        Labels drawn outlined and hatched: assignments a person should look at.
    names : sequence of str, optional
        Every name the palette is dealt over (a design's segment ids), so a segment keeps its
        colour on every sample whichever segments were seen. Default: the labels drawn.

    Returns
    -------
    (H, W, 3) ndarray of uint8
        BGR: the image dimmed to 45 %, the graph over it.
    """
    out = (np.asarray(image, dtype=np.float32) * 0.45).astype(np.uint8)
    scale = max(0.55, min(out.shape[:2]) / 900)
    shown = dict(labels) if labels is not None else {k: k for k in segments}
    drawn = [name for sid in segments if (name := shown.get(sid, sid)) is not None]
    colours = palette([*(names or ()), *drawn])
    for sid, rc in segments.items():
        name = shown.get(sid, sid)
        pts = rc[:, ::-1].astype(np.int32).reshape(-1, 1, 2)
        if name is not None and name in doubtful:
            cv2.polylines(out, [pts], False, _WHITE, thickness + 4, cv2.LINE_AA)
        cv2.polylines(out, [pts], False, _GREY if name is None else colours[name], thickness)
        if name is not None and name in doubtful:
            _hatch(out, rc, thickness)
    for sid, rc in segments.items():
        name = shown.get(sid, sid)
        if name is None or len(rc) == 0:
            continue
        r, c = (int(v) for v in rc[len(rc) // 2])
        _text(out, name, (c + 6, r - 6), colours[name], scale)
    for r, c in leaves:
        cv2.circle(out, (int(c), int(r)), thickness + 4, _WHITE, 2, cv2.LINE_AA)
    for (r, c), degree in branches:
        cv2.circle(out, (int(c), int(r)), thickness + 4, (0, 220, 255), -1, cv2.LINE_AA)
        _text(out, str(degree), (int(c) + 8, int(r) + 14), (0, 220, 255), scale * 0.8)
    if legend and drawn:
        _legend(out, sorted(set(drawn), key=_natural), colours, doubtful, scale)
    if title:
        _title(out, title, scale)
    return out


def _natural(name: str) -> list[tuple[int, int | str]]:
    """Sort key: digits by value (``s2`` before ``s10``), the rest as text."""
    return [(0, int(p)) if p.isdigit() else (1, p) for p in re.split(r"(\d+)", name) if p]


def _hatch(img: NDArray[np.uint8], rc: NDArray[np.intp], thickness: int) -> None:
    """Black strokes across a path every few widths: "doubtful" without relying on colour."""
    if len(rc) < 2:
        return
    every = max(6, 3 * thickness)
    half = thickness + 2
    for i in range(every // 2, len(rc) - 1, every):
        (r0, c0), (r1, c1) = rc[max(0, i - 2)], rc[min(len(rc) - 1, i + 2)]
        dr, dc = float(r1 - r0), float(c1 - c0)
        norm = float(np.hypot(dr, dc)) or 1.0
        nr, nc = -dc / norm * half, dr / norm * half  # across the path
        r, c = float(rc[i][0]), float(rc[i][1])
        a = (round(c - nc), round(r - nr))
        b = (round(c + nc), round(r + nr))
        cv2.line(img, a, b, _BLACK, max(2, thickness // 2), cv2.LINE_AA)


def _legend(
    img: NDArray[np.uint8],
    names: Sequence[str],
    colours: Mapping[str, tuple[int, int, int]],
    doubtful: Collection[str],
    scale: float,
) -> None:
    """A swatch and the name of each label, in columns from the top right, on a dark box."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    line = int(28 * scale) + 4
    swatch = int(16 * scale) + 4
    top = int(40 * scale) + 10  # below the title line
    rows = max(1, (img.shape[0] - top - 8) // line)
    texts = [f"{n} ?" if n in doubtful else n for n in names]
    width = max(cv2.getTextSize(t, font, scale, 2)[0][0] for t in texts) + swatch + 18
    columns = -(-len(names) // rows)
    x0 = max(0, img.shape[1] - columns * width - 8)
    height = min(rows, len(names)) * line + 8
    box = img[top - 4 : top + height, x0 : img.shape[1]]
    box[...] = (box.astype(np.float32) * 0.35).astype(np.uint8)
    for i, (name, text) in enumerate(zip(names, texts, strict=True)):
        column, row = divmod(i, rows)
        x, y = x0 + 6 + column * width, top + row * line
        cv2.rectangle(img, (x, y), (x + swatch, y + swatch), colours[name], -1)
        if name in doubtful:
            cv2.rectangle(img, (x, y), (x + swatch, y + swatch), _WHITE, 2)
        _text(img, text, (x + swatch + 8, y + swatch), colours[name], scale)


def _title(img: NDArray[np.uint8], title: str, scale: float) -> None:
    """The title on a dark band across the top."""
    band = int(40 * scale) + 6
    img[:band] = (img[:band].astype(np.float32) * 0.3).astype(np.uint8)
    _text(img, title, (8, band - int(12 * scale) - 4), _WHITE, scale)


def _text(
    img: NDArray[np.uint8],
    text: str,
    at: tuple[int, int],
    colour: tuple[int, int, int],
    scale: float,
) -> None:
    """Text with a dark outline, legible on any background."""
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, text, at, font, scale, _BLACK, 5, cv2.LINE_AA)
    cv2.putText(img, text, at, font, scale, colour, 2, cv2.LINE_AA)
