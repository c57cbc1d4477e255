"""KBL (VDA 4964, ``KBL_container``) harness files → :class:`HarnessTopology`.

What is read, and from where (KBL 2.3 SR-1, 2.4 and 2.5 agree on all of it):

* **Nodes** are the container's ``Node`` elements: the XML ``id`` attribute
  becomes the node id, the human ``Id`` child its ``label``.
* **Segments** are the ``Segment`` elements, from ``Start_node`` to
  ``End_node`` (IDREFs to nodes); their ``Id`` text goes into ``labels``.
* **Length**: ``Virtual_length``, else ``Physical_length``; each is a
  ``Value_component`` with a ``Unit_component`` IDREF to one of the file's
  ``Unit`` elements ("metre" + "milli", or a free ``Unit_name``), converted
  to metres. A value whose unit cannot be resolved is left unknown (with a
  warning) rather than guessed.
* **Diameter**: from the first usable ``Cross_section_area_information`` /
  ``Area`` (value + unit, normally mm²), as d = 2·sqrt(A/π).
* **Connector**: the Volkswagen files link a node to what sits on it through
  ``Node/Referenced_components`` (IDREFS). A ``Connector_occurrence`` there
  names the connector by its ``Id`` (e.g. "XA.C.1"). Ring terminals are
  referenced as a ``Special_terminal_occurrence`` (or ``Terminal_occurrence``)
  instead; that terminal is one of the ``Associated_parts`` of a contact
  point of a ``Connector_occurrence`` (the ring-terminal "housing"), whose
  ``Id`` is used. A ``Component_box_occurrence`` or ``Component_occurrence``
  (a fuse box) is named by its own ``Id``. Several distinct names at one node
  are joined with ", ".
* **Name**: the first ``Harness``'s ``Part_number`` and ``Description``
  (VOBES writes "/NULL" for empty fields; those are skipped).
* **Part number**: that ``Part_number`` alone (``part_number``, for lookups).
* **Length tolerance** (``length_tolerance``, metres; :mod:`graphs.formats._tolerance`): KBL
  puts tolerances on a ``Dimension_specification``, not on the segment's ``Virtual_length`` /
  ``Physical_length`` (a ``Numerical_value`` has no tolerance in any of the three schemas). A
  dimension's ``Tolerance_indication`` (``Lower_limit``, ``Upper_limit``: ``Numerical_value``
  deviations with their units) is a segment's when the dimension names that one segment in
  ``Segments`` (2.4+), or, without ``Segments``, when its ``Origin`` and ``Target`` are the
  segment's two end nodes (or occurrences a ``Node`` references). A dimension over several
  segments cannot be split and is not applied (one warning counts them). Segments without one
  take the first ``Default_dimension_specification`` (2.4+) whose ``Dimension_value_range``
  (``Minimum``–``Maximum``, a length unit) holds their length.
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
    part_number,
    required_id,
    some_ids,
    text,
)
from graphs.formats._xmltools import where as _where
from schemas.topology import HarnessTopology

__all__ = ["KNOWN_VERSIONS", "kbl_version", "read_kbl"]

#: KBL releases this reader was written against (major.minor).
KNOWN_VERSIONS = ("2.3", "2.4", "2.5")

_LENGTH_TAGS = ("Virtual_length", "Physical_length")
_NULLS = {"/NULL", "NULL", "-", "n/a"}
# What a node may reference, best name first.
_CONNECTOR = "Connector_occurrence"
_BOXES = ("Component_box_occurrence", "Component_occurrence")
_TERMINALS = ("Special_terminal_occurrence", "Terminal_occurrence")


def kbl_version(root: etree._Element) -> str | None:
    """The container's ``version_id`` ("2.3 SR-1", "2.4"), or ``None``.

    Parameters
    ----------
    root : lxml.etree._Element
        The ``KBL_container`` element.

    Returns
    -------
    str or None
        The stated version, stripped; ``None`` if absent or blank.
    """
    value = root.get("version_id")
    return value.strip() if value and value.strip() else None


def read_kbl(root: etree._Element, *, name: str | None = None) -> tuple[HarnessTopology, list[str]]:
    """Build the topology of a parsed KBL container (lengths in metres).

    Parameters
    ----------
    root : lxml.etree._Element
        The ``KBL_container`` element.
    name : str, optional
        Topology name used when the file names no harness.

    Returns
    -------
    topology : HarnessTopology
        Units "m"; not yet checked structurally.
    warnings : list of str
        What was read leniently: unknown lengths or diameters, unresolved
        references, an unfamiliar version.

    Raises
    ------
    InvalidTopology
        Naming the element, if a ``Node`` or ``Segment`` lacks its ``id`` or
        a segment lacks or misnames an end node.
    """
    warnings: list[str] = []
    version = kbl_version(root)
    if version is None:
        warnings.append("KBL_container has no version_id; read as KBL 2.x")
    elif not any(version.startswith(v) for v in KNOWN_VERSIONS):
        warnings.append(
            f"KBL version {version!r} is not one Loom knows ({', '.join(KNOWN_VERSIONS)}); "
            "read as KBL 2.x"
        )
    index = id_index(root)
    units = UnitResolver(index, _unit, tag="Unit")
    owners = _terminal_owners(root)

    nodes: list[dict[str, Any]] = []
    node_ids: set[str] = set()
    node_of: dict[str, str] = {}  # a node, or what a node references → the node
    for el in children(root, "Node"):
        ident = _required_id(el)
        node_ids.add(ident)
        for ref in (text(el, "Referenced_components") or "").split():
            node_of.setdefault(ref, ident)
        node_of[ident] = ident
        node: dict[str, Any] = {"id": ident, "label": text(el, "Id")}
        connector = _connector_at(el, index, owners, warnings)
        if connector is not None:
            node["connector"] = connector
        nodes.append(node)

    segments: list[dict[str, Any]] = []
    no_length: list[str] = []
    no_diameter: list[str] = []
    for el in children(root, "Segment"):
        ident = _required_id(el)
        ends = {tag: _end_node(el, tag, node_ids) for tag in ("Start_node", "End_node")}
        length = _length(el, units, warnings)
        diameter = _diameter(el, units, warnings)
        if length is None:
            no_length.append(ident)
        if diameter is None:
            no_diameter.append(ident)
        label = text(el, "Id")
        segments.append(
            {
                "id": ident,
                "from": ends["Start_node"],
                "to": ends["End_node"],
                "length": length,
                "diameter": diameter,
                "labels": [label] if label else [],
            }
        )
    if no_length:
        warnings.append(
            f"{len(no_length)} KBL segment(s) without a usable Virtual_length or "
            f"Physical_length: {some_ids(no_length)}"
        )
    if no_diameter:
        warnings.append(
            f"{len(no_diameter)} KBL segment(s) without a usable cross-section area "
            f"(diameter unknown): {some_ids(no_diameter)}"
        )

    apply_tolerances(
        segments,
        _explicit_tolerances(root, segments, node_of, units, warnings),
        default_tolerances(
            children(root, "Default_dimension_specification"),
            tags=("Dimension_value_range", "Unit_component", "Tolerance_indication"),
            units=units,
            tolerance=lambda indication, _: _tolerance(indication, units, warnings),
        ),
        fmt="KBL",
        warnings=warnings,
    )

    spec = harness_document(
        _harness_name(root, warnings),
        given=name,
        source="KBL Harness Part_number and Description",
        part_number=_harness_part_number(root, warnings),
        nodes=nodes,
        segments=segments,
        warnings=warnings,
    )
    return spec, warnings


def _unit(el: etree._Element) -> Scale | None:
    dimension = {"square": 2, "cubic": 3}.get((text(el, "Si_dimension") or "").lower(), 1)
    scale = si_unit(text(el, "Si_unit_name"), text(el, "Si_prefix"), dimension)
    return scale if scale is not None else named_unit(text(el, "Unit_name"))


def _value(
    el: etree._Element, units: UnitResolver, dimension: int, what: str, warnings: list[str]
) -> float | None:
    """A ``Value_component``/``Unit_component`` pair in metres^dimension, or ``None``."""
    return measured_value(
        el,
        units,
        dimension,
        what,
        warnings,
        value_tag="Value_component",
        unit_tag="Unit_component",
        square_lengths=True,
    )


def _length(el: etree._Element, units: UnitResolver, warnings: list[str]) -> float | None:
    candidates = [
        (length_el, f"{_where(el)} {tag}")
        for tag in _LENGTH_TAGS
        if (length_el := child(el, tag)) is not None
    ]
    return first_positive_length(
        candidates, lambda e, what: _value(e, units, 1, what, warnings), warnings
    )


def _tolerance(el: etree._Element, units: UnitResolver, warnings: list[str]) -> float | None:
    """A ``Tolerance``'s symmetric deviation (m): the larger of its two limits."""
    limits = [
        _value(limit, units, 1, f"{_where(el)} {tag}", warnings)
        if (limit := child(el, tag)) is not None
        else None
        for tag in ("Lower_limit", "Upper_limit")
    ]
    return symmetric(*limits)


