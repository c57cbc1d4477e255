"""VEC 2.x (``VecContent``) harness files → :class:`HarnessTopology`.

What is read, and from where (VEC 2.1.0 names):

* **Nodes**: every ``TopologyNode`` (normally inside a
  ``TopologySpecification``); ``id`` attribute → node id, ``Identification``
  → ``label``.
* **Segments**: every ``TopologySegment``, ``StartNode`` → ``EndNode``;
  ``Identification`` goes into ``labels``.
* **Length**: ``LengthInformation`` entries (``Length`` + ``Classification``);
  a "Designed" length (straight from the design tool) is preferred over an
  "Adapted" (rounded) one, then any other classification in file order. The
  ``Length`` names a ``Unit`` element (``SIUnit`` Metre/Milli, ``ImperialUnit``
  Inch, ...) by ``UnitComponent``; values are converted to metres.
* **Diameter**: first usable ``CrossSectionAreaInformation/Area`` (an area
  unit, ``Exponent`` 2), as d = 2·sqrt(A/π).
* **Connector**: an ``OnPointPlacement`` whose ``NodeLocation`` names the
  node places a role (``PlacedElement``) of a component (``PartOccurrence``);
  if that component has a ``ConnectorHousingRole``, its ``Identification``
  ("A1") becomes the node's ``connector``.
* **Name**: the ``PartNumber`` of a ``PartVersion`` whose primary type is
  "Harness", else the ``DocumentNumber`` of the document holding the
  topology.
* **Part number**: that ``PartNumber`` (``part_number``, for lookups); none when
  no ``PartVersion`` is a harness.
* **Length tolerance** (``length_tolerance``, metres; :mod:`graphs.formats._tolerance`): the
  ``Tolerance`` (``LowerBoundary``, ``UpperBoundary``: deviations in the length's own unit) of
  the ``Length`` the length was read from. Segments without one take the first
  ``DefaultDimension`` of a ``DefaultDimensionSpecification`` whose ``DimensionValueRange`` (a
  length unit) holds their length, with its ``ToleranceIndication`` (in the range's unit).
  ``Dimension`` elements between placement locations are not read.

VEC describes the "150 %" harness: segments that belong only to some
variants (``ConfigurationConstraint/ConstrainedElements``) are all imported,
which is how the routing example ends up with a cycle; a warning says so.
"""

from __future__ import annotations

from typing import Any

from lxml import etree

from graphs.formats._tolerance import apply_tolerances, symmetric
from graphs.formats._units import Scale, named_unit, si_unit
from graphs.formats._xmltools import (
    UnitResolver,
    child,
    children,
    cross_section_diameter,
    default_tolerances,
    end_node,
    first_positive_length,
    harness_document,
    id_index,
    local,
    measured_value,
    number,
    part_number,
    required_id,
    some_ids,
    text,
    where,
    xsi_type,
)
from schemas.topology import HarnessTopology

__all__ = ["VEC_NAMESPACE", "read_vec", "vec_version"]

#: Namespace of VEC 1.x and 2.x documents.
VEC_NAMESPACE = "http://www.prostep.org/ecad-if/2011/vec"

_LENGTH_PREFERENCE = ("designed", "adapted")


def vec_version(root: etree._Element) -> str | None:
    """The document's ``VecVersion`` ("2.1.0"), or ``None``.

    Parameters
    ----------
    root : lxml.etree._Element
        The ``VecContent`` element.

    Returns
    -------
    str or None
        The stated version, or ``None`` if the document states none.
    """
    return text(root, "VecVersion")


