"""Per-segment confidence (graphs.confidence): exact min-marginals, the sure rule, the verdict."""

from __future__ import annotations

import random

import pytest

from graphs.confidence import NoiseModel
from graphs.examples import observe, paper_harness
from graphs.optimal import match
from graphs.topology import build_topology
from tests.factories import design


def _tree(rng: random.Random, n: int):
    edges = [(f"n{rng.randrange(i)}", f"n{i}") for i in range(1, n + 1)]
    return build_topology(design(edges, [rng.uniform(0.05, 0.6) for _ in edges]))


@pytest.mark.parametrize("seed", range(6))
def test_each_margin_is_the_cheapest_ranked_correspondence_that_assigns_it_otherwise(
    seed: int,
) -> None:
    rng = random.Random(seed)
    topo = build_topology(paper_harness()) if seed % 2 == 0 else _tree(rng, 9)
    seen = observe(topo, rng=rng, noise=0.08)
    result = match(topo, seen.graph, k=400)  # every correspondence of these small spaces, ranked
    best = {a.segment: a for a in result.best.assignment}
    for c in result.confidence:
        others = [
            m
            for m in result.alternatives
            if {a.segment: a for a in m.assignment}.get(c.segment) != best[c.segment]
        ]
        if not others:
            assert c.margin is None and c.sure and c.exchanges_with == ()
            continue
        first = others[0]  # ranked by cost: the min-marginal
        assert c.margin == pytest.approx(first.cost - result.best.cost, abs=1e-12)
        theirs = {a.segment: a for a in first.assignment}
        changed = {s for s, a in best.items() if theirs.get(s) != a} - {c.segment}
        ties = [m for m in others if abs(m.cost - first.cost) < 1e-12]
        # What the cheapest alternative exchanges is named (any one of equally cheap ones);
        # a segment that is not sure names the partners of further alternatives too.
        named = set(c.exchanges_with)
        assert any(
            {s for s, a in best.items() if {x.segment: x for x in m.assignment}.get(s) != a}
            - {c.segment}
            <= named
            for m in ties
        )
        if c.sure:
            assert named == changed or len(ties) > 1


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
