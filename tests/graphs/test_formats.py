"""Importers of harness designs: content detection, KBL, VEC, trackDLO, safety.

Data-set tests read the shipped designs through ``harness_dir`` and skip
without ``LOOM_DATA``; the rest build their documents in memory.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from bench.guards import billion_laughs
from graphs.formats import FORMATS, ImportResult, _xsd, detect_format, read_topology
from graphs.topology import _degrees, build_topology, summarize
from schemas.errors import InvalidTopology, LoomError, UnsupportedFormat
from tests.conftest import require_data

BEETLE = "kbl/2018-12-27-volkswagen-vobesng-old-beetle"
KBL_FILES = {
    "generator": f"{BEETLE}/kblxml_2.3sr-1_000971230_ltgs_generator_170718.kbl",
    "movo": f"{BEETLE}/kblxml_2.3sr-1_000971619_ltgs_movo_170718.kbl",
    "batterie_plus": f"{BEETLE}/kblxml_2.3sr-1_000971228_ltgs_batterie_plus_170718.kbl",
    "batt_minus": f"{BEETLE}/kblxml_2.3sr-1_000971235_ltgs_batt._minus_170718.kbl",
    "getriebe": f"{BEETLE}/kblxml_2.3sr-1_000971250_ltgs_getriebe_170718.kbl",
    "component_box": (
        "kbl/2015-03-19-volkswagen-vobes-component-box/vobes_sample_kbl24_mit_sicherungstraeger.kbl"
    ),
}
# name: (nodes, segments, leaves, branch points, version); movo has one inliner.
KBL_COUNTS = {
    "generator": (4, 3, 3, 1, "2.3 SR-1"),
    "movo": (31, 30, 20, 10, "2.3 SR-1"),
    "component_box": (23, 22, 15, 8, "2.4"),
    "batterie_plus": (2, 1, 2, 0, "2.3 SR-1"),
    "batt_minus": (2, 1, 2, 0, "2.3 SR-1"),
    "getriebe": (2, 1, 2, 0, "2.3 SR-1"),
}
TRACKDLO = ["arena", "modelY", "partial", "roboCable", "singleDLO"]
VEC_FILE = "vec/routing-examples.vec"

MINIMAL = {
    "name": "paper-fig2",
    "units": "m",
    "nodes": [{"id": "n0"}, {"id": "n1"}],
    "segments": [{"id": "s0", "from": "n0", "to": "n1", "length": 0.345}],
    "root": "n0",
}


def _read(harness_dir: Path, rel: str) -> bytes:
    path = harness_dir / rel
    return require_data("harness", path).read_bytes()


def _leaves(result: ImportResult) -> set[str]:
    degree = _degrees(result.topology)
    return {n.id for n in result.topology.nodes if degree[n.id] == 1}


def _xsd_warnings(result: ImportResult) -> list[str]:
    return [w for w in result.warnings if w.startswith("XSD") or "XSD" in w]


# --- synthetic KBL ----------------------------------------------------------------------------

_KBL_NS = "http://www.prostep.org/Car_electric_container/KBL2.3/KBLSchema"


def _kbl(
    segments: str,
    *,
    nodes: int = 2,
    units: str = "",
    harness: str = "<Part_number>P-1</Part_number><Description>Test</Description>",
    namespaced: bool = True,
) -> bytes:
    """A small KBL container: ``Node_1..Node_n``, the given segments, mm and mm² units."""
    node_xml = "".join(f'<Node id="Node_{i}"><Id>N{i}</Id></Node>' for i in range(1, nodes + 1))
    unit_xml = (
        '<Unit id="mm"><Si_unit_name>metre</Si_unit_name><Si_prefix>milli</Si_prefix></Unit>'
        '<Unit id="mm2"><Si_unit_name>metre</Si_unit_name><Si_prefix>milli</Si_prefix>'
        "<Si_dimension>square</Si_dimension></Unit>" + units
    )
    root = "kbl:KBL_container" if namespaced else "KBL_container"
    xmlns = f' xmlns:kbl="{_KBL_NS}"' if namespaced else ""
    body = f'<Harness id="H">{harness}</Harness>' if harness else ""
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<{root}{xmlns} id="C" version_id="2.4">'
        f"{body}{node_xml}{segments}{unit_xml}</{root}>"
    ).encode()


def _segment(
    ident: str,
    start: str,
    end: str,
    *,
    length: str = '<Virtual_length id="{id}_v"><Unit_component>mm</Unit_component>'
    "<Value_component>250</Value_component></Virtual_length>",
    area: str = "12.566371",
    area_unit: str = "mm2",
) -> str:
    area_xml = (
        f'<Cross_section_area_information id="{ident}_x"><Value_determination>calculated'
        f'</Value_determination><Area id="{ident}_a"><Unit_component>{area_unit}</Unit_component>'
        f"<Value_component>{area}</Value_component></Area></Cross_section_area_information>"
        if area
        else ""
    )
    return (
        f'<Segment id="{ident}"><Id>{ident}-label</Id>{length.format(id=ident)}'
        f"<End_node>{end}</End_node><Start_node>{start}</Start_node>{area_xml}</Segment>"
    )


# --- Loom JSON --------------------------------------------------------------------------------


def test_minimal_json_is_read_as_written() -> None:
    result = read_topology(json.dumps(MINIMAL).encode())
    assert result.format == "json"
    assert result.format_version is None
    assert result.topology.name == "paper-fig2"
    assert result.topology.units == "m"
    assert result.topology.root == "n0"
    assert result.topology.segments[0].length == pytest.approx(0.345)
    assert result.warnings == ()
    assert build_topology(result.topology).root == "n0"


def test_json_in_millimetres_comes_back_in_metres() -> None:
    doc = {**MINIMAL, "units": "mm"}
    doc["segments"] = [{**MINIMAL["segments"][0], "length": 345.0, "diameter": 8.0}]
    result = read_topology(json.dumps(doc).encode())
    assert result.topology.units == "m"
    assert result.topology.segments[0].length == pytest.approx(0.345)
    assert result.topology.segments[0].diameter == pytest.approx(0.008)


def test_json_with_utf8_bom_and_leading_whitespace() -> None:
    result = read_topology(b"\xef\xbb\xbf \n" + json.dumps(MINIMAL).encode())
    assert result.format == "json"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"segments": [{"id": "s0", "from": "n0", "to": "n1", "length": 0.3, "colour": "r"}]},
         "segments[0].colour"),
        ({"segments": [{"id": "s0", "from": "n0", "to": "n1", "length": -1}]},
         "segments[0].length"),
        ({"units": "inch"}, "units"),
    ],
)  # fmt: skip
def test_json_schema_errors_name_the_field(change: dict, field: str) -> None:
    with pytest.raises(InvalidTopology) as info:
        read_topology(json.dumps({**MINIMAL, **change}).encode())
    assert info.value.field == field


def test_json_structural_errors_come_from_check_topology() -> None:
    doc = {**MINIMAL, "segments": [{"id": "s0", "from": "n0", "to": "n9", "length": 0.3}]}
    with pytest.raises(InvalidTopology) as info:
        read_topology(json.dumps(doc).encode())
    assert info.value.field == "segments[0].to"
    assert "'n9'" in info.value.message


def test_name_fills_in_only_where_the_file_has_none() -> None:
    nameless = {k: v for k, v in MINIMAL.items() if k != "name"}
    assert read_topology(json.dumps(nameless).encode(), name="upload").topology.name == "upload"
    named = read_topology(json.dumps(MINIMAL).encode(), name="upload")
    assert named.topology.name == "paper-fig2"
    with pytest.raises(InvalidTopology) as info:
        read_topology(json.dumps(nameless).encode())
    assert info.value.field == "name"


@pytest.mark.parametrize("text", ['{"name": "x", ', '{"nodes": [1 2]}', "[1, 2"])
def test_invalid_json_says_where(text: str) -> None:
    with pytest.raises(InvalidTopology, match=r"invalid JSON at line \d+, column \d+"):
        read_topology(text.encode())


# --- detection and refusal --------------------------------------------------------------------


@pytest.mark.parametrize("content", [b"", b"   \n\t  ", b"\xef\xbb\xbf"])
def test_empty_content_is_refused(content: bytes) -> None:
    with pytest.raises(UnsupportedFormat, match=r"empty|whitespace"):
        read_topology(content)


@pytest.mark.parametrize(
    "content",
    [
        b"hello, world",
        b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR",
        b"name,units\npaper,m\n",
        b"[1, 2, 3]",
        b'{"vertices": [], "edges": []}',
        b'<?xml version="1.0"?><svg xmlns="http://www.w3.org/2000/svg"/>',
        b"<KBL/>",
    ],
)
def test_unknown_content_is_unsupported(content: bytes) -> None:
    with pytest.raises(UnsupportedFormat) as info:
        read_topology(content)
    assert info.value.message
    assert isinstance(info.value, LoomError)


def test_detection_is_by_content_not_name() -> None:
    kbl = _kbl(_segment("S1", "Node_1", "Node_2"))
    assert read_topology(kbl, name="design.json").format == "kbl"
    assert detect_format(kbl) == "kbl"
    assert detect_format(json.dumps(MINIMAL).encode()) == "json"
    assert detect_format(json.dumps({"topologyModel": [[0, 1], [1, 0]]}).encode()) == "trackdlo"
    assert set(FORMATS) == {"json", "kbl", "vec", "trackdlo"}


def test_non_bytes_input_is_a_type_error() -> None:
    with pytest.raises(TypeError):
        read_topology(json.dumps(MINIMAL))  # type: ignore[arg-type]


def test_content_above_max_bytes_is_refused() -> None:
    content = json.dumps(MINIMAL).encode()
    with pytest.raises(UnsupportedFormat, match="above the limit"):
        read_topology(content, max_bytes=len(content) - 1)
    assert read_topology(content, max_bytes=len(content)).format == "json"


@pytest.mark.parametrize("encoding", ["utf-8", "utf-16", "utf-32"])
def test_billion_laughs_is_refused_before_parsing(encoding: str) -> None:
    # how fast: bench/guards.py (a timing bound fails on a busy machine)
    content = billion_laughs().encode(encoding)
    with pytest.raises(UnsupportedFormat, match="DOCTYPE"):
        read_topology(content)


def test_external_entity_is_refused() -> None:
    xxe = (
        b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        b"<VecContent>&x;</VecContent>"
    )
    with pytest.raises(UnsupportedFormat, match="DOCTYPE"):
        read_topology(xxe)


def test_entity_declaration_without_doctype_keyword_is_refused() -> None:
    with pytest.raises(UnsupportedFormat, match="ENTITY"):
        read_topology(b'<KBL_container><!ENTITY a "b"></KBL_container>')


def test_malformed_xml_gives_line_and_column() -> None:
    broken = _kbl(_segment("S1", "Node_1", "Node_2")).replace(b"</Segment>", b"</Segmnt>")
    with pytest.raises(InvalidTopology, match=r"malformed XML at line 2, column \d+: .*Segm"):
        read_topology(broken)


# --- KBL (synthetic) --------------------------------------------------------------------------


def test_kbl_synthetic_lengths_diameters_labels() -> None:
    result = read_topology(_kbl(_segment("S1", "Node_1", "Node_2")))
    seg = result.topology.segments[0]
    assert (seg.from_, seg.to) == ("Node_1", "Node_2")
    assert seg.length == pytest.approx(0.25)
    assert seg.diameter == pytest.approx(0.004, rel=1e-6)  # 12.566 mm² is a 4 mm circle
    assert seg.labels == ["S1-label"]
    assert [n.label for n in result.topology.nodes] == ["N1", "N2"]
    assert result.topology.name == "P-1 Test"
    assert result.format_version == "2.4"


def test_kbl_without_namespace_reads_the_same() -> None:
    plain = read_topology(_kbl(_segment("S1", "Node_1", "Node_2"), namespaced=False))
    assert plain.topology.segments[0].length == pytest.approx(0.25)


def test_kbl_physical_length_and_other_units() -> None:
    physical = (
        '<Physical_length id="{id}_p"><Unit_component>cm</Unit_component>'
        "<Value_component>12.5</Value_component></Physical_length>"
    )
    units = (
        '<Unit id="cm"><Si_unit_name>metre</Si_unit_name><Si_prefix>centi</Si_prefix></Unit>'
        '<Unit id="sqmm"><Unit_name>mm²</Unit_name></Unit>'
    )
    segment = _segment("S1", "Node_1", "Node_2", length=physical, area_unit="sqmm")
    seg = read_topology(_kbl(segment, units=units)).topology.segments[0]
    assert seg.length == pytest.approx(0.125)
    assert seg.diameter == pytest.approx(0.004, rel=1e-6)


def test_kbl_unresolvable_units_leave_values_unknown_with_warnings() -> None:
    bad_length = (
        '<Virtual_length id="{id}_v"><Unit_component>nowhere</Unit_component>'
        "<Value_component>100</Value_component></Virtual_length>"
    )
    segment = _segment("S1", "Node_1", "Node_2", length=bad_length, area="")
    result = read_topology(_kbl(segment))
    seg = result.topology.segments[0]
    assert seg.length is None
    assert seg.diameter is None
    text = "\n".join(result.warnings)
    assert "'nowhere'" in text
    assert "cross-section" in text
    assert "segment lengths are unknown" in text  # from check_topology


def test_kbl_name_falls_back_to_argument_then_unnamed() -> None:
    segment = _segment("S1", "Node_1", "Node_2")
    assert read_topology(_kbl(segment, harness=""), name="mine").topology.name == "mine"
    assert read_topology(_kbl(segment, harness="")).topology.name == "unnamed"
    nulls = "<Part_number>/NULL</Part_number><Description>Kabel</Description>"
    assert read_topology(_kbl(segment, harness=nulls)).topology.name == "Kabel"


def test_kbl_segment_to_undefined_node_names_the_segment() -> None:
    with pytest.raises(InvalidTopology, match=r"Segment 'S1'.*Node_7") as info:
        read_topology(_kbl(_segment("S1", "Node_1", "Node_7")))
    assert info.value.field == "Segment[S1].End_node"


def test_kbl_two_pieces_is_a_structural_error() -> None:
    two = _segment("S1", "Node_1", "Node_2") + _segment("S2", "Node_3", "Node_4")
    with pytest.raises(InvalidTopology, match="separate pieces"):
        read_topology(_kbl(two, nodes=4))


def test_kbl_unknown_version_is_a_warning() -> None:
    content = _kbl(_segment("S1", "Node_1", "Node_2")).replace(b'"2.4"', b'"3.0"')
    result = read_topology(content)
    assert any("'3.0'" in w for w in result.warnings)


# --- KBL (shipped Volkswagen files) -----------------------------------------------------------


@pytest.mark.parametrize("key", list(KBL_COUNTS))
def test_shipped_kbl_counts(harness_dir: Path, key: str) -> None:
    nodes, segments, leaves, branches, version = KBL_COUNTS[key]
    result = read_topology(_read(harness_dir, KBL_FILES[key]))
    summary = summarize(result.topology)
    assert result.format == "kbl"
    assert result.format_version == version
    assert (summary.nodes, summary.segments, summary.leaves) == (nodes, segments, leaves)
    assert summary.cycles == 0
    assert summary.branches == branches
    build_topology(result.topology)  # a tree: directs without error


@pytest.mark.parametrize("key", list(KBL_COUNTS))
def test_shipped_kbl_lengths_in_metres_and_diameters(harness_dir: Path, key: str) -> None:
    result = read_topology(_read(harness_dir, KBL_FILES[key]))
    assert result.topology.units == "m"
    for seg in result.topology.segments:
        assert seg.length is not None and 0.01 <= seg.length <= 5.0, seg
        assert seg.diameter is not None and 0.001 <= seg.diameter <= 0.05, seg
        assert seg.labels and seg.labels[0]
    assert result.warnings == ()


@pytest.mark.parametrize("key", list(KBL_COUNTS))
def test_shipped_kbl_validates_against_its_xsd(harness_dir: Path, key: str) -> None:
    result = read_topology(_read(harness_dir, KBL_FILES[key]), xsd_dir=harness_dir / "xsd")
    assert _xsd_warnings(result) == []


@pytest.mark.parametrize("key", list(KBL_COUNTS))
def test_shipped_kbl_every_leaf_has_its_connector(harness_dir: Path, key: str) -> None:
    result = read_topology(_read(harness_dir, KBL_FILES[key]))
    leaves = _leaves(result)
    for node in result.topology.nodes:
        assert (node.connector is not None) == (node.id in leaves), node


def test_generator_details(harness_dir: Path) -> None:
    result = read_topology(_read(harness_dir, KBL_FILES["generator"]))
    spec = result.topology
    assert spec.name == "000971230 LTGS Generator"
    assert summarize(spec).total_length_m == pytest.approx(0.362629225)
    by_id = {n.id: n for n in spec.nodes}
    assert by_id["Node_1"].label == "PNID1"
    # Two Connector_occurrences referenced directly, one ring terminal via its terminal.
    assert {n.connector for n in spec.nodes} == {"TMM.2A1", None, "XA.C.1", "XB.C.1"}
    assert by_id["Node_4"].connector == "XB.C.1"
    diameters = {s.id: s.diameter for s in spec.segments}
    assert diameters["Segment_1"] == pytest.approx(0.009, rel=1e-6)  # 63.617 mm²
    assert diameters["Segment_3"] == pytest.approx(0.004, rel=1e-6)  # 12.566 mm²


def test_kbl_xsd_violation_is_a_warning(harness_dir: Path) -> None:
    content = _read(harness_dir, KBL_FILES["generator"])
    broken = content.replace(b"<Id>PNID2</Id>", b"", 1)  # Node/Id is required
    result = read_topology(broken, xsd_dir=harness_dir / "xsd")
    found = _xsd_warnings(result)
    assert found and re.match(r"XSD kbl23_sr1\.xsd: line \d+: ", found[0])
    assert len(result.topology.nodes) == 4  # imported regardless


def test_kbl_many_xsd_violations_are_capped(harness_dir: Path) -> None:
    content = _read(harness_dir, KBL_FILES["movo"])
    broken = re.sub(rb"<Id>PNID\d+</Id>", b"", content)
    result = read_topology(broken, xsd_dir=harness_dir / "xsd")
    found = _xsd_warnings(result)
    assert len(found) == _xsd.MAX_REPORTED + 1
    assert re.search(r"\d+ more violation", found[-1])


def test_kbl_corrupted_tag_is_a_clear_error(harness_dir: Path) -> None:
    content = _read(harness_dir, KBL_FILES["generator"])
    corrupted = content.replace(b"<End_node>Node_2</End_node>", b"<End_node>Node_2</End_nod>", 1)
    line = content[: content.index(b"<End_node>Node_2</End_node>")].count(b"\n") + 1
    with pytest.raises(InvalidTopology, match=rf"malformed XML at line {line}, column \d+"):
        read_topology(corrupted)


def test_missing_matching_xsd_is_a_warning(harness_dir: Path, tmp_path: Path) -> None:
    content = _read(harness_dir, KBL_FILES["component_box"])
    (tmp_path / "kbl23_sr1.xsd").write_bytes((harness_dir / "xsd" / "kbl23_sr1.xsd").read_bytes())
    result = read_topology(content, xsd_dir=tmp_path)
    assert any("no XSD for KBL 2.4" in w for w in result.warnings)
    gone = read_topology(content, xsd_dir=tmp_path / "absent")
    assert any("does not exist" in w for w in gone.warnings)


def test_compiled_schemas_are_cached(harness_dir: Path) -> None:
    content = _read(harness_dir, KBL_FILES["getriebe"])
    read_topology(content, xsd_dir=harness_dir / "xsd")
    hits = _xsd._compiled.cache_info().hits
    read_topology(content, xsd_dir=harness_dir / "xsd")
    assert _xsd._compiled.cache_info().hits == hits + 1


# --- VEC --------------------------------------------------------------------------------------


def test_vec_routing_example(harness_dir: Path) -> None:
    result = read_topology(_read(harness_dir, VEC_FILE), xsd_dir=harness_dir / "xsd")
    spec = result.topology
    summary = summarize(spec)
    assert result.format == "vec"
    assert result.format_version == "2.1.0"
    assert (summary.nodes, summary.segments, summary.cycles) == (8, 8, 1)
    assert all(s.length is None for s in spec.segments)
    assert summary.total_length_m is None
    assert any("cycle" in w for w in result.warnings)
    assert any("variants" in w for w in result.warnings)
    assert _xsd_warnings(result) == []
    assert spec.name == "HARNESS-1"
    labels = {n.label: n.connector for n in spec.nodes}
    assert {k: v for k, v in labels.items() if v} == {"ND-1": "A1", "ND-3": "A2", "ND-7": "A3"}
    assert sorted(s.labels[0] for s in spec.segments) == [f"SEG-{i}" for i in range(1, 9)]


def _vec(segment_extra: str) -> bytes:
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<vec:VecContent xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xmlns:vec="http://www.prostep.org/ecad-if/2011/vec" id="C">
  <VecVersion>2.1.0</VecVersion>
  <DocumentVersion id="D"><DocumentNumber>H-7</DocumentNumber>
    <Specification xsi:type="vec:TopologySpecification" id="T">
      <TopologyNode id="A"><Identification>a</Identification></TopologyNode>
      <TopologyNode id="B"><Identification>b</Identification></TopologyNode>
      <TopologySegment id="S"><Identification>s</Identification>
        <EndNode>B</EndNode><StartNode>A</StartNode>{segment_extra}</TopologySegment>
    </Specification>
  </DocumentVersion>
  <Unit xsi:type="vec:SIUnit" id="mm"><SiUnitName>Metre</SiUnitName>
    <SiPrefix>Milli</SiPrefix></Unit>
  <Unit xsi:type="vec:SIUnit" id="mm2"><Exponent>2</Exponent><SiUnitName>Metre</SiUnitName>
    <SiPrefix>Milli</SiPrefix></Unit>
  <Unit xsi:type="vec:ImperialUnit" id="in"><ImperialUnitName>Inch</ImperialUnitName></Unit>
</vec:VecContent>""".encode()