def read_vec(root: etree._Element, *, name: str | None = None) -> tuple[HarnessTopology, list[str]]:
    """Build the topology of a parsed VEC document (lengths in metres).

    Parameters
    ----------
    root : lxml.etree._Element
        The ``VecContent`` element.
    name : str, optional
        Topology name used when the file names no harness.

    Returns
    -------
    topology : HarnessTopology
        Units "m"; not yet checked structurally.
    warnings : list of str
        Unknown lengths, unresolvable units, variant-specific segments, an
        unfamiliar version or namespace.

    Raises
    ------
    InvalidTopology
        Naming the element, if a ``TopologyNode``/``TopologySegment`` lacks
        its ``id`` or a segment lacks or misnames a start or end node.
    """
    warnings: list[str] = []
    version = vec_version(root)
    namespace = etree.QName(root).namespace
    if version is None:
        warnings.append("VecContent has no VecVersion; read as VEC 2.x")
    elif not version.startswith("2."):
        warnings.append(f"VEC version {version!r} is not 2.x; read as VEC 2.x")
    if namespace != VEC_NAMESPACE:
        warnings.append(f"VecContent is in namespace {namespace!r}, not {VEC_NAMESPACE!r}")
    index = id_index(root)
    units = UnitResolver(index, _unit)
    connectors = _connectors(root, index)

    specs = [el for el in root.iter() if xsi_type(el) == "TopologySpecification"]
    if len(specs) > 1:
        warnings.append(f"{len(specs)} TopologySpecifications found; all merged into one design")

    nodes: list[dict[str, Any]] = []
    segment_els: list[etree._Element] = []
    for el in root.iter():
        kind = local(el)
        if kind == "TopologyNode":
            ident = _required_id(el)
            node: dict[str, Any] = {"id": ident, "label": text(el, "Identification")}
            if ident in connectors:
                node["connector"] = ", ".join(connectors[ident])
            nodes.append(node)
        elif kind == "TopologySegment":
            segment_els.append(el)
    node_ids = {n["id"] for n in nodes}

    segments: list[dict[str, Any]] = []
    segment_ids: set[str] = set()
    tolerances: dict[str, float] = {}
    for el in segment_els:
        ident = _required_id(el)
        segment_ids.add(ident)
        label = text(el, "Identification")
        length, tolerance = _length(el, units, warnings)
        if tolerance is not None:
            tolerances[ident] = tolerance
        segments.append(
            {
                "id": ident,
                "from": _end_node(el, "StartNode", node_ids),
                "to": _end_node(el, "EndNode", node_ids),
                "length": length,
                "diameter": _diameter(el, units, warnings),
                "labels": [label] if label else [],
            }
        )
    apply_tolerances(
        segments,
        tolerances,
        default_tolerances(
            (el for el in root.iter() if local(el) == "DefaultDimension"),
            tags=("DimensionValueRange", "UnitComponent", "ToleranceIndication"),
            units=units,
            tolerance=_tolerance,
        ),
        fmt="VEC",
        warnings=warnings,
    )
    variant = _variant_segments(root, segment_ids)
    if variant:
        warnings.append(
            f"{len(variant)} of {len(segments)} VEC segments belong only to some variants "
            f"(ConfigurationConstraint): {some_ids(variant)}; all variants are imported together"
        )
    spec = harness_document(
        _harness_name(root, specs),
        given=name,
        source="VEC harness PartNumber (or DocumentNumber)",
        part_number=_harness_part_number(root, warnings),
        nodes=nodes,
        segments=segments,
        warnings=warnings,
    )
    return spec, warnings


def _unit(el: etree._Element) -> Scale | None:
    exponent_text = text(el, "Exponent")
    try:
        exponent = int(exponent_text) if exponent_text else 1
    except ValueError:
        return None
    scale = si_unit(text(el, "SiUnitName"), text(el, "SiPrefix"), exponent)
    if scale is not None:
        return scale
    for tag in ("ImperialUnitName", "UsUnitName", "OtherUnitName", "Identification"):
        named = named_unit(text(el, tag))
        if named is not None:
            if exponent != 1 and named.dimension == 1:
                return Scale(named.factor**exponent, exponent)
            return named
    return None


def _value(
    el: etree._Element, units: UnitResolver, dimension: int, what: str, warnings: list[str]
) -> float | None:
    return measured_value(
        el, units, dimension, what, warnings, value_tag="ValueComponent", unit_tag="UnitComponent"
    )


