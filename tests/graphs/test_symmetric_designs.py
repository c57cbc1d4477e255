"""Stars, spiders and long chains: the matcher's grouped assignment and banded alignment.

Large sibling groups are assigned class by class (sorted where the cost is one-dimensional,
:mod:`graphs._match_groups`); long chains are aligned in a band (:mod:`graphs._long_chains`).
These tests check both against the general programme on designs small enough for it, and that
large symmetric designs match correctly. No timings here: see ``bench/matching.py --scaling``.
"""

from __future__ import annotations

import gc
import math
import random
from decimal import Decimal

import pytest

import graphs._long_chains as long_chains
import graphs._match_groups as groups
import graphs._match_programme as programme
from graphs.examples import chain_topology, observe, star_topology
from graphs.optimal import MatchResult, match
from graphs.topology import Topology, build_topology
from graphs.uniqueness import Tolerances, format_count, uniqueness
from tests.factories import design


def _spread_star(n: int, *, rng: random.Random) -> Topology:
    """A star whose leaf lengths differ by 1 cm steps (distinct beyond 0.1 % noise)."""
    lengths = [0.2 + 0.01 * i for i in range(n)]
    rng.shuffle(lengths)
    return star_topology(lengths)


def _same_ranking(got: MatchResult, want: MatchResult) -> None:
    """The same costs in the same order and count; the same best unless it ties.

    (With L1 length costs, exchanging two leaves whose observations both lie on one side
    of both design lengths costs the same: such ties may be broken either way.)
    """
    costs = [round(m.cost, 12) for m in (got.best, *got.alternatives)]
    assert costs == [round(m.cost, 12) for m in (want.best, *want.alternatives)]
    assert got.solution_count == want.solution_count
    if want.margin is not None and want.margin > 1e-9:
        assert got.best.assignment == want.best.assignment


def test_a_noisy_star_copy_is_assigned_leaf_by_leaf() -> None:
    rng = random.Random(3)
    n = 300  # above GROUP_MIN: the sorted assignment
    topo = _spread_star(n, rng=rng)
    seen = observe(topo, rng=rng, noise=0.001)
    result = match(topo, seen.graph, k=3)
    assert {a.segment: list(a.observed) for a in result.best.assignment} == seen.truth
    assert result.solution_count == math.factorial(n)
    costs = [result.best.cost, *(m.cost for m in result.alternatives)]
    assert len(costs) == 4 and costs == sorted(costs)
    assert result.margin is not None and result.margin > 0
    maps = [tuple(sorted(m.node_map.items())) for m in (result.best, *result.alternatives)]
    assert len(set(maps)) == 4  # four different correspondences


def test_the_3000_leaf_star_of_the_probe_is_matched_with_alternatives() -> None:
    # The probe of issue 18: before, this match never finished (RSS past 10 GB).
    rng = random.Random(18)
    topo = star_topology([rng.uniform(0.05, 2.0) for _ in range(3_000)])
    seen = observe(topo, rng=rng, noise=0.01)
    result = match(topo, seen.graph, k=3)
    costs = [result.best.cost, *(m.cost for m in result.alternatives)]
    assert len(costs) == 4 and costs == sorted(costs)
    maps = {tuple(sorted(m.node_map.items())) for m in (result.best, *result.alternatives)}
    assert len(maps) == 4
    # Sorted pairing is optimal for length-only costs: the best pairs the lengths by rank.
    by_leaf = {a.segment: a.observed[0] for a in result.best.assignment}
    design = sorted(topo.segments, key=lambda s: s.length)
    lengths = {e.id: e.length for e in seen.graph.segments}
    paired = [lengths[by_leaf[s.id]] for s in design]
    assert paired == sorted(paired)


