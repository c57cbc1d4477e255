"""Colours of a synthetic scene: cables, work surfaces and attachments, and how they are told apart.

A cable takes its design colour where the design names one (``'black'``, ``'BK'``, German
``'sw'``, …) and a plausible one otherwise, so that a harness looks like a harness; random
colours keep a ΔE*ab ≥ 35 from the surface from the shaded edge to the highlight, so the
background subtraction of the stereo pipeline ([Topo23]_ Eq. 2, at ΔE 25) sees every cable.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import Design

__all__ = ["ATTACHMENT_COLOURS", "HIGHLIGHT", "SURFACES", "cable_colours", "lab"]

#: Plausible cable colours (BGR): tapes, corrugated tubes, single wires.
_CABLE_COLOURS: Final = {
    "black": (34, 34, 36),
    "grey": (85, 85, 88),
    "blue": (150, 85, 35),
    "red": (40, 40, 185),
    "green": (55, 135, 50),
    "yellow": (40, 195, 215),
    "orange": (30, 120, 230),
    "brown": (40, 65, 105),
    "white": (220, 222, 224),
    "violet": (140, 50, 110),
    "pink": (170, 130, 230),
}
_COLOUR_NAMES: Final = {
    **{name: name for name in _CABLE_COLOURS},
    "gray": "grey",
    "purple": "violet",
    **{"bk": "black", "sw": "black", "gy": "grey", "gr": "grey", "bu": "blue", "bl": "blue"},
    **{"rd": "red", "rt": "red", "gn": "green", "ye": "yellow", "ge": "yellow", "og": "orange"},
    **{"or": "orange", "bn": "brown", "br": "brown", "wh": "white", "ws": "white"},
    **{"vt": "violet", "vi": "violet", "pk": "pink", "rs": "pink"},
}
#: The dark tape of a ``mono_colour`` harness (BGR).
_TAPE: Final = (30, 31, 33)
#: Work surfaces (BGR): grey, beige, green cutting mat, blue-grey.
SURFACES: Final = ((176, 178, 180), (158, 184, 204), (128, 156, 126), (192, 178, 160))
#: Brightest highlight on a cable's top (8-bit levels).
HIGHLIGHT: Final = 30.0
#: Connector and clip colours (BGR).
ATTACHMENT_COLOURS: Final = ((235, 235, 235), (60, 60, 60), (40, 110, 225), (150, 90, 30))


def lab(bgr: NDArray[np.float32]) -> NDArray[np.float32]:
    """CIELAB of BGR colours, through OpenCV's 8-bit conversion.

    Parameters
    ----------
    bgr : (N, 3) ndarray of float32
        BGR in 0–255 (clipped, then rounded down to 8 bits).

    Returns
    -------
    (N, 3) ndarray of float32
        L* in 0–100, a* and b* centred on 0.
    """
    pixels = np.clip(bgr, 0, 255).astype(np.uint8).reshape(-1, 1, 3)
    values = cv2.cvtColor(pixels, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    return values * np.array([100 / 255, 1, 1], np.float32) - np.array([0, 128, 128], np.float32)


def cable_colours(
    design: Design, surface: NDArray[np.float32], rng: np.random.Generator, *, mono: bool = False
) -> NDArray[np.float32]:
    """The colour of each cable: the design's where it names one, else a random one.

    Random colours differ from the surface by ΔE*ab ≥ 35 from the shaded edge to the
    highlight, so background subtraction (ΔE 25) can see every cable; half the time, every
    cable without a design colour shares one. ``mono`` (a harness wrapped in dark tape): every
    cable the same near-black, only its brightness varying by a few per cent, so colour tells
    no branch from another.

    Parameters
    ----------
    design : Design
    surface : (3,) ndarray of float32
        The surface's mean colour (BGR, 0–255).
    rng : numpy.random.Generator
    mono : bool
        The ``mono_colour`` knob.

    Returns
    -------
    (S + 1, 3) ndarray of float32
        BGR per label: row ``k + 1`` for segment ``k``, row 0 unused.
    """
    if mono:
        tape = np.array(_TAPE, np.float32) * np.float32(rng.uniform(0.85, 1.2))
        out = np.zeros((len(design.segment_ids) + 1, 3), np.float32)
        out[1:] = tape * rng.uniform(0.96, 1.04, size=(len(design.segment_ids), 1))
        return out
    names = list(_CABLE_COLOURS)
    table = np.array([_CABLE_COLOURS[n] for n in names], np.float32)
    ground = lab(surface[None, :])
    delta = np.minimum(
        np.linalg.norm(lab(table * 0.45) - ground, axis=1),
        np.linalg.norm(lab(table * 1.05 + HIGHLIGHT) - ground, axis=1),
    )
    allowed = [n for n, dist in zip(names, delta, strict=True) if dist >= 35] or ["black"]
    shared = allowed[int(rng.integers(len(allowed)))] if rng.random() < 0.5 else None
    out = np.zeros((len(design.segment_ids) + 1, 3), np.float32)
    for k, colour in enumerate(design.colours):
        name = _colour_name(colour)
        if name is None:
            name = shared or allowed[int(rng.integers(len(allowed)))]
        out[k + 1] = np.array(_CABLE_COLOURS[name], np.float32) * np.float32(
            rng.uniform(0.92, 1.05)
        )
    return out


def _colour_name(colour: str | None) -> str | None:
    """A design colour ('black', 'BK', German 'sw', …) as one of the palette's names."""
    if not colour:
        return None
    key = colour.strip().lower()
    return _COLOUR_NAMES.get(key) or _COLOUR_NAMES.get(key.split("/")[0].strip())