def _vec_length(classification: str, value: float, unit: str = "mm") -> str:
    return (
        f'<LengthInformation id="L{classification}"><Length id="V{classification}">'
        f"<UnitComponent>{unit}</UnitComponent><ValueComponent>{value}</ValueComponent></Length>"
        f"<Classification>{classification}</Classification></LengthInformation>"
    )


def test_vec_prefers_designed_length_and_converts_units() -> None:
    extra = _vec_length("Adapted", 300) + _vec_length("Designed", 10, unit="in")
    area = (
        '<CrossSectionAreaInformation id="X"><Area id="XA"><UnitComponent>mm2</UnitComponent>'
        "<ValueComponent>28.274334</ValueComponent></Area>"
        "<ValueDetermination>Calculated</ValueDetermination></CrossSectionAreaInformation>"
    )
    result = read_topology(_vec(extra + area))
    seg = result.topology.segments[0]
    assert seg.length == pytest.approx(0.254)
    assert seg.diameter == pytest.approx(0.006, rel=1e-6)
    assert result.topology.name == "H-7"
    assert result.warnings == ()
    adapted = read_topology(_vec(_vec_length("Adapted", 300))).topology.segments[0]
    assert adapted.length == pytest.approx(0.3)


def test_vec_xsd_choice_follows_the_version(harness_dir: Path) -> None:
    patch = _vec("").replace(b"<VecVersion>2.1.0", b"<VecVersion>2.1.1")
    result = read_topology(patch, xsd_dir=harness_dir / "xsd")
    assert any("validated against vec_2.1.0.xsd" in w for w in result.warnings)
    minor = _vec("").replace(b"<VecVersion>2.1.0", b"<VecVersion>2.2.0")
    result = read_topology(minor, xsd_dir=harness_dir / "xsd")
    assert any("no XSD for VEC 2.2.0" in w for w in result.warnings)


