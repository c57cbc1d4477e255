"""Small, namespace-blind helpers the KBL and VEC readers share.

KBL files put only the root in the KBL namespace (children are unqualified)
and VEC does the same with its own; other writers qualify everything. The
readers therefore match on *local* names only, so either spelling reads.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from lxml import etree

from graphs.formats._tolerance import DefaultTolerance
from graphs.formats._units import Scale, area_to_diameter
from schemas.bounds import MAX_NAME, text_problem
from schemas.errors import InvalidTopology
from schemas.topology import HarnessTopology
from schemas.validation import validate_as

__all__ = [
    "child",
    "children",
    "default_tolerances",
    "harness_document",
    "id_index",
    "local",
    "number",
    "part_number",
    "some_ids",
    "storable",
    "text",
    "where",
    "xsi_type",
]

_XSI_TYPE = "{http://www.w3.org/2001/XMLSchema-instance}type"
#: What writers put in an empty text field (VOBES writes "/NULL").
_NULLS = frozenset({"/NULL", "NULL", "-", "n/a"})


def local(el: etree._Element) -> str | None:
    """Local name of an element; ``None`` for comments and processing instructions."""
    tag = el.tag
    if not isinstance(tag, str):
        return None
    return tag.rpartition("}")[2]


def children(el: etree._Element, name: str) -> Iterator[etree._Element]:
    """Direct children of ``el`` called ``name`` (any namespace), in document order."""
    for c in el:
        if local(c) == name:
            yield c


def child(el: etree._Element, name: str) -> etree._Element | None:
    """The first direct child called ``name``, or ``None``."""
    return next(children(el, name), None)


def text(el: etree._Element, name: str) -> str | None:
    """Stripped text of the first child ``name``; ``None`` if absent or blank."""
    c = child(el, name)
    if c is None or c.text is None:
        return None
    value = c.text.strip()
    return value or None


def number(value: str | None) -> float | None:
    """A finite float from element text ("219.8", or "219,8" from sloppy writers)."""
    if value is None:
        return None
    try:
        x = float(value.strip().replace(",", "."))
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def id_index(root: etree._Element) -> dict[str, etree._Element]:
    """Every element with an ``id`` attribute, by id (IDREFs resolve through it)."""
    index: dict[str, etree._Element] = {}
    for el in root.iter():
        ident = el.get("id")
        if ident is not None and ident not in index:
            index[ident] = el
    return index


def xsi_type(el: etree._Element) -> str | None:
    """Local part of the element's ``xsi:type`` ("vec:NodeLocation" → "NodeLocation")."""
    value = el.get(_XSI_TYPE)
    if not value:
        return None
    return value.rpartition(":")[2]


def where(el: etree._Element) -> str:
    """Human pointer to an element: ``Segment 'Segment_3' (line 918)``."""
    name = local(el) or "element"
    ident = el.get("id")
    label = f"{name} {ident!r}" if ident else name
    return f"{label} (line {el.sourceline})" if el.sourceline else label


def part_number(value: str | None, *, source: str, warnings: list[str]) -> str | None:
    """A harness part number fit to store and look up by, or ``None`` (with a warning).

    A part number is bounded like a name (:mod:`schemas.bounds`); one that is not is left
    out rather than failing the whole import.
    """
    if value is None or value in _NULLS:
        return None
    return storable(value, source=source, warnings=warnings, instead="without a part number")


def storable(value: str | None, *, source: str, warnings: list[str], instead: str) -> str | None:
    """``value`` if it is within the bounds of a name, else ``None`` and a warning.

    ``instead`` says what the import does without it ("without a part number").
    """
    if value is None:
        return None
    problem = text_problem(value, max_length=MAX_NAME)
    if problem is not None:
        warnings.append(f"{source} {problem}; the design is read {instead}")
        return None
    return value


