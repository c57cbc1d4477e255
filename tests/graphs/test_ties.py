"""Exact ties of Eq. 4 between sibling leaves: the observed lengths keep their design order."""

from __future__ import annotations

import pytest

import graphs._match_programme as programme
from graphs.observed import build_observed
from graphs.optimal import match
from graphs.topology import Topology, build_topology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from tests.factories import design

SHORT, LONG = 0.1379, 0.1388  # movo's Segment_11 and Segment_13: leaves of one node


def _star() -> Topology:
    """A trunk ``s0`` and two leaves ``s1`` (137.9 mm) and ``s2`` (138.8 mm) at node ``b``."""
    doc = design([("a", "b"), ("b", "c"), ("b", "d")], [0.2, SHORT, LONG]).to_json_dict()
    return build_topology(HarnessTopology.model_validate(doc))


def _seen(leaves: tuple[float, float]) -> ObservedGraphSpec:
    """The star observed: trunk ``t`` exact, leaves ``x`` and ``y`` measuring ``leaves``."""
    return ObservedGraphSpec.model_validate(
        {
            "units": "m",
            "nodes": [{"id": n} for n in ("m", "r", "x", "y")],
            "segments": [
                {"id": "t", "from": "r", "to": "m", "length": 0.2},
                {"id": "x", "from": "m", "to": "x", "length": leaves[0]},
                {"id": "y", "from": "m", "to": "y", "length": leaves[1]},
            ],
        }
    )


def _partner_of_short(leaves: tuple[float, float]) -> str:
    best = match(_star(), build_observed(_seen(leaves)), k=0).best
    (found,) = [m.observed for m in best.assignment if m.segment == "s1"]
    return found[0]


@pytest.mark.parametrize("leaves", [(0.1360, 0.1370), (0.1370, 0.1360), (0.1395, 0.1400)])
def test_both_short_or_both_long_the_shorter_is_the_shorter(leaves: tuple[float, float]) -> None:
    # both observed lengths below both designs (or both above): Eq. 4 costs the two
    # assignments exactly the same (3.7 mm), so the squared differences decide
    shorter = "x" if leaves[0] < leaves[1] else "y"
    assert _partner_of_short(leaves) == shorter
    result = match(_star(), build_observed(_seen(leaves)), k=1)
    want = abs(min(leaves) - SHORT) + abs(max(leaves) - LONG)
    assert result.best.cost == pytest.approx(want, abs=1e-12)  # Eq. 4 itself, unchanged
    assert result.margin == pytest.approx(0.0, abs=1e-12)  # and still a tie: not sure


def test_without_the_tie_break_one_numbering_is_swapped(monkeypatch: pytest.MonkeyPatch) -> None:
    # the control: the solver alone keeps whichever tied assignment it meets first, so the
    # answer follows how the observed leaves happen to be numbered
    monkeypatch.setattr(programme, "TIE_BREAK_MAX_ROWS", 0)
    numberings = ((0.1360, 0.1370), (0.1370, 0.1360))
    partners = [_partner_of_short(leaves) for leaves in numberings]
    assert partners[0] == partners[1]  # the same observed id, whichever is shorter


def test_where_eq_4_differs_it_decides() -> None:
    # observed lengths on either side of the designs: Eq. 4 itself tells them apart
    # (137.8 and 138.9 mm kept in order cost 0.2 mm, exchanged 2.0 mm)
    assert _partner_of_short((0.1378, 0.1389)) == "x"
    assert _partner_of_short((0.1389, 0.1378)) == "y"