# --- trackDLO ---------------------------------------------------------------------------------


@pytest.mark.parametrize("stem", TRACKDLO)
def test_trackdlo_files_import_as_trees(harness_dir: Path, stem: str) -> None:
    raw = _read(harness_dir, f"trackdlo/{stem}.json")
    data = json.loads(raw)
    result = read_topology(raw)
    spec = result.topology
    assert result.format == "trackdlo"
    assert spec.name == data["name"]
    assert len(spec.nodes) == len(data["topologyModel"])
    assert len(spec.segments) == len(spec.nodes) - 1
    assert summarize(spec).cycles == 0
    assert all(s.length is not None and s.length > 0 for s in spec.segments)
    assert result.warnings == ()
    build_topology(spec)
    radii = sorted(2 * b["radius"] for b in data["branchSpecifications"].values())
    assert sorted(s.diameter for s in spec.segments) == pytest.approx(radii)
    assert all(s.color and s.color.startswith("#") for s in spec.segments)


def test_trackdlo_model_y(harness_dir: Path) -> None:
    spec = read_topology(_read(harness_dir, "trackdlo/modelY.json")).topology
    segs = {(s.from_, s.to): s for s in spec.segments}
    assert set(segs) == {("n0", "n1"), ("n1", "n2"), ("n1", "n3")}
    assert segs["n0", "n1"].length == pytest.approx(0.22)
    assert segs["n0", "n1"].diameter == pytest.approx(0.03)  # branch_1, radius 0.015
    assert segs["n1", "n3"].diameter == pytest.approx(0.02)
    assert segs["n1", "n3"].labels == ["branch_3"]
    assert segs["n1", "n3"].color == "#ff0000"