def some_ids(ids: Iterable[str], *, limit: int = 5) -> str:
    """``'a', 'b', 'c' and 4 more``: enough to find the elements, short enough to read."""
    items = list(ids)
    shown = ", ".join(repr(x) for x in items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def required_id(el: etree._Element, *, fmt: str) -> str:
    """The element's ``id`` attribute; a design element without one is an error."""
    ident = (el.get("id") or "").strip()
    if not ident:
        raise InvalidTopology(f"{fmt} {where(el)} has no id attribute", field=local(el))
    return ident


def end_node(el: etree._Element, tag: str, node_ids: set[str], *, fmt: str, node_kind: str) -> str:
    """The node a segment's ``tag`` child refers to, checked against ``node_ids``."""
    ref = text(el, tag)
    field = f"{local(el)}[{el.get('id')}].{tag}"
    if ref is None:
        raise InvalidTopology(f"{fmt} {where(el)} has no {tag}", field=field)
    if ref not in node_ids:
        raise InvalidTopology(f"{fmt} {where(el)}: {tag} {ref!r} is not a {node_kind}", field=field)
    return ref


def cross_section_diameter(
    el: etree._Element,
    info_tag: str,
    area_of: Callable[[etree._Element, str], float | None],
) -> float | None:
    """Diameter (m) from the first positive cross-section ``Area`` under ``info_tag``.

    ``area_of(area_element, what)`` reads the area in m², resolving its unit.
    """
    for info in children(el, info_tag):
        area_el = child(info, "Area")
        if area_el is None:
            continue
        area = area_of(area_el, f"{where(el)} cross-section Area")
        if area is not None and area > 0:
            return area_to_diameter(area)
    return None


class UnitResolver:
    """Resolve unit IDREFs to scales once per unit (``read`` reads one unit element).

    ``tag``, if given, is the local name a referenced element must have to be a unit.
    """

    def __init__(
        self,
        index: dict[str, etree._Element],
        read: Callable[[etree._Element], Scale | None],
        *,
        tag: str | None = None,
    ) -> None:
        self._index = index
        self._read = read
        self._tag = tag
        self._cache: dict[str, Scale | None] = {}

    def __call__(self, ref: str | None) -> Scale | None:
        if ref is None:
            return None
        if ref not in self._cache:
            el = self._index.get(ref)
            usable = el is not None and (self._tag is None or local(el) == self._tag)
            self._cache[ref] = self._read(el) if usable and el is not None else None
        return self._cache[ref]


def measured_value(
    el: etree._Element,
    units: UnitResolver,
    dimension: int,
    what: str,
    warnings: list[str],
    *,
    value_tag: str,
    unit_tag: str,
    square_lengths: bool = False,
) -> float | None:
    """A value/unit pair in metres^``dimension``, or ``None`` with a warning.

    ``square_lengths``: an area given in a length unit is read as that unit squared
    (KBL files do this), with a warning.
    """
    raw = text(el, value_tag)
    value = number(raw)
    ref = text(el, unit_tag)
    if value is None:
        warnings.append(f"{what}: value {raw!r} is not a number; ignored")
        return None
    scale = units(ref)
    if scale is None:
        warnings.append(f"{what}: unit {ref!r} is not a known length/area unit; ignored")
        return None
    if scale.dimension != dimension:
        if square_lengths and dimension == 2 and scale.dimension == 1:
            warnings.append(f"{what}: unit {ref!r} is a length, read as its square")
            return value * scale.factor**2
        warnings.append(f"{what}: unit {ref!r} has the wrong dimension; ignored")
        return None
    return value * scale.factor


def first_positive_length(
    candidates: Iterable[tuple[etree._Element, str]],
    read: Callable[[etree._Element, str], float | None],
    warnings: list[str],
) -> float | None:
    """The first candidate length element that reads as a positive length (metres)."""
    for length_el, what in candidates:
        length = read(length_el, what)
        if length is not None and length > 0:
            return length
        if length is not None:
            warnings.append(f"{what}: {length!r} m is not positive; ignored")
    return None


def harness_document(
    found_name: str | None,
    *,
    given: str | None,
    source: str,
    part_number: str | None,
    nodes: list[dict[str, Any]],
    segments: list[dict[str, Any]],
    warnings: list[str],
) -> HarnessTopology:
    """The Loom JSON of a KBL/VEC harness, checked: the file's name if it can be stored,
    else the name given, else ``"unnamed"`` (a warning says which)."""
    instead = "under the name given instead"
    name = storable(found_name, source=source, warnings=warnings, instead=instead)
    document = {
        "name": name or given or "unnamed",
        "part_number": part_number,
        "units": "m",
        "nodes": nodes,
        "segments": segments,
    }
    return validate_as(HarnessTopology, document, InvalidTopology)


def default_tolerances(
    defaults: Iterable[etree._Element],
    *,
    tags: tuple[str, str, str],
    units: UnitResolver,
    tolerance: Callable[[etree._Element, Scale], float | None],
) -> list[DefaultTolerance]:
    """The default length tolerances of ``defaults`` (KBL or VEC elements), in file order.

    ``tags``: the names of the value range, its unit and the tolerance indication
    (KBL ``Dimension_value_range``, ``Unit_component``, ``Tolerance_indication``; VEC
    ``DimensionValueRange``, ``UnitComponent``, ``ToleranceIndication``). ``tolerance`` reads an
    indication (given the range's unit) as a symmetric deviation in metres. A range in a unit
    that is not a length (an angle's default, say) is not one for lengths.
    """
    range_tag, unit_tag, indication_tag = tags
    out: list[DefaultTolerance] = []
    for default in defaults:
        value_range = child(default, range_tag)
        indication = child(default, indication_tag)
        if value_range is None or indication is None:
            continue
        scale = units(text(value_range, unit_tag))
        low, high = (number(text(value_range, tag)) for tag in ("Minimum", "Maximum"))
        if scale is None or scale.dimension != 1 or low is None or high is None:
            continue
        deviation = tolerance(indication, scale)
        if deviation is not None:
            out.append(DefaultTolerance(low * scale.factor, high * scale.factor, deviation))
    return out
