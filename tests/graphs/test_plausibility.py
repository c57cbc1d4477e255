"""Plausibility warnings: lengths a harness in these units cannot have."""

from __future__ import annotations

import json

import pytest

from graphs.examples import paper_harness
from graphs.formats import read_topology
from graphs.plausibility import is_plausibility_warning, plausibility_warnings
from schemas.topology import HarnessTopology


def _chain(lengths: list[float | None], units: str = "m") -> HarnessTopology:
    nodes = [{"id": f"n{i}"} for i in range(len(lengths) + 1)]
    segments = [
        {"id": f"s{i}", "from": f"n{i}", "to": f"n{i + 1}", "length": value}
        for i, value in enumerate(lengths)
    ]
    return HarnessTopology.model_validate(
        {"name": "chain", "units": units, "nodes": nodes, "segments": segments}
    )


def _in_mm_labelled_m() -> HarnessTopology:
    """The paper's harness, its lengths typed in millimetres but labelled metres."""
    spec = paper_harness()
    segments = [s.model_copy(update={"length": round(s.length * 1000)}) for s in spec.segments]
    return spec.model_copy(update={"segments": segments})


def test_a_plausible_design_has_no_warning() -> None:
    assert plausibility_warnings(paper_harness()) == []
    assert plausibility_warnings(_chain([350, 120, 80], units="mm")) == []  # whole mm are normal
    assert plausibility_warnings(_chain([None, None])) == []


def test_millimetres_labelled_metres_say_so() -> None:
    warnings = plausibility_warnings(_in_mm_labelled_m())
    assert len(warnings) == 3 and all(is_plausibility_warning(w) for w in warnings)
    longer, total, whole = warnings
    assert "9 segments are longer than 50 m" in longer and "typed in millimetres?" in longer
    assert "'s5' (445 m), 's3' (430 m)" in longer and "and 4 more" in longer  # longest first
    assert "totals 2,010 m (over 500 m)" in total
    assert "whole number of at least 10" in whole and "units: m" in whole


def test_one_long_segment_is_named() -> None:
    (warning,) = plausibility_warnings(_chain([0.4, 75.5, 1.2]))
    assert "segment 's1' is longer than 50 m (76 m)" in warning


def test_a_long_harness_of_plausible_segments() -> None:
    (warning,) = plausibility_warnings(_chain([40.5] * 13))
    assert "totals 526 m (over 500 m)" in warning


def test_the_units_are_applied_before_judging() -> None:
    (warning,) = plausibility_warnings(_chain([60_000.0, 0.5], units="mm"))
    assert "'s0' is longer than 50 m (60 m)" in warning
    assert "typed in millimetres" not in warning  # the design says mm: the hint does not apply


@pytest.mark.parametrize(
    ("lengths", "expected"),
    [([10, 20, 30], True), ([10, 20, 30.5], False), ([9, 20, 30], False), ([12, None], True)],
)
def test_whole_metres_of_ten_or_more(lengths: list[float | None], expected: bool) -> None:
    found = any("whole number" in w for w in plausibility_warnings(_chain(lengths)))
    assert found is expected


def test_the_import_carries_the_warnings() -> None:
    doc = _in_mm_labelled_m().to_json_dict()
    result = read_topology(json.dumps(doc).encode())
    assert [w for w in result.warnings if is_plausibility_warning(w)] == plausibility_warnings(
        _in_mm_labelled_m()
    )
    mm = {**doc, "units": "mm"}  # the same numbers, labelled right: nothing to say
    assert not any(
        is_plausibility_warning(w) for w in read_topology(json.dumps(mm).encode()).warnings
    )