def test_trackdlo_branch_spans_pass_through_nodes() -> None:
    # 0 - 1 - 2 (branch point) - 3 ; 2 - 4 - 5 : nodes 1 and 4 are pass-through.
    m = [[0.0] * 6 for _ in range(6)]
    for i, j, length in [(0, 1, 0.1), (1, 2, 0.2), (2, 3, 0.3), (2, 4, 0.4), (4, 5, 0.5)]:
        m[i][j] = m[j][i] = length
    doc = {
        "name": "y",
        "topologyModel": m,
        "branchSpecifications": {
            "branch_1": {"radius": 0.01, "color": [0, 0, 1], "length": 0.3},
            "branch_2": {"radius": 0.02, "color": [0, 1, 0]},
            "branch_3": {"radius": 0.03, "color": [255, 0, 0], "length": 0.9},
        },
    }
    result = read_topology(json.dumps(doc).encode())
    by_ends = {(s.from_, s.to): s for s in result.topology.segments}
    assert by_ends["n0", "n1"].diameter == by_ends["n1", "n2"].diameter == pytest.approx(0.02)
    assert by_ends["n2", "n3"].diameter == pytest.approx(0.04)
    assert by_ends["n2", "n4"].diameter == by_ends["n4", "n5"].diameter == pytest.approx(0.06)
    assert by_ends["n4", "n5"].color == "#ff0000"
    assert result.warnings == ()


