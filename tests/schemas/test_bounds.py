"""Names, ids and features are bounded in the wire contracts, naming the field."""

from __future__ import annotations

from typing import Any

import pytest

from schemas.bounds import (
    MAX_FEATURES_CHARS,
    MAX_FEATURES_DEPTH,
    MAX_FEATURES_ENTRIES,
    MAX_ID,
    MAX_NAME,
    text_problem,
)
from schemas.errors import InvalidGraph, InvalidTopology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from schemas.validation import validate_as


def design(**changes: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "name": "d",
        "nodes": [{"id": "a"}, {"id": "b"}],
        "segments": [{"id": "s", "from": "a", "to": "b", "length": 1.0}],
    }
    segment = changes.pop("segment", {})
    doc["segments"][0].update(segment)
    return doc | changes


def nested(depth: int) -> dict[str, Any]:
    """A ``features`` object ``depth`` levels deep (the object itself is level 1)."""
    value: dict[str, Any] = {}
    for _ in range(depth - 1):
        value = {"k": value}
    return value


def refused(doc: dict[str, Any]) -> InvalidTopology:
    with pytest.raises(InvalidTopology) as caught:
        validate_as(HarnessTopology, doc, InvalidTopology)
    return caught.value


def test_a_name_over_256_characters_is_refused() -> None:
    validate_as(HarnessTopology, design(name="n" * MAX_NAME), InvalidTopology)
    error = refused(design(name="n" * (MAX_NAME + 1)))
    assert error.field == "name" and "257 characters" in error.message


def test_ids_over_128_characters_are_refused_wherever_they_are() -> None:
    long_id = "i" * (MAX_ID + 1)
    assert refused(design(segment={"id": long_id})).field == "segments[0].id"
    assert refused(design(root=long_id)).field == "root"
    doc = design()
    doc["nodes"][0]["id"] = long_id
    assert refused(doc).field == "nodes[0].id"


@pytest.mark.parametrize("char", ["\x00", "\x1f", "\x7f", "\x85"])
def test_control_characters_are_refused_in_ids_and_names(char: str) -> None:
    assert refused(design(segment={"id": f"s{char}"})).field == "segments[0].id"
    error = refused(design(name=f"x{char}y"))
    assert error.field == "name" and f"U+{ord(char):04X} at position 1" in error.message


def test_a_lone_surrogate_is_refused() -> None:
    assert refused(design(name="x\ud800")).field == "name"


def test_printable_unicode_is_accepted() -> None:
    assert text_problem("Kabelbaum Ø 12 – 東京 🚗", max_length=MAX_NAME) is None


def test_observed_graph_ids_are_bounded_too() -> None:
    doc = {
        "nodes": [{"id": "a\x00"}, {"id": "b"}],
        "segments": [{"id": "e", "from": "a\x00", "to": "b", "length": 1.0}],
    }
    with pytest.raises(InvalidGraph) as caught:
        validate_as(ObservedGraphSpec, doc, InvalidGraph)
    assert caught.value.field == "nodes[0].id"


def test_features_may_nest_16_levels_but_not_17() -> None:
    validate_as(
        HarnessTopology, design(segment={"features": nested(MAX_FEATURES_DEPTH)}), InvalidTopology
    )
    error = refused(design(segment={"features": nested(MAX_FEATURES_DEPTH + 1)}))
    assert error.field == "segments[0].features" and "deeper than 16" in error.message


def test_features_nested_254_levels_are_refused() -> None:
    error = refused(design(segment={"features": nested(254)}))
    assert error.field == "segments[0].features"


def test_lists_count_as_levels() -> None:
    value: Any = 1
    for _ in range(MAX_FEATURES_DEPTH):
        value = [value]
    assert refused(design(segment={"features": {"k": value}})).field == "segments[0].features"


def test_features_size_is_bounded_by_entries_and_characters() -> None:
    many = {"k": list(range(MAX_FEATURES_ENTRIES))}
    assert "keys and list items" in refused(design(segment={"features": many})).message
    wordy = {"k": "x" * MAX_FEATURES_CHARS}
    assert "characters" in refused(design(segment={"features": wordy})).message
    validate_as(
        HarnessTopology,
        design(segment={"features": {"k": list(range(MAX_FEATURES_ENTRIES - 1))}}),
        InvalidTopology,
    )


def test_the_published_schema_states_the_bounds() -> None:
    schema = HarnessTopology.model_json_schema()
    segment_id = schema["$defs"]["TopologySegment"]["properties"]["id"]
    assert segment_id["maxLength"] == MAX_ID and "pattern" in segment_id
    assert schema["properties"]["name"]["maxLength"] == MAX_NAME
