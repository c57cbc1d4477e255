"""The exact matcher: optimum equals brute force, k best, partial views, degree-2 nodes."""

from __future__ import annotations

import itertools
import random

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from networkx.algorithms.isomorphism import GraphMatcher

from graphs.cost import CostWeights, align_chain
from graphs.examples import PAPER_EDGES, paper_harness, random_tree_edges
from graphs.observed import ObservedGraph
from graphs.optimal import match
from graphs.topology import Topology, build_topology
from schemas.errors import Unmatchable
from tests.factories import design
from tests.graphs.observations import assigned, observe

PAPER = build_topology(paper_harness())


def exact(result_match, truth: dict[str, list[str]]) -> bool:
    got = assigned(result_match)
    return all(got.get(k) == v for k, v in truth.items())


# --------------------------------------------------------------------------- #
# The paper's harness


def test_paper_harness_right_match_wins_under_noise() -> None:
    rng = random.Random(3)
    wins = 0
    for _ in range(50):
        obs = observe(PAPER, rng=rng, noise=0.10)
        result = match(PAPER, obs.graph, k=3)
        assert result.solution_count == 8
        assert not result.partial and result.unmatched_segments == ()
        assert result.margin is not None and result.margin >= 0
        wins += exact(result.best, obs.truth)
    assert wins >= 45  # 10 % noise on the Fig. 7 lengths: nearly always right


def test_paper_harness_reversed_flags() -> None:
    obs = observe(PAPER, rng=random.Random(1))
    result = match(PAPER, obs.graph, k=0)
    segs = {s.id: s for s in obs.graph.segments}
    for a in result.best.assignment:
        design = PAPER.segment(a.segment)
        o = segs[a.observed[0]]
        # reversed: the design's `from` maps to the observed `to`.
        from_image = obs.node_names[design.design_from]
        assert a.reversed == (from_image == o.b)


def test_equal_lengths_give_eight_ties() -> None:
    topo = build_topology(design(PAPER_EDGES, [0.2] * 9, root="n0"))
    obs = observe(topo, rng=random.Random(2))
    result = match(topo, obs.graph, k=10)
    assert result.solution_count == 8
    assert [a.cost for a in result.alternatives] == [0.0] * 7  # all 8 solutions, no more
    assert result.margin == 0.0
    distinct = {
        tuple(a.observed for a in m.assignment) for m in (result.best, *result.alternatives)
    }
    assert len(distinct) == 8


def test_relabelled_design_ids_do_not_change_the_match() -> None:
    rng = random.Random(5)
    obs = observe(PAPER, rng=rng, noise=0.05)
    base = match(PAPER, obs.graph, k=2)
    renamed = design(
        [(f"x{a}", f"x{b}") for a, b in PAPER_EDGES],
        [s.length for s in paper_harness().segments],
        segment_ids=[f"seg-{i}" for i in range(9)],
        root="xn0",
    )
    other = match(build_topology(renamed), obs.graph, k=2)
    assert other.best.cost == pytest.approx(base.best.cost)
    assert [a.observed for a in other.best.assignment] == [a.observed for a in base.best.assignment]


def test_pixel_graph_fits_the_scale() -> None:
    rng = random.Random(8)
    obs = observe(PAPER, rng=rng, noise=0.03, units="px", scale=1234.0)
    result = match(PAPER, obs.graph)
    assert result.scale == pytest.approx(1234.0, rel=0.05)
    assert exact(result.best, obs.truth)
    assert result.best.cost < 0.2  # metres, after scaling


def test_millimetre_graph_is_metres_inside() -> None:
    obs = observe(PAPER, rng=random.Random(4), units="mm", scale=1000.0)
    result = match(PAPER, obs.graph)
    assert result.best.cost == pytest.approx(0.0, abs=1e-9)
    assert result.scale is None


# --------------------------------------------------------------------------- #
# Degree-2 nodes


def test_kink_splits_a_design_segment() -> None:
    obs = observe(PAPER, rng=random.Random(6), split={"s3"})
    result = match(PAPER, obs.graph)
    assert not result.partial
    got = assigned(result.best)
    assert got["s3"] == obs.truth["s3"] and len(got["s3"]) == 2
    assert result.best.cost == pytest.approx(0.0, abs=1e-12)