def test_trackdlo_branches_that_do_not_line_up_are_not_applied() -> None:
    doc = {
        "topologyModel": [[0, 0.2, 0], [0.2, 0, 0.3], [0, 0.3, 0]],
        "branchSpecifications": {"branch_1": {"radius": 0.01}, "branch_2": {"radius": 0.02}},
    }
    result = read_topology(json.dumps(doc).encode(), name="chain")
    assert result.topology.name == "chain"
    assert all(s.diameter is None for s in result.topology.segments)
    assert any("branchSpecifications" in w for w in result.warnings)
    doc["branchSpecifications"] = {"branch_1": {"radius": 0.01, "length": 0.9}}
    wrong = read_topology(json.dumps(doc).encode())
    assert all(s.diameter is None for s in wrong.topology.segments)
    assert any("0.9 m long" in w for w in wrong.warnings)


@pytest.mark.parametrize(
    ("matrix", "field"),
    [
        ([[0, 1], [1]], "topologyModel[1]"),
        ([[0, -1], [-1, 0]], "topologyModel[0][1]"),
        ([[0, "a"], ["a", 0]], "topologyModel[0][1]"),
        ([], "topologyModel"),
    ],
)
def test_trackdlo_bad_matrix_names_the_entry(matrix: list, field: str) -> None:
    with pytest.raises(InvalidTopology) as info:
        read_topology(json.dumps({"topologyModel": matrix}).encode())
    assert info.value.field == field