@pytest.mark.parametrize("seed", range(6))
def test_grouped_assignment_and_its_alternatives_equal_the_general_ones(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = random.Random(seed)
    # A spider: single leaves (sorted), inliner leaves and two-leaf arms (Hungarian per class).
    edges = [("c", f"l{i}") for i in range(7)]
    edges += [("c", "m0"), ("m0", "m1"), ("c", "p0"), ("p0", "p1")]
    edges += [("c", f"a{i}") for i in range(3)] + [(f"a{i}", f"a{i}x") for i in range(3)]
    edges += [(f"a{i}", f"a{i}y") for i in range(3)]
    topo = build_topology(design(edges, [rng.uniform(0.05, 1.0) for _ in edges]))
    seen = observe(topo, rng=rng, noise=0.2)
    general = match(topo, seen.graph, k=6)
    monkeypatch.setattr(groups, "GROUP_MIN", 2)
    monkeypatch.setattr(programme, "GROUP_MIN", 2)
    grouped = match(topo, seen.graph, k=6)
    _same_ranking(grouped, general)


@pytest.mark.parametrize(("seed", "leaves", "k"), [(s, 7, 8) for s in range(4)] + [(9, 12, 25)])
def test_sorted_star_equals_the_hungarian_one_with_k_best(
    seed: int, leaves: int, k: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = random.Random(seed)
    topo = star_topology([rng.uniform(0.05, 1.0) for _ in range(leaves)])
    seen = observe(topo, rng=rng, noise=0.3)
    general = match(topo, seen.graph, k=k)
    monkeypatch.setattr(groups, "GROUP_MIN", 2)
    monkeypatch.setattr(programme, "GROUP_MIN", 2)
    _same_ranking(match(topo, seen.graph, k=k), general)


def test_matching_leaves_the_garbage_collector_as_it_found_it() -> None:
    topo = star_topology([0.1, 0.2, 0.3])
    seen = observe(topo, rng=random.Random(1), noise=0.01)
    assert gc.isenabled()
    match(topo, seen.graph, k=1)
    assert gc.isenabled()
    gc.disable()
    try:
        match(topo, seen.graph, k=1)
        assert not gc.isenabled()  # never turns on a collector someone turned off
    finally:
        gc.enable()


def test_a_long_chain_matches_in_its_band() -> None:
    rng = random.Random(4)
    n = 3_000  # 9,000,000 prefix pairs: the banded programme
    topo = chain_topology([rng.uniform(0.05, 1) for _ in range(n)])
    seen = observe(topo, rng=rng, noise=0.01)
    result = match(topo, seen.graph, k=1)
    assert {a.segment: list(a.observed) for a in result.best.assignment} == seen.truth
    assert result.solution_count == 2 and len(result.alternatives) == 1
    assert result.alternatives[0].cost > result.best.cost
    assert result.warnings == (long_chains.BANDED_WARNING,)  # it says it is not proven optimal


def test_a_short_chain_is_proven_optimal_and_says_nothing() -> None:
    rng = random.Random(5)
    topo = chain_topology([rng.uniform(0.05, 1) for _ in range(40)])
    assert match(topo, observe(topo, rng=rng, noise=0.01).graph, k=1).warnings == ()


def test_the_longest_chain_counts_segments_between_visible_nodes() -> None:
    # a -- b -- c -- d (chain of 3), c -- e (a branch at c: c has degree 3)
    ends = [("a", "b"), ("b", "c"), ("c", "d"), ("c", "e")]
    assert long_chains.longest_chain(ends) == 2
    assert long_chains.longest_chain([("a", "b"), ("b", "c"), ("c", "d")]) == 3
    assert long_chains.longest_chain([]) == 0


@pytest.mark.parametrize("seed", range(5))
def test_banded_alignment_equals_the_exact_one_where_both_run(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = random.Random(seed)
    n = 14
    topo = chain_topology([rng.uniform(0.05, 1) for _ in range(n)])
    split = {f"s{i}" for i in rng.sample(range(n), 3)}
    seen = observe(topo, rng=rng, noise=0.05, split=split)
    exact = match(topo, seen.graph, k=1)
    monkeypatch.setattr(long_chains, "EXACT_CELLS", 0)
    banded = match(topo, seen.graph, k=1)
    _same_ranking(banded, exact)
    assert banded.best.assignment == exact.best.assignment


def test_uniqueness_of_a_large_star() -> None:
    n = 20_000
    topo = star_topology([0.1 + 0.001 * i for i in range(n)])
    u = uniqueness(topo, tolerances=Tolerances(length_abs=0.0001))
    assert u.zeta == 0.0 and u.automorphisms == math.factorial(n)
    assert u.zeta_feature == 1.0 and u.ambiguous == ()
    loose = uniqueness(topo, tolerances=Tolerances(length_abs=0.0015))
    assert loose.zeta_feature == 0.0 and loose.ambiguous is not None
    assert [len(g) for g in loose.ambiguous] == [n]


def test_format_count_is_exact_for_huge_counts() -> None:
    for n in (0, 7, 10**30 + 1, math.factorial(3_000), 3**40_000 + 12345):
        assert format_count(n) == str(Decimal(n))
