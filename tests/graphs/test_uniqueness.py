"""Uniqueness ζ, automorphism counts, orbits and feature-aware ambiguity."""

from __future__ import annotations

import itertools
import math
import random
from fractions import Fraction

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from networkx.algorithms.isomorphism import GraphMatcher

from graphs.topology import build_topology
from graphs.uniqueness import Tolerances, count_automorphisms, format_count, uniqueness
from schemas.errors import NotATree
from tests.factories import design, paper_harness, path_edges, random_tree_edges

# --------------------------------------------------------------------------- #
# Known designs


def test_paper_harness_has_eight_automorphisms_and_zeta_one_ninth() -> None:
    u = uniqueness(build_topology(paper_harness()))
    assert u.automorphisms == 8
    assert Fraction(u.zeta).limit_denominator(100) == Fraction(1, 9)
    assert u.unique == ("s1",)
    assert u.orbits == (("s0", "s4"), ("s1",), ("s2", "s3"), ("s5", "s6", "s7", "s8"))


def test_paper_harness_is_unique_by_its_measured_lengths() -> None:
    topo = build_topology(paper_harness())
    tight = uniqueness(topo, tolerances=Tolerances(length_abs=0.01))
    assert tight.zeta_feature == 1.0 and tight.ambiguous == ()
    loose = uniqueness(topo, tolerances=Tolerances(length_abs=0.5))
    assert loose.ambiguous == (("s0", "s4"), ("s2", "s3"), ("s5", "s6", "s7", "s8"))
    assert loose.zeta_feature == pytest.approx(1 / 9)
    # Only the two leaves at b1 (0.225 and 0.1 m) are 0.125 m apart: a tolerance
    # of 0.13 m confuses those two and nothing else.
    mid = uniqueness(topo, tolerances=Tolerances(length_abs=0.13))
    assert mid.ambiguous == (("s7", "s8"),)


def test_y_harness() -> None:
    y = design([("c", "a"), ("c", "b"), ("c", "d")], [0.3, 0.3, 0.5])
    u = uniqueness(build_topology(y), tolerances=Tolerances(length_abs=0.01))
    assert (u.automorphisms, u.zeta) == (6, 0.0)
    assert u.orbits == (("s0", "s1", "s2"),)
    assert u.ambiguous == (("s0", "s1"),)
    assert u.zeta_feature == pytest.approx(1 / 3)


def test_inliner_chains_count_as_one_visible_segment() -> None:
    # One arm of the Y runs through an inliner: a camera cannot see it.
    y = design([("c", "a"), ("c", "b"), ("c", "m"), ("m", "d")], [0.3, 0.4, 0.1, 0.2])
    u = uniqueness(build_topology(y), tolerances=Tolerances(length_abs=0.01))
    assert u.automorphisms == 6
    assert u.orbits == (("s0", "s1", "s2", "s3"),)
    # The chain s2+s3 is 0.3 m long, like s0: those three segments are ambiguous.
    assert u.ambiguous == (("s0", "s2", "s3"),)
    assert u.zeta_feature == pytest.approx(1 / 4)


def test_relative_tolerance_and_diameter() -> None:
    y = design([("c", "a"), ("c", "b"), ("c", "d")], [1.0, 1.04, 2.0], diameters=[5e-3, 9e-3, 5e-3])
    topo = build_topology(y)
    assert uniqueness(topo, tolerances=Tolerances(length_rel=0.05)).ambiguous == (("s0", "s1"),)
    assert uniqueness(topo, tolerances=Tolerances(length_rel=0.03)).ambiguous == ()
    assert uniqueness(topo, tolerances=Tolerances(length_rel=0.05, diameter=1e-3)).ambiguous == ()
    # Only diameters compared: s0 and s2 look alike.
    assert uniqueness(topo, tolerances=Tolerances(diameter=1e-3)).ambiguous == (("s0", "s2"),)


