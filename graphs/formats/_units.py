"""Length and area units as KBL and VEC spell them, reduced to metres.

Both formats keep units out of line: a value names a ``Unit`` element by
IDREF, and that element says "metre, prefix milli, dimension square" (SI
form) or gives a free-text name ("mm", "Inch"). Everything here reduces such
a description to ``(scale, dimension)``: one unit is ``scale`` m^dimension.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

__all__ = ["Scale", "area_to_diameter", "named_unit", "si_unit"]

_PREFIXES: dict[str, float] = {
    "yotta": 1e24, "zetta": 1e21, "exa": 1e18, "peta": 1e15, "tera": 1e12,
    "giga": 1e9, "mega": 1e6, "kilo": 1e3, "hecto": 1e2, "deca": 1e1, "deka": 1e1,
    "deci": 1e-1, "centi": 1e-2, "milli": 1e-3, "micro": 1e-6, "nano": 1e-9,
    "pico": 1e-12, "femto": 1e-15, "atto": 1e-18, "zepto": 1e-21, "yocto": 1e-24,
}  # fmt: skip

#: Free-text length unit names (lower case, no spaces) and their size in metres.
_LENGTHS: dict[str, float] = {
    "m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
    "mm": 1e-3, "millimetre": 1e-3, "millimeter": 1e-3, "millimetres": 1e-3,
    "millimeters": 1e-3,
    "cm": 1e-2, "centimetre": 1e-2, "centimeter": 1e-2,
    "dm": 1e-1, "decimetre": 1e-1, "decimeter": 1e-1,
    "km": 1e3, "kilometre": 1e3, "kilometer": 1e3,
    "um": 1e-6, "µm": 1e-6, "micrometre": 1e-6, "micrometer": 1e-6,
    "in": 0.0254, "inch": 0.0254, "inches": 0.0254,
    "thou": 2.54e-5, "mil": 2.54e-5,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048,
    "yd": 0.9144, "yard": 0.9144, "yards": 0.9144,
}  # fmt: skip

_SQUARE_WORDS = re.compile(r"^(square|sq\.?)")
_POWER_SUFFIX = re.compile(r"(\^?2|²)$")
_CUBE_SUFFIX = re.compile(r"(\^?3|³)$")


@dataclass(frozen=True, slots=True)
class Scale:
    """One unit is ``factor`` metres raised to ``dimension`` (1 length, 2 area)."""

    factor: float
    dimension: int


def si_unit(
    name: str | None, prefix: str | None = None, exponent: int | None = None
) -> Scale | None:
    """A length or area unit from its SI parts, or ``None`` if it is no such unit.

    ``name`` is ``metre`` (KBL) or ``Metre`` (VEC); ``prefix`` ``milli``/``Milli``;
    ``exponent`` 2 for an area (KBL writes ``Si_dimension`` ``square``).
    """
    if name is None or name.strip().lower() not in {"metre", "meter"}:
        return None
    dimension = 1 if exponent is None else exponent
    if dimension not in (1, 2, 3):
        return None
    base = 1.0
    if prefix is not None and prefix.strip():
        key = prefix.strip().lower()
        if key not in _PREFIXES:
            return None
        base = _PREFIXES[key]
    return Scale(base**dimension, dimension)


def named_unit(text: str | None) -> Scale | None:
    """A length or area unit from free text ("mm", "Inch", "mm²", "square millimetre")."""
    if text is None:
        return None
    key = text.strip().lower().replace(" ", "").replace("_", "")
    if not key:
        return None
    dimension = 1
    squared = _SQUARE_WORDS.sub("", key)
    if squared != key:
        key, dimension = squared, 2
    elif _POWER_SUFFIX.search(key):
        key, dimension = _POWER_SUFFIX.sub("", key), 2
    elif _CUBE_SUFFIX.search(key):
        key, dimension = _CUBE_SUFFIX.sub("", key), 3
    if key not in _LENGTHS:
        return None
    return Scale(_LENGTHS[key] ** dimension, dimension)


def area_to_diameter(area_m2: float) -> float:
    """Diameter of the circle of area ``area_m2``: d = 2·sqrt(A/π)."""
    return 2.0 * math.sqrt(area_m2 / math.pi)
