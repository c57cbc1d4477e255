"""Per-segment manufacturing tolerance: read from KBL, VEC and JSON, carried into the design.

The KBL and VEC documents are the shipped samples (none of which states a tolerance) with
tolerances added where each schema puts them, and each is checked against its XSD; the tests
skip without ``LOOM_DATA``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from graphs.formats import ImportResult, read_topology
from graphs.topology import build_topology
from schemas.errors import InvalidTopology
from tests.conftest import require_data

MOVO = "kbl/2018-12-27-volkswagen-vobesng-old-beetle/kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl"
BOX = "kbl/2015-03-19-volkswagen-vobes-component-box/vobes_sample_kbl24_mit_sicherungstraeger.kbl"
VEC = "vec/routing-examples.vec"
MM = "id_346_1"  # the millimetre Unit of both Volkswagen files


def _read(harness_dir: Path, rel: str) -> bytes:
    return require_data("harness", harness_dir / rel).read_bytes()


def _xsd_clean(result: ImportResult) -> bool:
    return not [w for w in result.warnings if "XSD" in w]


def _tolerances(result: ImportResult) -> dict[str, float]:
    return {
        s.id: s.length_tolerance for s in result.topology.segments if s.length_tolerance is not None
    }


# --- KBL --------------------------------------------------------------------------------------


def _limit(tag: str, ident: str, value: float) -> str:
    return (
        f'<{tag} id="{ident}"><Unit_component>{MM}</Unit_component>'
        f"<Value_component>{value}</Value_component></{tag}>"
    )


def _dimension(ident: str, inner: str, lower: float | None, upper: float | None) -> str:
    limits = ""
    if lower is not None:
        limits += _limit("Lower_limit", f"{ident}_lo", lower)
    if upper is not None:
        limits += _limit("Upper_limit", f"{ident}_hi", upper)
    return (
        f'<Dimension_specification id="{ident}">{inner}'
        f'<Tolerance_indication id="{ident}_t">{limits}</Tolerance_indication>'
        "</Dimension_specification>\n\t"
    )


def _into_movo(harness_dir: Path, xml: str) -> bytes:
    # KBL 2.3 SR-1: Dimension_specification comes after Connector_housing (and Creation),
    # before General_terminal
    content = _read(harness_dir, MOVO)
    return content.replace(
        b"\n\t<General_terminal", b"\n\t" + xml.encode() + b"<General_terminal", 1
    )


def test_kbl_dimension_between_a_segments_ends_gives_its_tolerance(harness_dir: Path) -> None:
    # Segment_1 runs Node_1 → Node_2; Node_1 holds connector occurrence id_316_0, which may
    # stand for the node as a dimension's origin.
    xml = _dimension("Dim_1", "<Origin>Node_2</Origin><Target>Node_1</Target>", -2, 3)
    xml += _dimension("Dim_2", "<Origin>id_316_0</Origin><Target>Node_2</Target>", -1, 1)
    result = read_topology(_into_movo(harness_dir, xml), xsd_dir=harness_dir / "xsd")
    assert _xsd_clean(result)
    assert _tolerances(result) == {"Segment_1": pytest.approx(0.003)}  # max(|−2|, |+3|) mm
    assert any("already has a tolerance" in w for w in result.warnings)
    segment = build_topology(result.topology).segment("Segment_1")
    assert segment.length_tolerance == pytest.approx(0.003)


def test_kbl_dimension_over_several_segments_is_not_split(harness_dir: Path) -> None:
    # Node_1 → Node_3 spans Segment_1 and Segment_2: its tolerance is the pair's, not each's.
    xml = _dimension("Dim_1", "<Origin>Node_1</Origin><Target>Node_3</Target>", -5, 5)
    result = read_topology(_into_movo(harness_dir, xml), xsd_dir=harness_dir / "xsd")
    assert _xsd_clean(result)
    assert _tolerances(result) == {}
    assert any("do not span exactly one segment" in w and "Dim_1" in w for w in result.warnings)


def test_kbl_tolerance_not_smaller_than_the_length_is_ignored(harness_dir: Path) -> None:
    # Segment_1 is 99.4 mm: limits of 95 / 105 are lengths, not deviations.
    xml = _dimension("Dim_1", "<Origin>Node_1</Origin><Target>Node_2</Target>", 95, 105)
    result = read_topology(_into_movo(harness_dir, xml), xsd_dir=harness_dir / "xsd")
    assert _tolerances(result) == {}
    assert any("cannot be a deviation" in w for w in result.warnings)


def test_kbl_24_named_segment_and_ranged_defaults(harness_dir: Path) -> None:
    default = (
        '<Default_dimension_specification id="DD_1"><Dimension_value_range id="DD_1_r">'
        f"<Unit_component>{MM}</Unit_component><Minimum>0</Minimum><Maximum>150</Maximum>"
        '</Dimension_value_range><Tolerance_indication id="DD_1_t">'
        + _limit("Lower_limit", "DD_1_lo", -4)
        + _limit("Upper_limit", "DD_1_hi", 4)
        + "</Tolerance_indication></Default_dimension_specification>\n\t"
    )
    explicit = _dimension(
        "Dim_1",
        "<Segments>Segment_9</Segments><Origin>Node_1</Origin><Target>Node_2</Target>",
        None,
        1.5,
    )
    content = _read(harness_dir, BOX)
    # KBL 2.4: Default_dimension_specification, then Dimension_specification, before the
    # container's External_reference
    content = content.replace(
        b"\n\t<External_reference",
        b"\n\t" + (default + explicit).encode() + b"<External_reference",
        1,
    )
    result = read_topology(content, xsd_dir=harness_dir / "xsd")
    assert _xsd_clean(result)
    lengths = {s.id: s.length or 0.0 for s in result.topology.segments}
    found = _tolerances(result)
    assert found.pop("Segment_9") == pytest.approx(0.0015)  # its own, not the default
    assert 0 < lengths["Segment_9"] < 0.150
    short = {s for s, length in lengths.items() if 0 < length <= 0.150}
    assert set(found) == short - {"Segment_9"} and short - {"Segment_9"}
    assert all(t == pytest.approx(0.004) for t in found.values())


# --- VEC --------------------------------------------------------------------------------------


def _vec_with_lengths(harness_dir: Path, *, tolerance_on: str, default: bool) -> bytes:
    """The routing example with a designed length on every segment (100 + 10·n mm) and a
    ``Tolerance`` (−2 / +5 mm) on one of them; optionally a default of ± 3 mm up to 445 mm."""
    lines = []
    segment = None
    for line in _read(harness_dir, VEC).decode().split("\n"):
        if "<TopologySegment id=" in line:
            segment = line.split('"')[1]
        if "<StartNode>" in line and segment:  # LengthInformation follows StartNode
            n = int(segment.rsplit("_", 1)[1])
            tolerance = (
                f'<Tolerance id="T_{n}"><LowerBoundary>-2</LowerBoundary>'
                "<UpperBoundary>5</UpperBoundary></Tolerance>"
                if segment == tolerance_on
                else ""
            )
            line += (
                f'<LengthInformation id="L_{n}"><Length id="L_{n}_v"><UnitComponent>Unit_mm'
                f"</UnitComponent><ValueComponent>{100 + 10 * n}</ValueComponent>{tolerance}"
                "</Length><Classification>Designed</Classification></LengthInformation>"
            )
        lines.append(line)
    text = "\n".join(lines)
    if default:
        spec = (
            '<Specification xsi:type="vec:DefaultDimensionSpecification" id="DDS_1">'
            '<Identification>DEFAULTS</Identification><DefaultDimension id="DD_1">'
            '<DimensionValueRange id="DD_1_r"><UnitComponent>Unit_mm</UnitComponent>'
            "<Minimum>0</Minimum><Maximum>445</Maximum></DimensionValueRange>"
            '<DimensionType>Length</DimensionType><ToleranceIndication id="DD_1_t">'
            "<LowerBoundary>-3</LowerBoundary><UpperBoundary>3</UpperBoundary>"
            "</ToleranceIndication></DefaultDimension></Specification>\n    "
        )
        at = text.index('<Specification xsi:type="vec:TopologySpecification"')
        text = text[:at] + spec + text[at:]
    unit = (
        '<Unit xsi:type="vec:SIUnit" id="Unit_mm"><SiUnitName>Metre</SiUnitName>'
        "<SiPrefix>Milli</SiPrefix></Unit>\n"
    )
    return text.replace("</vec:VecContent>", unit + "</vec:VecContent>").encode()


def test_vec_length_tolerance_in_the_lengths_unit(harness_dir: Path) -> None:
    content = _vec_with_lengths(harness_dir, tolerance_on="TopologySegment_00032", default=False)
    result = read_topology(content, xsd_dir=harness_dir / "xsd")
    assert _xsd_clean(result)
    assert _tolerances(result) == {"TopologySegment_00032": pytest.approx(0.005)}


def test_vec_default_dimension_fills_in_by_range(harness_dir: Path) -> None:
    content = _vec_with_lengths(harness_dir, tolerance_on="TopologySegment_00032", default=True)
    result = read_topology(content, xsd_dir=harness_dir / "xsd")
    assert _xsd_clean(result)
    found = _tolerances(result)
    assert found.pop("TopologySegment_00032") == pytest.approx(0.005)  # explicit wins
    lengths = {s.id: s.length or 0.0 for s in result.topology.segments}
    assert set(found) == {s for s, length in lengths.items() if 0 < length <= 0.445} - {
        "TopologySegment_00032"
    }
    assert found and all(t == pytest.approx(0.003) for t in found.values())


# --- JSON -------------------------------------------------------------------------------------


def _json(**segment: object) -> bytes:
    return json.dumps(
        {
            "name": "t",
            "units": "mm",
            "nodes": [{"id": "a"}, {"id": "b"}],
            "segments": [{"id": "s", "from": "a", "to": "b", "length": 300, **segment}],
        }
    ).encode()


def test_json_length_tolerance_is_in_the_designs_units() -> None:
    result = read_topology(_json(length_tolerance=2.5))
    assert result.topology.segments[0].length_tolerance == pytest.approx(0.0025)
    assert build_topology(result.topology).segment("s").length_tolerance == pytest.approx(0.0025)
    assert "length_tolerance" not in read_topology(_json()).topology.to_json_dict()["segments"][0]


@pytest.mark.parametrize("bad", [-1.0, "2 mm", float("inf")])
def test_json_bad_length_tolerance_names_the_field(bad: object) -> None:
    content = (
        _json(length_tolerance=bad)
        if bad != float("inf")
        else _json().replace(b'"length": 300', b'"length": 300, "length_tolerance": 1e999')
    )
    with pytest.raises(InvalidTopology) as caught:
        read_topology(content)
    assert "length_tolerance" in str(caught.value.field)