def test_unknown_lengths_are_ambiguous() -> None:
    y = design([("c", "a"), ("c", "b"), ("c", "d")], [None, 0.3, 0.9])
    u = uniqueness(build_topology(y), tolerances=Tolerances(length_abs=0.01))
    assert u.ambiguous == (("s0", "s1", "s2"),)


def test_without_tolerances_no_feature_keys() -> None:
    u = uniqueness(build_topology(paper_harness()))
    assert u.zeta_feature is None and u.ambiguous is None


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf")])
def test_bad_tolerances_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="length_abs"):
        Tolerances(length_abs=bad)


def test_cycles_are_refused() -> None:
    with pytest.raises(NotATree):
        build_topology(design([("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")]))


def test_huge_automorphism_counts_are_exact() -> None:
    # 5000! has 16,326 digits: beyond Python's default int-to-str limit of 4,300.
    star = design([("c", f"l{i:04d}") for i in range(5000)])
    n = count_automorphisms(build_topology(star))
    assert n == math.factorial(5000)
    text = format_count(n)
    assert len(text) == math.floor(math.lgamma(5001) / math.log(10)) + 1
    assert text.startswith("4228577926") and text.endswith("0" * 1249)


# --------------------------------------------------------------------------- #
# Paths: ζ = 1/k for odd k, 0 for even k; mirrored lengths make them unique


@given(k=st.integers(min_value=1, max_value=40))
def test_path_zeta(k: int) -> None:
    u = uniqueness(build_topology(design(path_edges(k))))
    assert u.zeta == (1 / k if k % 2 else 0.0)
    assert u.automorphisms == 2