def test_design_inliner_unseen_is_collapsed() -> None:
    # Y with an inliner on one arm; the camera sees the arm as one segment.
    y = build_topology(
        design([("c", "a"), ("c", "b"), ("c", "m"), ("m", "d")], [0.3, 0.5, 0.2, 0.25])
    )
    seen = observe(
        build_topology(design([("c", "a"), ("c", "b"), ("c", "d")], [0.3, 0.5, 0.45])),
        rng=random.Random(1),
    )
    result = match(y, seen.graph)
    got = assigned(result.best)
    assert got["s2"] == got["s3"] == seen.truth["s2"]
    assert result.best.cost == pytest.approx(0.0, abs=1e-12)


def test_design_inliner_seen_is_matched_one_to_one() -> None:
    y = build_topology(
        design([("c", "a"), ("c", "b"), ("c", "m"), ("m", "d")], [0.3, 0.5, 0.2, 0.25])
    )
    obs = observe(y, rng=random.Random(2))
    result = match(y, obs.graph)
    assert exact(result.best, obs.truth)


# --------------------------------------------------------------------------- #
# Partial views


def test_partial_view_leaves_unseen_segments_unmatched() -> None:
    # The harness without the two leaves at b1 (n4): n4 becomes an observed leaf.
    keep = {f"s{i}" for i in range(9)} - {"s7", "s8"}
    obs = observe(PAPER, rng=random.Random(7), keep=keep)
    result = match(PAPER, obs.graph, k=2)
    assert result.partial
    assert set(result.unmatched_segments) == {"s7", "s8"}
    assert exact(result.best, obs.truth)
    assert int(result.solution_count) >= 1


def test_partial_view_hidden_branch_makes_a_degree_2_node() -> None:
    # Hide s4 (the leaf at b3 = n2): n2 is seen with degree 2, so s1 and s2 look like
    # one chain through a design branch node whose third branch is unseen.
    keep = {f"s{i}" for i in range(9)} - {"s4"}
    obs = observe(PAPER, rng=random.Random(9), keep=keep)
    result = match(PAPER, obs.graph)
    assert result.partial and result.unmatched_segments == ("s4",)
    assert exact(result.best, obs.truth)


def test_truncated_leaf_ends_inside_its_design_segment() -> None:
    obs = observe(PAPER, rng=random.Random(10), truncate={"s5": 0.5})
    result = match(PAPER, obs.graph)
    assert exact(result.best, obs.truth)
    assert result.best.cost == pytest.approx(0.0, abs=1e-12)  # shorter is free
    longer = observe(PAPER, rng=random.Random(10), truncate={"s5": 1.2})
    assert match(PAPER, longer.graph).best.residuals["length"] > 0


def test_full_only_refuses_a_partial_view() -> None:
    keep = {f"s{i}" for i in range(9)} - {"s7", "s8"}
    obs = observe(PAPER, rng=random.Random(7), keep=keep)
    with pytest.raises(Unmatchable):
        match(PAPER, obs.graph, partial=False)


def test_observation_larger_than_the_design_is_unmatchable() -> None:
    y = build_topology(design([("c", "a"), ("c", "b"), ("c", "d")]))
    star4 = build_topology(design([("c", "a"), ("c", "b"), ("c", "d"), ("c", "e")]))
    with pytest.raises(Unmatchable):
        match(y, observe(star4, rng=random.Random(0)).graph)


# --------------------------------------------------------------------------- #
# Brute force: the exact optimum and the k best


def _edges_graph(edges) -> nx.Graph:
    g = nx.Graph()
    g.add_edges_from(edges)
    return g


def _all_costs(topo: Topology, graph: ObservedGraph) -> list[float]:
    """Cost of every isomorphism design → observed (uncollapsed, lengths only)."""
    t = _edges_graph((s.parent, s.child) for s in topo.segments)
    g = nx.Graph()
    for e in graph.segments:
        g.add_edge(e.a, e.b, length=e.length)
    costs = []
    for m in GraphMatcher(t, g).isomorphisms_iter():
        costs.append(
            sum(abs(s.length - g.edges[m[s.parent], m[s.child]]["length"]) for s in topo.segments)
        )
    return sorted(costs)


def _no_inliners(edges: list[tuple[str, str]]) -> list[tuple[str, str]]:
    g = _edges_graph(edges)
    return edges + [(v, f"{v}_l") for v in g if g.degree(v) == 2]


@settings(max_examples=1000, deadline=None)
@given(n=st.integers(min_value=1, max_value=9), seed=st.integers(0, 2**32 - 1))
def test_optimum_equals_enumeration_minimum(n: int, seed: int) -> None:
    # Without inliners the collapsed view is the paper's; with them the matcher
    # may also exchange chains of different inliner counts (it can only do better).
    rng = random.Random(seed)
    edges = _no_inliners(random_tree_edges(n, rng))
    lengths = [rng.choice([0.1, 0.2, 0.3, 0.5]) for _ in edges]
    topo = build_topology(design(edges, lengths))
    obs = observe(topo, rng=rng, noise=0.2)
    result = match(topo, obs.graph, k=0)
    assert result.best.cost == pytest.approx(_all_costs(topo, obs.graph)[0], abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(min_value=2, max_value=8), seed=st.integers(0, 2**32 - 1))
