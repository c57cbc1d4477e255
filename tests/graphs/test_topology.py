"""The topology contract: what a customer may upload, and each specific error."""

from __future__ import annotations

import math

import pytest

from graphs.topology import NodeKind, build_topology, check_topology, summarize
from schemas.errors import InvalidTopology, NotATree
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from tests.factories import design, paper_harness

MINIMAL = {
    "name": "paper-fig2",
    "units": "m",
    "nodes": [{"id": "n0"}, {"id": "n1"}],
    "segments": [{"id": "s0", "from": "n0", "to": "n1", "length": 0.345}],
    "root": "n0",
}


def parse(data: dict) -> HarnessTopology:
    spec = validate_as(HarnessTopology, data, InvalidTopology)
    check_topology(spec)
    return spec


def with_segment(**changes: object) -> dict:
    segment = {**MINIMAL["segments"][0], **changes}
    return {**MINIMAL, "segments": [segment]}


def test_minimal_document_is_accepted_as_written() -> None:
    spec = parse(MINIMAL)
    topo = build_topology(spec)
    assert topo.root == "n0"
    assert [s.id for s in topo.segments] == ["s0"]
    assert topo.segments[0].length == pytest.approx(0.345)
    assert spec.to_json_dict()["segments"][0]["from"] == "n0"


def test_optional_fields_are_accepted() -> None:
    data = {
        **MINIMAL,
        "nodes": [{"id": "n0", "label": "X1", "connector": "1J0 973 802"}, {"id": "n1"}],
        "segments": [
            {
                "id": "s0",
                "from": "n0",
                "to": "n1",
                "length": 0.345,
                "diameter": 0.012,
                "color": "black",
                "labels": ["main"],
                "features": {"tape": "PVC"},
            }
        ],
    }
    seg = build_topology(parse(data)).segments[0]
    assert (seg.diameter, seg.color, seg.labels, seg.features) == (
        0.012,
        "black",
        ("main",),
        {"tape": "PVC"},
    )


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({**MINIMAL, "colour": "red"}, "colour"),
        (with_segment(lenght=3), "segments[0].lenght"),
        ({**MINIMAL, "nodes": [{"id": "n0", "kind": "leaf"}, {"id": "n1"}]}, "nodes[0].kind"),
    ],
)
def test_unknown_fields_are_rejected_by_name(data: dict, field: str) -> None:
    with pytest.raises(InvalidTopology) as err:
        parse(data)
    assert err.value.field == field
    assert "unknown field" in err.value.message


@pytest.mark.parametrize("bad", [0.0, -0.2, math.nan, math.inf, -math.inf, "long"])
def test_bad_lengths_name_the_segment(bad: object) -> None:
    with pytest.raises(InvalidTopology) as err:
        parse(with_segment(length=bad))
    assert err.value.field == "segments[0].length"


def test_missing_length_is_an_error_but_null_means_unknown() -> None:
    segment = {k: v for k, v in MINIMAL["segments"][0].items() if k != "length"}
    with pytest.raises(InvalidTopology) as err:
        parse({**MINIMAL, "segments": [segment]})
    assert err.value.field == "segments[0].length"
    spec = parse(with_segment(length=None))
    assert summarize(spec).total_length_m is None
    assert any("unknown" in w for w in check_topology(spec))


def test_millimetres_become_metres() -> None:
    spec = parse({**with_segment(length=345.0, diameter=12.0), "units": "mm"})
    seg = build_topology(spec).segments[0]
    assert seg.length == pytest.approx(0.345)
    assert seg.diameter == pytest.approx(0.012)
    assert summarize(spec).total_length_m == pytest.approx(0.345)


def test_units_must_be_metres_or_millimetres() -> None:
    with pytest.raises(InvalidTopology) as err:
        parse({**MINIMAL, "units": "in"})
    assert err.value.field == "units"


def test_not_an_object() -> None:
    with pytest.raises(InvalidTopology):
        validate_as(HarnessTopology, [1, 2], InvalidTopology)