@given(
    k=st.integers(min_value=2, max_value=30),
    data=st.data(),
)
def test_path_with_distinct_mirrored_lengths_is_unique_by_features(k: int, data) -> None:
    tol = 0.01
    lengths = [data.draw(st.floats(min_value=0.05, max_value=2.0), label=f"l{i}") for i in range(k)]
    mirror_differs = any(abs(lengths[i] - lengths[k - 1 - i]) > tol * 1.5 for i in range(k // 2))
    u = uniqueness(build_topology(design(path_edges(k), lengths)), tolerances=Tolerances(tol))
    if mirror_differs:
        assert u.zeta_feature == 1.0
    symmetric = lengths[: (k + 1) // 2] + lengths[: k // 2][::-1]
    s = uniqueness(build_topology(design(path_edges(k), symmetric)), tolerances=Tolerances(tol))
    assert s.zeta_feature == pytest.approx(u.zeta if k % 2 else 0.0)


# --------------------------------------------------------------------------- #
# Invariance: relabelling ids and moving the root change nothing


@settings(max_examples=60, deadline=None)
@given(n=st.integers(min_value=1, max_value=40), seed=st.integers(0, 2**32 - 1))
def test_invariant_under_relabelling_and_root(n: int, seed: int) -> None:
    rng = random.Random(seed)
    edges = random_tree_edges(n, rng)
    lengths = [rng.choice([0.1, 0.2, 0.3]) for _ in edges]
    tol = Tolerances(length_abs=0.01)
    base = uniqueness(build_topology(design(edges, lengths)), tolerances=tol)

    nodes = sorted({x for e in edges for x in e})
    shuffled = rng.sample([f"x{i}" for i in range(len(nodes))], len(nodes))
    new_names = dict(zip(nodes, shuffled, strict=True))
    seg_names = rng.sample([f"e{i}" for i in range(len(edges))], len(edges))
    order = list(range(len(edges)))
    rng.shuffle(order)
    relabelled = design(
        [(new_names[edges[i][1]], new_names[edges[i][0]]) for i in order],
        [lengths[i] for i in order],
        segment_ids=[seg_names[i] for i in order],
    )
    leaves = [
        x for x in new_names.values() if sum(x in e for e in relabelled_edges(relabelled)) == 1
    ]
    other = uniqueness(build_topology(relabelled, root=rng.choice(leaves)), tolerances=tol)

    back = {seg_names[i]: f"s{i}" for i in range(len(edges))}

    def mapped(groups):
        return tuple(sorted(tuple(sorted(back[s] for s in g)) for g in groups))

    assert other.automorphisms == base.automorphisms
    assert other.zeta == base.zeta and other.zeta_feature == base.zeta_feature
    assert mapped(other.orbits) == base.orbits
    assert mapped(other.ambiguous) == base.ambiguous


def relabelled_edges(spec) -> list[tuple[str, str]]:
    return [(s.from_, s.to) for s in spec.segments]


# --------------------------------------------------------------------------- #
# Brute force: enumerate every automorphism of small trees


def _collapsed(edges: list[tuple[str, str]]) -> nx.Graph:
    g = nx.Graph(edges)
    for node in [v for v in g if g.degree(v) == 2]:
        if g.number_of_nodes() <= 2:
            break
        a, b = g.neighbors(node)
        g.remove_node(node)
        g.add_edge(a, b)
    return g


def _without_inliners(edges: list[tuple[str, str]]) -> list[tuple[str, str]]:
    g = nx.Graph(edges)
    extra = [(v, f"{v}_leaf") for v in g if g.degree(v) == 2]
    return edges + extra


def _brute_force(edges, lengths, tol: Tolerances):
    """Automorphisms as edge permutations; orbits; ambiguous groups, from the definitions."""
    g = nx.Graph()
    index = {}
    for i, (a, b) in enumerate(edges):
        g.add_edge(a, b)
        index[frozenset((a, b))] = i
    count = 0
    orbit_pairs, ambiguous_pairs = [], []
    for mapping in GraphMatcher(g, g).isomorphisms_iter():
        count += 1
        perm = [index[frozenset((mapping[a], mapping[b]))] for a, b in edges]
        orbit_pairs += [(i, j) for i, j in enumerate(perm)]
        moved = [(i, j) for i, j in enumerate(perm) if i != j]
        if moved and all(tol.lengths_agree(lengths[i], lengths[j]) for i, j in moved):
            ambiguous_pairs += moved
    return count, _components(len(edges), orbit_pairs), _components(len(edges), ambiguous_pairs)


def _components(n, pairs):
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(pairs)
    return sorted(tuple(sorted(f"s{i}" for i in c)) for c in nx.connected_components(g))


@settings(max_examples=150, deadline=None)
@given(n=st.integers(min_value=2, max_value=11), seed=st.integers(0, 2**32 - 1))
def test_matches_brute_force_on_small_trees(n: int, seed: int) -> None:
    rng = random.Random(seed)
    edges = _without_inliners(random_tree_edges(n, rng))
    lengths = [rng.choice([0.10, 0.105, 0.12, 0.2]) for _ in edges]
    tol = Tolerances(length_abs=0.01)
    u = uniqueness(build_topology(design(edges, lengths)), tolerances=tol)
    count, orbits, ambiguous = _brute_force(edges, lengths, tol)
    assert u.automorphisms == count
    assert list(u.orbits) == orbits
    assert list(u.ambiguous) == [g for g in ambiguous if len(g) > 1]


@settings(max_examples=100, deadline=None)
@given(n=st.integers(min_value=1, max_value=12), seed=st.integers(0, 2**32 - 1))
def test_inliners_do_not_change_the_automorphism_count(n: int, seed: int) -> None:
    edges = random_tree_edges(n, random.Random(seed))
    count = sum(1 for _ in GraphMatcher(_collapsed(edges), _collapsed(edges)).isomorphisms_iter())
    assert count_automorphisms(build_topology(design(edges))) == count


def test_ten_thousand_segments() -> None:
    rng = random.Random(7)
    edges = random_tree_edges(10_000, rng)
    u = uniqueness(build_topology(design(edges, [rng.uniform(0.05, 1) for _ in edges])))
    assert 0 <= u.zeta <= 1 and u.automorphisms >= 1
    assert sum(len(o) for o in u.orbits) == 10_000
    assert list(itertools.chain.from_iterable(u.orbits)).count("s0") == 1