def test_k_best_equals_enumeration(n: int, seed: int) -> None:
    rng = random.Random(seed)
    edges = _no_inliners(random_tree_edges(n, rng))
    lengths = [rng.choice([0.1, 0.2, 0.3]) for _ in edges]
    topo = build_topology(design(edges, lengths))
    obs = observe(topo, rng=rng, noise=0.2)
    costs = _all_costs(topo, obs.graph)
    result = match(topo, obs.graph, k=4)
    ours = [result.best.cost] + [a.cost for a in result.alternatives]
    assert ours == pytest.approx(costs[:5], abs=1e-9)
    assert result.solution_count == len(costs)


# Partial views against an independent brute force over node maps.


def _brute_partial(topo: Topology, graph: ObservedGraph, max_hidden: int) -> list[float]:
    """Sorted costs of every embedding (a node map of the visible observed nodes)."""
    t = _edges_graph((s.parent, s.child) for s in topo.segments)
    seg_of = {frozenset((s.parent, s.child)): s for s in topo.segments}
    visible = [v for v in graph.nodes if graph.degree(v) != 2]
    chains = []
    seen = set()
    for u in visible:
        for eid in graph.incident[u]:
            if eid in seen:
                continue
            chain, node, e = [], u, graph.edge(eid)
            while True:
                seen.add(e.id)
                chain.append((e, e.a == node))
                node = e.other(node)
                if graph.degree(node) != 2:
                    break
                a, b = graph.incident[node]
                e = graph.edge(b if a == e.id else a)
            chains.append((u, node, chain))
    costs = []
    for image in itertools.permutations(list(t.nodes), len(visible)):
        phi = dict(zip(visible, image, strict=True))
        # an observed end may sit at any design node (a leaf, or a branch or an inliner whose
        # onward segments are unseen); a branch node at one of at least its degree
        if any(t.degree(phi[v]) < graph.degree(v) for v in visible):
            continue
        used_edges, interiors, total, ok = set(), set(), 0.0, True
        for u, v, chain in chains:
            path = nx.shortest_path(t, phi[u], phi[v])
            inner = path[1:-1]
            edges = {frozenset(p) for p in itertools.pairwise(path)}
            hidden = sum(1 for x in inner if t.degree(x) >= 3)
            if edges & used_edges or set(inner) & (interiors | set(image)) or hidden > max_hidden:
                ok = False
                break
            used_edges |= edges
            interiors |= set(inner)
            segs = [seg_of[frozenset(p)] for p in itertools.pairwise(path)]
            walk = [
                (s, s.design_from == a)
                for s, (a, _) in zip(segs, itertools.pairwise(path), strict=True)
            ]
            cost, _ = align_chain(
                walk, chain, truncated_end=False, scale=1.0, weights=CostWeights()
            )
            total += cost
        if ok:
            costs.append(total)
    return sorted(costs)


@settings(max_examples=150, deadline=None)
@given(n=st.integers(min_value=3, max_value=8), seed=st.integers(0, 2**32 - 1))
def test_partial_optimum_equals_brute_force(n: int, seed: int) -> None:
    rng = random.Random(seed)
    edges = random_tree_edges(n, rng)
    lengths = [rng.choice([0.1, 0.2, 0.35]) for _ in edges]
    topo = build_topology(design(edges, lengths))
    # Keep a connected part: grow from a random segment.
    segs = list(topo.segments)
    keep = {rng.choice(segs).id}
    target = rng.randint(1, len(segs))
    while len(keep) < target:
        nodes = {x for s in segs if s.id in keep for x in (s.parent, s.child)}
        frontier = [s for s in segs if s.id not in keep and (s.parent in nodes or s.child in nodes)]
        keep.add(rng.choice(frontier).id)
    obs = observe(topo, rng=rng, noise=0.15, keep=keep)
    expected = _brute_partial(topo, obs.graph, max_hidden=2)
    result = match(topo, obs.graph, k=3, partial=True, max_hidden=2)
    ours = [result.best.cost] + [a.cost for a in result.alternatives]
    assert ours == pytest.approx(expected[:4], abs=1e-9)
    assert result.solution_count == len(expected)