def _explicit_tolerances(
    root: etree._Element,
    segments: list[dict[str, Any]],
    node_of: dict[str, str],
    units: UnitResolver,
    warnings: list[str],
) -> dict[str, float]:
    """Segment id → the tolerance of the one ``Dimension_specification`` on it (metres)."""
    segment_ids = {s["id"] for s in segments}
    by_ends: dict[frozenset[str], list[str]] = {}
    for s in segments:
        by_ends.setdefault(frozenset((s["from"], s["to"])), []).append(s["id"])
    found: dict[str, float] = {}
    spanning: list[str] = []
    for dim in children(root, "Dimension_specification"):
        indication = child(dim, "Tolerance_indication")
        tolerance = None if indication is None else _tolerance(indication, units, warnings)
        if tolerance is None:
            continue
        named = (text(dim, "Segments") or "").split()
        if named:
            targets = [ref for ref in named if ref in segment_ids] if len(named) == 1 else []
        else:
            ends = [node_of.get(text(dim, tag) or "") for tag in ("Origin", "Target")]
            known = frozenset(end for end in ends if end is not None)
            targets = by_ends.get(known, []) if len(known) == 2 else []
        if len(targets) != 1:
            spanning.append(dim.get("id") or _where(dim))
            continue
        if targets[0] in found:
            warnings.append(
                f"KBL {_where(dim)}: segment {targets[0]!r} already has a tolerance; "
                "the first one is used"
            )
            continue
        found[targets[0]] = tolerance
    if spanning:
        warnings.append(
            f"{len(spanning)} KBL Dimension_specification(s) with a tolerance do not span exactly "
            f"one segment; not applied per segment: {some_ids(spanning)}"
        )
    return found


