"""The noise model's fields on the wire: a design's ``length_tolerance``, an observation's
``length_std`` (optional, non-negative, in the document's units, in the published schema)."""

from __future__ import annotations

from typing import Any

import pytest

from schemas.errors import InvalidGraph, InvalidTopology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from schemas.validation import validate_as


def _design(**segment: Any) -> dict[str, Any]:
    return {
        "name": "d",
        "units": "mm",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": 250.0, **segment}],
    }


def _graph(**segment: Any) -> dict[str, Any]:
    return {
        "units": "mm",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "e", "from": "a", "to": "b", "length": 251.0, **segment}],
    }


def test_length_tolerance_is_optional_and_converted_with_the_length() -> None:
    plain = validate_as(HarnessTopology, _design(), InvalidTopology)
    assert plain.segments[0].length_tolerance is None
    assert "length_tolerance" not in plain.to_json_dict()["segments"][0]
    given = validate_as(HarnessTopology, _design(length_tolerance=2.0), InvalidTopology)
    assert given.in_metres().segments[0].length_tolerance == pytest.approx(0.002)
    assert given.to_json_dict()["segments"][0]["length_tolerance"] == 2.0
    exact = validate_as(HarnessTopology, _design(length_tolerance=0.0), InvalidTopology)
    assert exact.segments[0].length_tolerance == 0.0  # built exactly: a valid statement


@pytest.mark.parametrize("bad", [-0.5, "1"])
def test_a_bad_length_tolerance_names_the_field(bad: Any) -> None:
    with pytest.raises(InvalidTopology) as caught:
        validate_as(HarnessTopology, _design(length_tolerance=bad), InvalidTopology)
    assert caught.value.field == "segments[0].length_tolerance"


def test_length_std_is_optional_and_refused_when_negative() -> None:
    assert validate_as(ObservedGraphSpec, _graph(), InvalidGraph).segments[0].length_std is None
    spec = validate_as(ObservedGraphSpec, _graph(length_std=1.5), InvalidGraph)
    assert spec.segments[0].length_std == 1.5  # in the graph's units, as `length`
    with pytest.raises(InvalidGraph) as caught:
        validate_as(ObservedGraphSpec, _graph(length_std=-1.0), InvalidGraph)
    assert caught.value.field == "segments[0].length_std"


def test_the_published_schemas_state_both_fields() -> None:
    segment = HarnessTopology.model_json_schema()["$defs"]["TopologySegment"]["properties"]
    observed = ObservedGraphSpec.model_json_schema()["$defs"]["ObservedSegment"]["properties"]
    for field in (segment["length_tolerance"], observed["length_std"]):
        number = next(t for t in field["anyOf"] if t.get("type") == "number")
        assert number["minimum"] == 0 and field["default"] is None and field["description"]
