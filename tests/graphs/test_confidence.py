"""Per-segment confidence (graphs.confidence): exact min-marginals, the sure rule, the verdict."""

from __future__ import annotations

import random

import pytest

from graphs.confidence import NoiseModel, SegmentConfidence, segments_at
from graphs.examples import observe, paper_harness
from graphs.observed import build_observed
from graphs.optimal import Match, SegmentMatch, match
from graphs.topology import Topology, build_topology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from tests.factories import design


def _tree(rng: random.Random, n: int):
    edges = [(f"n{rng.randrange(i)}", f"n{i}") for i in range(1, n + 1)]
    return build_topology(design(edges, [rng.uniform(0.05, 0.6) for _ in edges]))


@pytest.mark.parametrize("partial", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_each_margin_is_the_cheapest_ranked_correspondence_that_assigns_it_otherwise(
    seed: int, partial: bool
) -> None:
    rng = random.Random(seed)
    topo = build_topology(paper_harness()) if seed % 2 == 0 else _tree(rng, 9)
    # a partial view: one leaf segment out of sight (the forbidding solves reuse the
    # unconstrained answers of every sub-tree that cannot make the forbidden pairing, in
    # both views: the margins must be those of the full ranking all the same)
    leaves = sorted(
        s.id for s in topo.segments if topo.degree(s.parent) == 1 or topo.degree(s.child) == 1
    )
    keep = {s.id for s in topo.segments} - {leaves[seed % len(leaves)]} if partial else None
    seen = observe(topo, rng=rng, noise=0.08, keep=keep)
    # every correspondence of these small spaces, ranked; σ wide enough that every block fits
    # (the segments at a block that does not fit are doubted whatever their margins: below)
    result = match(
        topo,
        seen.graph,
        k=400,
        partial=True if partial else None,
        noise=NoiseModel(length_sigma_m=0.02),
    )
    assert result.verdict != "mismatch"
    best = {a.segment: a for a in result.best.assignment}
    for c in result.confidence:
        others = [
            m
            for m in result.alternatives
            if {a.segment: a for a in m.assignment}.get(c.segment) != best[c.segment]
        ]
        if not others:
            assert c.margin is None and c.exchanges_with == () and c.sure
            continue
        first = others[0]  # ranked by cost: the min-marginal
        assert c.margin == pytest.approx(first.cost - result.best.cost, abs=1e-12)
        ties = [m for m in others if abs(m.cost - first.cost) < 1e-12]
        # What the cheapest alternative exchanges is named (any one of equally cheap ones),
        # with what it sees that the best left unseen (a partial view); a segment that is not
        # sure names the partners of further alternatives too.
        named = set(c.exchanges_with)
        assert any(_changed(best, m) - {c.segment} <= named for m in ties)
        if c.sure:
            assert named == _changed(best, first) - {c.segment} or len(ties) > 1


def _changed(best: dict[str, SegmentMatch], other: Match) -> set[str]:
    """The segments ``other`` assigns otherwise than ``best``, or sees where it does not."""
    theirs = {a.segment: a for a in other.assignment}
    return {s for s, a in best.items() if theirs.get(s) != a} | (set(theirs) - set(best))


def test_a_swap_within_the_noise_is_not_sure_and_the_verdict_says_doubtful() -> None:
    # Two leaves at one node, 100 and 101 mm: 1 mm apart, inside 2σ + 1 % of the noise model.
    topo = build_topology(design([("a", "b"), ("b", "c"), ("b", "d")], [0.3, 0.100, 0.101]))
    seen = observe(topo, rng=random.Random(1), noise=0.0)
    result = match(topo, seen.graph, k=1)
    by_segment = {c.segment: c for c in result.confidence}
    assert not by_segment["s1"].sure and by_segment["s1"].exchanges_with == ("s2",)
    assert by_segment["s0"].sure
    assert result.verdict == "doubtful"
    # Measured perfectly and built exactly, the same 1 mm tells them apart.
    exact = match(topo, seen.graph, k=1, noise=NoiseModel(0.0, 0.0))
    assert all(c.sure for c in exact.confidence) and exact.verdict == "ok"


def test_a_branch_built_at_a_wrong_length_is_a_mismatch() -> None:
    spec = paper_harness()
    topo = build_topology(spec)
    assert match(topo, observe(topo, rng=random.Random(2), noise=0.0).graph, k=1).verdict == "ok"
    # The harness on the table was built with s4 5 cm longer than its design says.
    doc = spec.to_json_dict()
    for segment in doc["segments"]:
        if segment["id"] == "s4":
            segment["length"] += 0.05
    seen = observe(build_topology(type(spec).model_validate(doc)), rng=random.Random(2), noise=0)
    assert match(topo, seen.graph, k=1).verdict == "mismatch"


# --- the noise model per segment: the design's tolerance, the observation's σ ----------------


def _star(
    lengths: tuple[float, float, float], tolerances: tuple[float | None, ...] = ()
) -> Topology:
    """A trunk and two leaves at one node (lengths in metres, optional tolerances)."""
    doc = design([("a", "b"), ("b", "c"), ("b", "d")], list(lengths)).to_json_dict()
    for segment, tolerance in zip(doc["segments"], tolerances, strict=False):
        if tolerance is not None:
            segment["length_tolerance"] = tolerance
    return build_topology(HarnessTopology.model_validate(doc))


def _seen(
    lengths: tuple[float, ...], stds: tuple[float | None, ...] = (), units: str = "m"
) -> ObservedGraphSpec:
    """The star as observed (as many of its segments as ``lengths`` has): segment ``e{i}``
    measures ``lengths[i]``, with ``stds[i]``."""
    segments = []
    for i, (end, length) in enumerate(zip("xyz", lengths, strict=False)):
        segment: dict[str, object] = {"id": f"e{i}", "from": "m", "to": end, "length": length}
        if i < len(stds) and stds[i] is not None:
            segment["length_std"] = stds[i]
        segments.append(segment)
    return ObservedGraphSpec.model_validate(
        {
            "units": units,
            "nodes": [{"id": n} for n in "mxyz"[: len(lengths) + 1]],
            "segments": segments,
        }
    )


def _confidence(
    topo: Topology, spec: ObservedGraphSpec, noise: NoiseModel | None = None
) -> tuple[dict[str, SegmentConfidence], str | None]:
    result = match(topo, build_observed(spec), k=1, noise=noise)
    return {c.segment: c for c in result.confidence}, result.verdict


def test_a_design_tolerance_that_allows_the_swap_makes_it_not_sure() -> None:
    # Leaves of 100 and 120 mm: swapping them costs 40 mm, beyond 2 · Σ (2σ + 1 % · L) = 20.4 mm.
    spec = _seen((0.3, 0.100, 0.120))
    sure, _ = _confidence(_star((0.3, 0.100, 0.120)), spec)
    assert sure["s1"].sure and sure["s2"].sure
    # Built to ± 15 mm each (the drawing says so), 40 mm can be manufacturing: not sure.
    loose, said = _confidence(_star((0.3, 0.100, 0.120), (None, 0.015, 0.015)), spec)
    assert not loose["s1"].sure and loose["s1"].exchanges_with == ("s2",)
    assert loose["s0"].sure and said == "doubtful"


def test_a_zero_design_tolerance_replaces_the_relative_default() -> None:
    # 100 and 102 mm, measured with σ = 0.1 mm: swapping costs 4 mm, within the 1 % default
    # (bound 2 · (0.4 mm + 1 mm + 1.02 mm) = 4.8 mm), beyond the noise alone (0.8 mm).
    topo_default = _star((0.3, 0.100, 0.102))
    topo_exact = _star((0.3, 0.100, 0.102), (0.0, 0.0, 0.0))
    spec = _seen((0.3, 0.100, 0.102), (1e-4, 1e-4, 1e-4))
    assert not _confidence(topo_default, spec)[0]["s1"].sure
    assert _confidence(topo_exact, spec)[0]["s1"].sure


def test_the_observations_own_sigma_replaces_the_global_one() -> None:
    topo = _star((0.3, 0.100, 0.120))
    # Leaves measured with σ = 12 mm: a 40 mm swap is within the noise.
    wide, _ = _confidence(topo, _seen((0.3, 0.100, 0.120), (None, 0.012, 0.012)))
    assert not wide["s1"].sure
    # 100 and 101 mm, measured to 0.1 mm and built exactly: told apart (the global 2 mm cannot).
    close = _star((0.3, 0.100, 0.101))
    exact = NoiseModel(length_tolerance_rel=0.0)
    assert not _confidence(close, _seen((0.3, 0.100, 0.101)), exact)[0]["s1"].sure
    assert _confidence(close, _seen((0.3, 0.100, 0.101), (1e-4, 1e-4, 1e-4)), exact)[0]["s1"].sure


def test_length_std_follows_the_graphs_units() -> None:
    topo = _star((0.3, 0.100, 0.120))
    mm = _confidence(topo, _seen((300, 100, 120), (None, 12, 12), units="mm"))[0]
    assert not mm["s1"].sure  # 12 mm, as in metres
    # A pixel graph (1000 px per metre fitted): 12 px is 12 mm.
    px = _confidence(topo, _seen((300, 100, 120), (None, 12, 12), units="px"))[0]
    assert not px["s1"].sure
    assert _confidence(topo, _seen((300, 100, 120), (None, 0.1, 0.1), units="px"))[0]["s1"].sure


def test_the_verdict_weighs_each_blocks_error_by_its_own_sigma() -> None:
    topo = _star((0.3, 0.100, 0.200))
    # The trunk seen 20 mm long: beyond 3 · (2 mm + 3 mm) = 15 mm with the global σ ...
    assert _confidence(topo, _seen((0.32, 0.100, 0.200)))[1] == "mismatch"
    # ... within 3 · (8 mm + 3 mm) where perception says that length has σ = 8 mm.
    assert _confidence(topo, _seen((0.32, 0.100, 0.200), (0.008,)))[1] == "ok"
    # A design tolerance of ± 10 mm on the trunk allows it too.
    assert _confidence(_star((0.3, 0.100, 0.200), (0.010,)), _seen((0.32, 0.100, 0.200)))[1] == "ok"


def test_a_segment_whose_own_block_is_beyond_the_noise_is_never_sure() -> None:
    spec = paper_harness()
    topo = build_topology(spec)
    # The harness on the table has s4 5 cm longer than its design: the verdict is a mismatch,
    # and s4's identity cannot be vouched for, however far its alternatives are.
    doc = spec.to_json_dict()
    for segment in doc["segments"]:
        if segment["id"] == "s4":
            segment["length"] += 0.05
    seen = observe(build_topology(type(spec).model_validate(doc)), rng=random.Random(2), noise=0)
    result = match(topo, seen.graph, k=1)
    by_segment = {c.segment: c for c in result.confidence}
    assert result.verdict == "mismatch"
    assert not by_segment["s4"].sure
    # The segments that meet s4 at a node are not vouched for either: were the misfit a
    # stretch perception gave s4 that is theirs (two cables paired wrongly where they meet),
    # their images could fit them by chance. Each names s4.
    s4 = topo.segment("s4")
    meeting = set(segments_at(topo, s4.parent) + segments_at(topo, s4.child)) - {"s4"}
    assert meeting  # s4 is a leaf: its siblings and its parent's segment
    for seg_id in meeting:
        assert not by_segment[seg_id].sure
        assert "s4" in by_segment[seg_id].exchanges_with
    # segments whose blocks fit and that do not meet s4 stay sure where their margins say so
    assert {s for s, c in by_segment.items() if not c.sure} == {"s4"} | meeting
    assert len(by_segment) > len(meeting) + 1


def test_a_segment_that_may_be_the_one_left_unseen_names_it() -> None:
    # The star with one leaf hidden: the seen leaf (100 mm) may be s1 (100 mm) or s2 (101 mm).
    # The alternative that makes it s2 leaves s1 unseen; s1's exchanges name s2, which only
    # the alternative matches.
    topo = _star((0.3, 0.100, 0.101))
    result = match(topo, build_observed(_seen((0.3, 0.1))), k=1, partial=True)
    (hidden,) = result.unmatched_segments
    by_segment = {c.segment: c for c in result.confidence}
    (seen,) = {"s1", "s2"} - {hidden}
    assert not by_segment[seen].sure
    assert by_segment[seen].exchanges_with == (hidden,)


def test_a_segment_that_does_not_fit_names_the_neighbour_left_unseen() -> None:
    # The star seen with one leaf of 150 mm: neither leaf's length (100, 300 mm) within the
    # noise, and the 100 mm one far nearer (sure by its margin). It does not fit, and the
    # misfit may be the other leaf, left unseen: it is named, so "unseen" is not claimed
    # surely.
    topo = _star((0.3, 0.100, 0.300))
    result = match(topo, build_observed(_seen((0.3, 0.15))), k=1, partial=True)
    assert result.verdict == "mismatch"
    assert result.unmatched_segments == ("s2",)
    by_segment = {c.segment: c for c in result.confidence}
    assert not by_segment["s1"].sure
    assert by_segment["s1"].exchanges_with == ("s2",)