@pytest.mark.parametrize(
    ("data", "field", "words"),
    [
        ({**MINIMAL, "segments": []}, "segments", "at least one segment"),
        (
            {**MINIMAL, "nodes": [{"id": "n0"}, {"id": "n1"}, {"id": "n1"}]},
            "nodes[2].id",
            "duplicate node id 'n1'",
        ),
        (
            {
                **MINIMAL,
                "nodes": [{"id": "n0"}, {"id": "n1"}, {"id": "n2"}],
                "segments": [
                    {"id": "s0", "from": "n0", "to": "n1", "length": 1},
                    {"id": "s0", "from": "n1", "to": "n2", "length": 1},
                ],
            },
            "segments[1].id",
            "duplicate segment id 's0'",
        ),
        (with_segment(to="n7"), "segments[0].to", "'n7' is not defined"),
        (with_segment(to="n0"), "segments[0]", "starts and ends"),
        (
            {
                **MINIMAL,
                "nodes": [{"id": c} for c in ("n0", "n1", "x", "y")],
                "segments": [
                    {"id": "s0", "from": "n0", "to": "n1", "length": 1},
                    {"id": "s1", "from": "x", "to": "y", "length": 1},
                ],
            },
            "segments",
            "2 separate pieces",
        ),
        (
            {
                **MINIMAL,
                "nodes": [{"id": c} for c in ("n0", "n1", "n2")],
                "segments": [
                    {"id": "s0", "from": "n0", "to": "n1", "length": 1},
                    {"id": "s1", "from": "n1", "to": "n2", "length": 1},
                ],
                "root": "n1",
            },
            "root",
            "must be a leaf",
        ),
        ({**MINIMAL, "root": "nx"}, "root", "not a defined node"),
    ],
)
def test_each_structural_error_names_its_element(data: dict, field: str, words: str) -> None:
    with pytest.raises(InvalidTopology) as err:
        parse(data)
    assert err.value.field == field
    assert words in err.value.message


def test_a_cycle_imports_with_a_warning_but_is_not_a_tree() -> None:
    spec = design([("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")])
    warnings = check_topology(spec)
    assert any("cycle" in w for w in warnings)
    assert summarize(spec).cycles == 1
    with pytest.raises(NotATree):
        build_topology(spec)


def test_directed_tree_from_the_default_root() -> None:
    spec = design([("b", "z"), ("b", "c"), ("b", "a"), ("c", "d"), ("c", "e")])
    topo = build_topology(spec)
    assert topo.root == "a"  # the leaf whose id sorts first
    assert topo.segments[0].parent == "a"
    assert topo.kind["b"] is NodeKind.BRANCH and topo.kind["z"] is NodeKind.LEAF
    for seg in topo.segments:
        assert topo.parent_segment[seg.child] == seg.id
        assert seg.id in topo.children[seg.parent]
    with pytest.raises(InvalidTopology):
        build_topology(spec, root="b")


def test_paper_harness_summary() -> None:
    s = summarize(paper_harness())
    assert (s.nodes, s.segments, s.leaves, s.branches, s.inliners) == (10, 9, 6, 4, 0)
    assert s.total_length_m == pytest.approx(2.01)
    assert s.cycles == 0


def test_inliners_are_counted() -> None:
    s = summarize(design([("a", "b"), ("b", "c"), ("c", "d"), ("c", "e"), ("c", "f")]))
    assert (s.leaves, s.branches, s.inliners) == (4, 1, 1)


# --- lengths whose sum overflows ------------------------------------------------------------


def _chain(length: float, n: int = 3, units: str = "m") -> dict:
    return {
        "name": "huge",
        "units": units,
        "nodes": [{"id": f"n{i}"} for i in range(n + 1)],
        "segments": [
            {"id": f"s{i}", "from": f"n{i}", "to": f"n{i + 1}", "length": length} for i in range(n)
        ],
    }


def test_lengths_whose_sum_overflows_are_refused_naming_the_segment() -> None:
    spec = validate_as(HarnessTopology, _chain(1e308), InvalidTopology)  # each one is finite
    with pytest.raises(InvalidTopology, match="add up to more than a float") as caught:
        check_topology(spec)
    assert caught.value.field == "segments[1].length"


def test_a_large_but_finite_total_is_summarised() -> None:
    spec = parse(_chain(1e307))
    assert summarize(spec).total_length_m == pytest.approx(3e307)
    assert summarize(parse(_chain(1e308, n=2, units="mm"))).total_length_m == pytest.approx(2e305)


def test_observed_lengths_whose_sum_overflows_are_refused() -> None:
    from graphs.observed import build_observed
    from schemas.errors import InvalidGraph
    from schemas.graph import ObservedGraphSpec

    spec = ObservedGraphSpec.model_validate({k: _chain(1e308)[k] for k in ("nodes", "segments")})
    with pytest.raises(InvalidGraph) as caught:
        build_observed(spec)
    assert caught.value.field == "segments[1].length"