def _length(
    el: etree._Element, units: UnitResolver, warnings: list[str]
) -> tuple[float | None, float | None]:
    """The segment's length (m) and the tolerance of the ``Length`` it was read from (m)."""
    entries = list(children(el, "LengthInformation"))

    def rank(info: etree._Element) -> int:
        kind = (text(info, "Classification") or "").lower()
        return _LENGTH_PREFERENCE.index(kind) if kind in _LENGTH_PREFERENCE else 2

    candidates = [
        (length_el, f"{where(el)} {text(info, 'Classification') or 'unclassified'} length")
        for info in sorted(entries, key=rank)  # stable: file order within a rank
        if (length_el := child(info, "Length")) is not None
    ]
    used: list[etree._Element] = []  # the candidate read last is the one chosen

    def read(length_el: etree._Element, what: str) -> float | None:
        used.append(length_el)
        return _value(length_el, units, 1, what, warnings)

    length = first_positive_length(candidates, read, warnings)
    if length is None:
        return None, None
    tolerance_el = child(used[-1], "Tolerance")
    scale = units(text(used[-1], "UnitComponent"))
    if tolerance_el is None or scale is None:
        return length, None
    return length, _tolerance(tolerance_el, scale)


def _tolerance(el: etree._Element, scale: Scale) -> float | None:
    """A ``Tolerance``'s symmetric deviation (m), its boundaries in the unit ``scale``."""
    limits = [number(text(el, tag)) for tag in ("LowerBoundary", "UpperBoundary")]
    deviation = symmetric(*limits)
    return None if deviation is None else deviation * scale.factor


def _diameter(el: etree._Element, units: UnitResolver, warnings: list[str]) -> float | None:
    return cross_section_diameter(
        el,
        "CrossSectionAreaInformation",
        lambda area_el, what: _value(area_el, units, 2, what, warnings),
    )


def _required_id(el: etree._Element) -> str:
    return required_id(el, fmt="VEC")


def _end_node(el: etree._Element, tag: str, node_ids: set[str]) -> str:
    return end_node(el, tag, node_ids, fmt="VEC", node_kind="TopologyNode")


def _connectors(root: etree._Element, index: dict[str, etree._Element]) -> dict[str, list[str]]:
    """Node id → names of the connector housings placed on it."""
    found: dict[str, list[str]] = {}
    for placement in root.iter():
        if local(placement) != "Placement":
            continue
        node_refs = [
            ref
            for location in children(placement, "Location")
            if (ref := text(location, "ReferencedNode")) is not None
        ]
        if not node_refs:
            continue
        for placed in (text(placement, "PlacedElement") or "").split():
            component = _component(index.get(placed))
            if component is None or not _is_connector(component):
                continue
            label = text(component, "Identification") or component.get("id")
            for node in node_refs:
                names = found.setdefault(node, [])
                if label and label not in names:
                    names.append(label)
    return found


def _component(el: etree._Element | None) -> etree._Element | None:
    if el is None:
        return None
    if local(el) == "Component":
        return el
    parent = el.getparent()
    return parent if parent is not None and local(parent) == "Component" else None


def _is_connector(component: etree._Element) -> bool:
    return any(xsi_type(role) == "ConnectorHousingRole" for role in children(component, "Role"))


def _variant_segments(root: etree._Element, segment_ids: set[str]) -> list[str]:
    constrained: list[str] = []
    for el in root.iter():
        if local(el) == "ConfigurationConstraint":
            for ref in (text(el, "ConstrainedElements") or "").split():
                if ref in segment_ids and ref not in constrained:
                    constrained.append(ref)
    return constrained


def _harness_name(root: etree._Element, specs: list[etree._Element]) -> str | None:
    for part in children(root, "PartVersion"):
        if (text(part, "PrimaryPartType") or "").lower() == "harness":
            number_ = text(part, "PartNumber")
            if number_:
                return number_
    for spec in specs:
        document = spec.getparent()
        if document is not None and text(document, "DocumentNumber"):
            return text(document, "DocumentNumber")
    return None


def _harness_part_number(root: etree._Element, warnings: list[str]) -> str | None:
    for part in children(root, "PartVersion"):
        if (text(part, "PrimaryPartType") or "").lower() == "harness":
            found = text(part, "PartNumber")
            if found:
                return part_number(found, source="VEC PartVersion/PartNumber", warnings=warnings)
    return None
