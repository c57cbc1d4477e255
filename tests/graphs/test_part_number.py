"""KBL and VEC imports carry the harness's part number (``HarnessTopology.part_number``)."""

from __future__ import annotations

import json

from graphs.formats import read_topology
from tests.graphs.test_formats import MINIMAL, _kbl, _segment, _vec, _vec_length

_HARNESS_PART = """  <PartVersion id="PV"><PartNumber>{number}</PartNumber>
    <PrimaryPartType>Harness</PrimaryPartType></PartVersion>
</vec:VecContent>"""


def _kbl_with(harness: str) -> bytes:
    return _kbl(_segment("S1", "Node_1", "Node_2"), harness=harness)


def test_kbl_part_number_is_the_harness_part_number() -> None:
    result = read_topology(
        _kbl_with("<Part_number>4G8-971</Part_number><Description>Door</Description>")
    )
    assert result.topology.part_number == "4G8-971"
    assert result.topology.name == "4G8-971 Door"
    assert result.topology.to_json_dict()["part_number"] == "4G8-971"


def test_kbl_without_a_part_number_has_none() -> None:
    for harness in ("<Part_number>/NULL</Part_number><Description>D</Description>", ""):
        result = read_topology(_kbl_with(harness), name="given")
        assert result.topology.part_number is None
        assert "part_number" not in result.topology.to_json_dict()


def test_an_unstorable_part_number_is_left_out_with_a_warning() -> None:
    result = read_topology(_kbl_with(f"<Part_number>{'9' * 300}</Part_number>"), name="long")
    assert result.topology.part_number is None
    assert any("Part_number" in w and "at most 256" in w for w in result.warnings)
    assert result.topology.name == "long"  # the name made of it is too long as well


def test_vec_part_number_comes_from_the_harness_part_version() -> None:
    doc = _vec(_vec_length("Designed", 300)).decode()
    with_part = doc.replace("</vec:VecContent>", _HARNESS_PART.format(number="HX-7"))
    result = read_topology(with_part.encode())
    assert result.topology.part_number == "HX-7" and result.topology.name == "HX-7"
    assert read_topology(doc.encode()).topology.part_number is None  # DocumentNumber is no part


def test_loom_json_may_state_its_part_number() -> None:
    result = read_topology(json.dumps({**MINIMAL, "part_number": "P-1"}).encode())
    assert result.topology.part_number == "P-1"
