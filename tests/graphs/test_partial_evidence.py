"""The view chosen by evidence (``partial=None``): a full view far beyond the noise model
gives way to a partial view that explains the observation (issue 16 item 3)."""

from __future__ import annotations

import random

import pytest

from graphs.confidence import FAR_BEYOND, NoiseModel
from graphs.examples import chain_topology, paper_harness
from graphs.optimal import match
from graphs.topology import build_topology
from tests.factories import design
from tests.graphs.observations import assigned, observe

PAPER = build_topology(paper_harness())


def _threshold(neighbour: float, noise: NoiseModel) -> float:
    """The hidden end leaf length L above which a chain's full view is far beyond the noise.

    The full view merges the hidden leaf into its neighbour: one block of two design segments
    (``neighbour`` and L) on one observed segment, length error L, one observed σ, tolerance
    τ · (neighbour + L); far beyond: L > FAR_BEYOND · (k σ + τ (neighbour + L)).
    """
    tau = noise.length_tolerance_rel
    return FAR_BEYOND * (noise.k * noise.length_sigma_m + tau * neighbour) / (1 - FAR_BEYOND * tau)


@pytest.mark.parametrize("seed", range(8))
def test_a_hidden_leaf_at_the_end_of_a_chain_is_reported_unmatched(seed: int) -> None:
    chain = chain_topology([0.3, 0.2, 0.15, 0.12])
    seen = observe(chain, rng=random.Random(seed), noise=0.005, keep={"s0", "s1", "s2"})
    result = match(chain, seen.graph)
    assert result.partial
    assert result.unmatched_segments == ("s3",)
    assert assigned(result.best) == seen.truth
    assert result.verdict == "ok"


def test_forcing_the_full_view_still_merges_the_hidden_leaf() -> None:
    chain = chain_topology([0.3, 0.2, 0.15, 0.12])
    seen = observe(chain, rng=random.Random(0), keep={"s0", "s1", "s2"})
    result = match(chain, seen.graph, partial=False)
    assert not result.partial and result.unmatched_segments == ()
    assert assigned(result.best)["s3"] == assigned(result.best)["s2"]  # merged
    assert result.best.cost == pytest.approx(0.12)
    assert result.verdict == "mismatch"


def test_a_hidden_leaf_behind_a_design_inliner_on_a_branch() -> None:
    # A Y whose arm c–m–d has an inliner m; d's segment is hidden, so the arm is seen ending
    # at m. Collapsed, the observation is still a Y: the full view exists but needs 0.25 m.
    y = build_topology(
        design([("c", "a"), ("c", "b"), ("c", "m"), ("m", "d")], [0.3, 0.5, 0.2, 0.25])
    )
    seen = observe(y, rng=random.Random(3), noise=0.005, keep={"s0", "s1", "s2"})
    result = match(y, seen.graph, k=2)
    assert result.partial and result.unmatched_segments == ("s3",)
    assert assigned(result.best) == seen.truth


def test_a_pixel_graph_with_a_hidden_leaf_is_partial_too() -> None:
    chain = chain_topology([0.3, 0.2, 0.15, 0.12])
    seen = observe(
        chain, rng=random.Random(4), noise=0.005, keep={"s0", "s1", "s2"}, units="px", scale=900.0
    )
    result = match(chain, seen.graph)
    assert result.partial and result.unmatched_segments == ("s3",)
    assert assigned(result.best) == seen.truth
    assert result.scale == pytest.approx(900.0, rel=0.02)


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_full_observations_with_ordinary_noise_stay_full(noise: float) -> None:
    rng = random.Random(11)
    chain = chain_topology([0.3, 0.2, 0.15, 0.12])
    for topo in (PAPER, chain):
        for _ in range(20):
            seen = observe(topo, rng=rng, noise=noise)
            result = match(topo, seen.graph)
            assert not result.partial and result.unmatched_segments == ()
            assert assigned(result.best) == seen.truth


def test_a_full_view_beyond_the_noise_stays_full_when_no_partial_view_explains_it() -> None:
    # 10 % noise: some blocks are far beyond a 2 mm σ, yet no partial view fits every block
    # within the noise model (every observed segment must still be placed), so the full view,
    # and its ``mismatch`` verdict where it has one, stand.
    rng = random.Random(12)
    noise = NoiseModel()
    far = 0
    for _ in range(30):
        seen = observe(PAPER, rng=rng, noise=0.10)
        full = match(PAPER, seen.graph, partial=False, k=0)
        auto = match(PAPER, seen.graph, k=0)
        assert not auto.partial
        assert auto.best.cost == pytest.approx(full.best.cost)
        assert auto.verdict == full.verdict
        far += any(_far(PAPER.segment(s).length, e, noise) for s, e in _errors(full, seen))
    assert far > 0  # the rule was put to the test: the partial view was tried and lost


def _errors(result, seen) -> list[tuple[str, float]]:
    """Each design segment's |observed − design length| (one observed segment each here)."""
    lengths = {e.id: e.length for e in seen.graph.segments}
    return [
        (a.segment, abs(lengths[a.observed[0]] - PAPER.segment(a.segment).length))
        for a in result.best.assignment
    ]


def _far(length: float, error: float, noise: NoiseModel) -> bool:
    bound = noise.k * noise.length_sigma_m + noise.length_tolerance_rel * length
    return error > FAR_BEYOND * bound


def test_the_boundary_is_far_beyond_times_the_noise_bound() -> None:
    noise = NoiseModel()
    limit = _threshold(0.2, noise)
    assert limit == pytest.approx(0.018556, abs=1e-6)
    for leaf, partial in ((1.03 * limit, True), (0.97 * limit, False)):
        chain = chain_topology([0.3, 0.2, leaf])
        seen = observe(chain, rng=random.Random(5), keep={"s0", "s1"})
        result = match(chain, seen.graph)
        assert result.partial is partial
        assert result.unmatched_segments == (("s2",) if partial else ())


def test_the_boundary_follows_the_noise_model() -> None:
    # A 3 cm leaf is far beyond a 2 mm σ but within 3 · (2 · 5 mm + t) of a 5 mm one.
    chain = chain_topology([0.3, 0.2, 0.03])
    seen = observe(chain, rng=random.Random(6), keep={"s0", "s1"})
    loose = NoiseModel(length_sigma_m=0.005)
    assert _threshold(0.2, NoiseModel()) < 0.03 < _threshold(0.2, loose)
    assert match(chain, seen.graph).partial
    assert not match(chain, seen.graph, noise=loose).partial


def test_large_designs_keep_the_full_view() -> None:
    """Above EVIDENCE_MAX_SEGMENTS the partial view is not tried: its solve costs far more."""
    from graphs.optimal import EVIDENCE_MAX_SEGMENTS

    n = EVIDENCE_MAX_SEGMENTS + 6
    chain = chain_topology([0.1 + 0.001 * i for i in range(n - 1)] + [0.3])
    keep = {f"s{i}" for i in range(n - 1)}
    seen = observe(chain, rng=random.Random(0), keep=keep)
    result = match(chain, seen.graph)
    assert not result.partial and result.unmatched_segments == ()
    small = chain_topology([0.3, 0.2, 0.15, 0.12])
    seen = observe(small, rng=random.Random(0), keep={"s0", "s1", "s2"})
    assert match(small, seen.graph).partial