def test_trackdlo_asymmetry_is_a_warning() -> None:
    doc = {"topologyModel": [[0, 0.5], [0.4, 0]]}
    result = read_topology(json.dumps(doc).encode())
    assert result.topology.segments[0].length == pytest.approx(0.5)
    assert any("not symmetric" in w for w in result.warnings)


def test_lengths_are_finite_everywhere(harness_dir: Path) -> None:
    for rel in [*KBL_FILES.values(), *(f"trackdlo/{s}.json" for s in TRACKDLO)]:
        for seg in read_topology(_read(harness_dir, rel)).topology.segments:
            assert seg.length is not None and math.isfinite(seg.length)


# --- declared encodings the DOCTYPE scan cannot read ---------------------------------------


def test_xml_declared_as_utf7_is_refused_before_parsing() -> None:
    # "+ADw-" is "<" in UTF-7: the byte scan would not see this declaration
    content = (
        b'<?xml version="1.0" encoding="UTF-7"?>'
        b'+ADw-!DOCTYPE KBL_container +AFs-+ADw-!ENTITY x "y"+AD4-+AF0-+AD4-'
        b"<KBL_container/>"
    )
    with pytest.raises(UnsupportedFormat, match="UTF-7") as caught:
        read_topology(content)
    assert caught.value.field == "$" and caught.value.status == 415


@pytest.mark.parametrize("declared", ["EBCDIC-US", "ISO-2022-JP", "utf-32"])
def test_other_declared_byte_encodings_are_refused(declared: str) -> None:
    content = f'<?xml version="1.0" encoding="{declared}"?><KBL_container/>'.encode()
    with pytest.raises(UnsupportedFormat, match=declared):
        read_topology(content)


@pytest.mark.parametrize(
    ("declared", "codec"),
    [("UTF-8", "utf-8"), ("us-ascii", "utf-8"), ("ISO-8859-1", "latin-1"), ("UTF-16", "utf-16")],
)
def test_scannable_declared_encodings_still_parse(declared: str, codec: str) -> None:
    text = _kbl(_segment("S1", "Node_1", "Node_2")).decode("utf-8")
    body = re.sub(r"^<\?xml[^>]*\?>", "", text)
    content = f'<?xml version="1.0" encoding="{declared}"?>{body}'.encode(codec)
    assert read_topology(content).format == "kbl"
