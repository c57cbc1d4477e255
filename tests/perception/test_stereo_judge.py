"""The stereo judge judges exactly and with the match's confidence (issue 16, item 5).

A judge that always says "right" would pass every other stereo test; these feed it wrong
correspondences and assert it says so.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from graphs.confidence import SegmentConfidence
from graphs.optimal import SegmentMatch
from graphs.topology import build_topology
from perception.stereo import judge, match_sample, true_segments
from perception.synthetic import SynthKnobs, synthesize
from tests.factories import paper_harness


@pytest.fixture(scope="module")
def seen():
    topology = build_topology(paper_harness())
    sample = synthesize(topology, seed=11, knobs=SynthKnobs(width=608, height=512, fx=700.0))
    found = match_sample(topology, sample)
    truth = true_segments(found.graph, sample.segments, [s.id for s in sample.truth.segments])
    return topology, found, truth


def _swapped(found, a: str, b: str, confidence: dict[str, tuple[tuple[str, ...], bool]]):
    """``found`` with the observed segments of design segments a and b exchanged."""
    by = {m.segment: m for m in found.result.best.assignment}
    swap = {a: by[b].observed, b: by[a].observed}
    assignment = tuple(
        SegmentMatch(m.segment, swap.get(m.segment, m.observed), m.reversed)
        for m in found.result.best.assignment
    )
    sure = []
    for m in assignment:
        exchanges, is_sure = confidence.get(m.segment, ((), True))
        sure.append(SegmentConfidence(m.segment, 0.1, exchanges, is_sure))
    result = replace(
        found.result, best=replace(found.result.best, assignment=assignment), confidence=tuple(sure)
    )
    return replace(found, result=result)


def test_the_true_correspondence_is_right(seen) -> None:
    topology, found, truth = seen
    verdict = judge(topology, found, truth)
    assert verdict.right and verdict.right_or_flagged and verdict.confidently_wrong == ()


def test_a_swap_the_match_called_sure_is_confidently_wrong(seen) -> None:
    topology, found, truth = seen
    wrong = _swapped(found, "s7", "s8", {})
    verdict = judge(topology, wrong, truth)
    assert not verdict.right and verdict.wrong == ("s7", "s8")
    assert verdict.confidently_wrong == ("s7", "s8") and not verdict.right_or_flagged


def test_a_swap_flagged_with_its_partner_counts_for_accuracy_sure_only(seen) -> None:
    topology, found, truth = seen
    flagged = _swapped(found, "s7", "s8", {"s7": (("s8",), False), "s8": (("s7",), False)})
    verdict = judge(topology, flagged, truth)
    assert not verdict.right and verdict.right_or_flagged
    assert verdict.confidently_wrong == () and verdict.doubtful == ("s7", "s8")


def test_a_swap_flagged_with_the_wrong_partner_is_not_excused(seen) -> None:
    topology, found, truth = seen
    misled = _swapped(found, "s7", "s8", {"s7": (("s5",), False), "s8": (("s7",), False)})
    verdict = judge(topology, misled, truth)
    assert not verdict.right_or_flagged and verdict.confidently_wrong == ()


def _unseen(found, hidden: str, holder: str, confidence: dict[str, tuple[tuple[str, ...], bool]]):
    """``found`` with ``hidden`` left unseen and its observed segment(s) given to ``holder``."""
    by = {m.segment: m for m in found.result.best.assignment}
    assignment = tuple(
        SegmentMatch(m.segment, by[hidden].observed if m.segment == holder else m.observed, False)
        for m in found.result.best.assignment
        if m.segment != hidden
    )
    sure = []
    for m in assignment:
        exchanges, is_sure = confidence.get(m.segment, ((), True))
        sure.append(SegmentConfidence(m.segment, 0.1, exchanges, is_sure))
    result = replace(
        found.result,
        best=replace(found.result.best, assignment=assignment),
        confidence=tuple(sure),
        unmatched_segments=(hidden,),
    )
    return replace(found, result=result)


def test_a_segment_left_unseen_in_view_is_confidently_wrong_unless_named(seen) -> None:
    topology, found, truth = seen
    # s8's image given to s7, s8 reported unseen, nobody in doubt: both confidently wrong
    silent = judge(topology, _unseen(found, "s8", "s7", {}), truth)
    assert silent.wrong == ("s7", "s8") and silent.confidently_wrong == ("s7", "s8")
    # s7 not sure, naming s8: s8's "unseen" is not claimed surely, and s7 holds its image
    named = judge(topology, _unseen(found, "s8", "s7", {"s7": (("s8",), False)}), truth)
    assert named.confidently_wrong == () and named.doubtful == ("s7", "s8")
    assert named.right_or_flagged and not named.right
    # named by a segment that does not hold its image: doubtful, but not excused
    other = judge(topology, _unseen(found, "s8", "s7", {"s5": (("s8",), False)}), truth)
    assert "s8" not in other.confidently_wrong and not other.right_or_flagged