def _diameter(el: etree._Element, units: UnitResolver, warnings: list[str]) -> float | None:
    return cross_section_diameter(
        el,
        "Cross_section_area_information",
        lambda area_el, what: _value(area_el, units, 2, what, warnings),
    )


def _required_id(el: etree._Element) -> str:
    return required_id(el, fmt="KBL")


def _end_node(el: etree._Element, tag: str, node_ids: set[str]) -> str:
    return end_node(el, tag, node_ids, fmt="KBL", node_kind="Node")


def _terminal_owners(root: etree._Element) -> dict[str, str]:
    """Terminal occurrence id → ``Id`` of the connector whose contact point holds it."""
    owners: dict[str, str] = {}
    for connector in root.iter():
        if local(connector) != _CONNECTOR:
            continue
        label = text(connector, "Id") or connector.get("id")
        if not label:
            continue
        for point in children(connector, "Contact_points"):
            for part in (text(point, "Associated_parts") or "").split():
                owners.setdefault(part, label)
    return owners


def _connector_at(
    node: etree._Element,
    index: dict[str, etree._Element],
    owners: dict[str, str],
    warnings: list[str],
) -> str | None:
    ranked: list[tuple[int, str]] = []
    for ref in (text(node, "Referenced_components") or "").split():
        el = index.get(ref)
        if el is None:
            warnings.append(f"KBL {_where(node)}: Referenced_components {ref!r} is not defined")
            continue
        kind = local(el)
        own = text(el, "Id") or ref
        if kind == _CONNECTOR:
            ranked.append((0, own))
        elif kind in _BOXES:
            ranked.append((1, own))
        elif kind in _TERMINALS:
            ranked.append((2, owners.get(ref, own)))
    names = list(dict.fromkeys(label for _, label in sorted(ranked, key=lambda r: r[0])))
    return ", ".join(names) if names else None


def _harness_name(root: etree._Element, warnings: list[str]) -> str | None:
    harnesses = list(children(root, "Harness"))
    if not harnesses:
        return None
    if len(harnesses) > 1:
        warnings.append(f"KBL file holds {len(harnesses)} Harness elements; named after the first")
    parts = [text(harnesses[0], tag) for tag in ("Part_number", "Description")]
    words = [p for p in parts if p and p not in _NULLS]
    return " ".join(words) or None


def _harness_part_number(root: etree._Element, warnings: list[str]) -> str | None:
    harness = child(root, "Harness")
    if harness is None:
        return None
    return part_number(
        text(harness, "Part_number"), source="KBL Harness/Part_number", warnings=warnings
    )
