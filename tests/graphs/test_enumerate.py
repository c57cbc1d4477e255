"""The solution space of Algorithms 1–2 of [Topo23]_: enumerate, find, count.

The reference design is the paper's harness as read in METHOD.md
(:func:`graphs.examples.paper_harness`): Table I lists its eight solutions.
"""

from __future__ import annotations

import itertools
import math
import random
import re
import time
from collections.abc import Sequence
from decimal import Decimal

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from networkx.algorithms.isomorphism import GraphMatcher

from graphs.enumerate import (
    Correspondence,
    count_solutions,
    find_solution,
    has_solution,
    iter_solutions,
)
from graphs.observed import ObservedEdge, ObservedGraph, build_observed
from graphs.topology import Topology, build_topology
from schemas.errors import InvalidGraph, SolutionSpaceTooLarge
from schemas.graph import ObservedGraphSpec
from tests.factories import PAPER_EDGES, design, paper_harness, path_edges, random_tree_edges

# --------------------------------------------------------------------------- #
# Helpers

#: (segment id, from, to) as a document writes it.
Written = tuple[str, str, str]


class Copy:
    """An observed graph isomorphic to a design, and the truth about it."""

    def __init__(self, edges: Sequence[Written], rng: random.Random) -> None:
        nodes = sorted({n for _, a, b in edges for n in (a, b)})
        labels = [f"o{k}" for k in range(len(nodes))]
        rng.shuffle(labels)
        self.node_map = dict(zip(nodes, labels, strict=True))
        seg_ids = [f"e{k}" for k in range(len(edges))]
        rng.shuffle(seg_ids)
        self.seg_map = {sid: seg_ids[i] for i, (sid, _, _) in enumerate(edges)}
        self.flipped = {sid: rng.random() < 0.5 for sid, _, _ in edges}
        segments = []
        for sid, a, b in edges:
            fa, fb = self.node_map[a], self.node_map[b]
            if self.flipped[sid]:
                fa, fb = fb, fa
            segments.append({"id": self.seg_map[sid], "from": fa, "to": fb, "length": 0.1})
        rng.shuffle(segments)
        node_docs = [{"id": n} for n in labels]
        rng.shuffle(node_docs)
        self.graph = build_observed(
            ObservedGraphSpec.model_validate({"nodes": node_docs, "segments": segments})
        )

    @property
    def truth(self) -> dict[str, tuple[str, bool]]:
        return {sid: (self.seg_map[sid], self.flipped[sid]) for sid in self.seg_map}


def observed(edges: Sequence[tuple[str, str]]) -> ObservedGraph:
    """An observed graph written exactly as ``edges`` (segment ids ``e0``, ``e1``, …)."""
    nodes = sorted({n for e in edges for n in e})
    return build_observed(
        ObservedGraphSpec.model_validate(
            {
                "nodes": [{"id": n} for n in nodes],
                "segments": [
                    {"id": f"e{i}", "from": a, "to": b, "length": 0.1}
                    for i, (a, b) in enumerate(edges)
                ],
            }
        )
    )


def written(edges: Sequence[tuple[str, str]]) -> list[Written]:
    return [(f"s{i}", a, b) for i, (a, b) in enumerate(edges)]


def star_edges(leaves: int) -> list[tuple[str, str]]:
    return [("hub", f"leaf{i:04d}") for i in range(leaves)]


def node_map(topology: Topology, graph: ObservedGraph, sol: Correspondence) -> dict[str, str]:
    """The design-node → observed-node map a correspondence implies (checked consistent)."""
    out: dict[str, str] = {}
    for sid, oid, rev in sol.pairs:
        seg = topology.segment(sid)
        edge = graph.edge(oid)
        start = seg.design_from
        end = seg.parent if start == seg.child else seg.child
        for d, o in ((start, edge.b if rev else edge.a), (end, edge.a if rev else edge.b)):
            assert out.setdefault(d, o) == o, f"{d} maps to {out[d]} and {o}"
    return out


def assert_valid(topology: Topology, graph: ObservedGraph, sol: Correspondence) -> None:
    """A bijection of segments, from a consistent node isomorphism, adjacency kept."""
    assert [sid for sid, _, _ in sol.pairs] == [s.id for s in topology.segments]
    assert sorted(oid for _, oid, _ in sol.pairs) == sorted(e.id for e in graph.segments)
    nodes = node_map(topology, graph, sol)
    assert sorted(nodes) == sorted(topology.nodes)
    assert sorted(nodes.values()) == sorted(graph.nodes)
    for seg in topology.segments:
        edge = graph.edge(sol.as_dict()[seg.id][0])
        assert {nodes[seg.parent], nodes[seg.child]} == {edge.a, edge.b}
    # Design segments sharing a node map to observed segments sharing a node.
    image = {sid: graph.edge(oid) for sid, oid, _ in sol.pairs}
    for s, t in itertools.combinations(topology.segments, 2):
        shares = bool({s.parent, s.child} & {t.parent, t.child})
        e, f = image[s.id], image[t.id]
        assert shares == bool({e.a, e.b} & {f.a, f.b})


def automorphisms(edges: Sequence[tuple[str, str]]) -> int:
    g = nx.Graph(list(edges))
    return sum(1 for _ in GraphMatcher(g, g).isomorphisms_iter())


# --------------------------------------------------------------------------- #
# The paper's harness (Table I)


def test_paper_harness_has_the_eight_solutions_of_table_I() -> None:
    topo = build_topology(paper_harness())
    copy = Copy(written(PAPER_EDGES), random.Random(7))
    assert 0 < sum(copy.flipped.values()) < 9  # some segments written in reverse
    sols = list(iter_solutions(topo, copy.graph))
    assert len(sols) == 8 == count_solutions(topo, copy.graph)
    assert len({s.pairs for s in sols}) == 8
    for sol in sols:
        assert_valid(topo, copy.graph, sol)
    # s1 (b2–b3) is the one segment topology alone determines.
    assert {sol.as_dict()["s1"][0] for sol in sols} == {copy.seg_map["s1"]}
    for sid in ("s0", "s2", "s3", "s4", "s5", "s6", "s7", "s8"):
        assert len({sol.as_dict()[sid][0] for sol in sols}) > 1
    assert copy.truth in [sol.as_dict() for sol in sols]
    assert has_solution(topo, copy.graph)
    assert find_solution(topo, copy.graph) == sols[0]


def test_paper_harness_solutions_are_its_node_isomorphisms() -> None:
    topo = build_topology(paper_harness())
    copy = Copy(written(PAPER_EDGES), random.Random(11))
    got = {
        tuple(sorted(node_map(topo, copy.graph, s).items()))
        for s in iter_solutions(topo, copy.graph)
    }
    g = nx.Graph(PAPER_EDGES)
    h = nx.Graph([(e.a, e.b) for e in copy.graph.segments])
    want = {tuple(sorted(m.items())) for m in GraphMatcher(g, h).isomorphisms_iter()}
    assert got == want and len(got) == 8


def test_reversed_follows_how_each_document_writes_the_segment() -> None:
    # The design writes s1 and s3 child → parent, so reversed_in_design is set.
    edges = [("n0", "n1"), ("n2", "n1"), ("n1", "n3"), ("n4", "n3"), ("n3", "n5")]
    topo = build_topology(design(edges, root="n0"))
    assert [topo.segment(s).reversed_in_design for s in ("s0", "s1", "s3")] == [
        False,
        True,
        True,
    ]
    for seed in range(5):
        copy = Copy(written(edges), random.Random(seed))
        sols = [s.as_dict() for s in iter_solutions(topo, copy.graph)]
        assert copy.truth in sols
    # Written identically: the identity has no reversed segment.
    same = observed(edges)
    ident = {f"s{i}": (f"e{i}", False) for i in range(len(edges))}
    assert ident in [s.as_dict() for s in iter_solutions(topo, same)]


def test_order_is_deterministic_and_find_is_the_first() -> None:
    topo = build_topology(paper_harness())
    copy = Copy(written(PAPER_EDGES), random.Random(3))
    first = list(iter_solutions(topo, copy.graph))
    assert first == list(iter_solutions(topo, copy.graph))
    assert find_solution(topo, copy.graph) == first[0]
    # Root choices come in the order of graph.segments.
    order = {e.id: k for k, e in enumerate(copy.graph.segments)}
    roots = [order[s.pairs[0][1]] for s in first]
    assert roots == sorted(roots)


# --------------------------------------------------------------------------- #
# Random trees against brute force


def tree(n: int, rng: random.Random) -> tuple[list[tuple[str, str]], str]:
    """A random recursive tree of ``n`` segments, some written backwards, and a leaf root."""
    edges = [(b, a) if rng.random() < 0.3 else (a, b) for a, b in random_tree_edges(n, rng)]
    g = nx.Graph(edges)
    return edges, rng.choice(sorted(v for v in g if g.degree(v) == 1))


seeds = st.integers(0, 2**32 - 1)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 12), seeds)
def test_count_equals_enumeration_equals_automorphisms(n: int, seed: int) -> None:
    rng = random.Random(seed)
    edges, root = tree(n, rng)
    topo = build_topology(design(edges, root=root))
    copy = Copy(written(edges), rng)
    sols = list(iter_solutions(topo, copy.graph))
    aut = automorphisms(edges)
    assert count_solutions(topo, copy.graph) == len(sols) == aut
    assert len({s.pairs for s in sols}) == len(sols)
    for sol in sols:
        assert_valid(topo, copy.graph, sol)
    assert copy.truth in [s.as_dict() for s in sols]


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 9), st.integers(0, 1), seeds)
def test_two_random_trees_match_iff_isomorphic(n: int, extra: int, seed: int) -> None:
    # Mostly the same size, so that isomorphic and merely similar pairs both occur.
    rng = random.Random(seed)
    one, root = tree(n, rng)
    two, _ = tree(n + extra, rng)
    topo = build_topology(design(one, root=root))
    graph = observed(two)
    g, h = nx.Graph(one), nx.Graph(two)
    want = sum(1 for _ in GraphMatcher(g, h).isomorphisms_iter())
    sols = list(iter_solutions(topo, graph))
    assert count_solutions(topo, graph) == len(sols) == want
    assert has_solution(topo, graph) == (want > 0)
    assert (find_solution(topo, graph) is None) == (want == 0)
    for sol in sols:
        assert_valid(topo, graph, sol)


# --------------------------------------------------------------------------- #
# No solution


def test_one_leaf_fewer_has_no_solution() -> None:
    topo = build_topology(paper_harness())
    graph = observed([e for e in PAPER_EDGES if e != ("n4", "n9")])
    assert count_solutions(topo, graph) == 0
    assert list(iter_solutions(topo, graph)) == []
    assert find_solution(topo, graph) is None
    assert not has_solution(topo, graph)


def test_same_degrees_but_another_shape_has_no_solution() -> None:
    # A spider: b2 joins b1, b3, b4, each carrying two leaves. Same size and
    # degree sequence as the paper's caterpillar, not isomorphic to it.
    spider = [("b2", "b1"), ("b2", "b3"), ("b2", "b4")] + [
        (b, f"{b}{x}") for b in ("b1", "b3", "b4") for x in "xy"
    ]
    topo = build_topology(paper_harness())
    graph = observed(spider)
    assert sorted(graph.degree(n) for n in graph.nodes) == sorted(
        topo.degree(n) for n in topo.nodes
    )
    assert count_solutions(topo, graph) == 0
    assert find_solution(topo, graph) is None
    assert list(iter_solutions(topo, graph)) == []


def test_degree_two_nodes_are_nodes() -> None:
    # No chain collapsing: a path through an inliner is two segments, not one.
    topo = build_topology(design([("a", "m"), ("m", "b")]))
    assert count_solutions(topo, observed([("x", "y")])) == 0
    assert count_solutions(topo, observed([("x", "z"), ("z", "y")])) == 2


def test_a_single_segment_matches_both_ways() -> None:
    topo = build_topology(design([("a", "b")], root="a"))
    sols = list(iter_solutions(topo, observed([("x", "y")])))
    assert [s.pairs for s in sols] == [(("s0", "e0", False),), (("s0", "e0", True),)]


# --------------------------------------------------------------------------- #
# Size of the space


def test_limit_refuses_before_yielding() -> None:
    topo = build_topology(design(star_edges(9)))
    graph = observed(star_edges(9))
    assert count_solutions(topo, graph) == 362880
    with pytest.raises(SolutionSpaceTooLarge, match="362880") as info:
        iter_solutions(topo, graph, limit=1000)
    assert "1000" in str(info.value)
    assert find_solution(topo, graph) is not None  # finding is not enumerating
    assert has_solution(topo, graph)


def test_limit_is_inclusive() -> None:
    topo = build_topology(design(star_edges(4)))
    graph = observed(star_edges(4))
    assert len(list(iter_solutions(topo, graph, limit=24))) == 24
    with pytest.raises(SolutionSpaceTooLarge, match="24"):
        iter_solutions(topo, graph, limit=23)


@pytest.mark.parametrize("limit", [-1, 1.5, "10", True])
def test_bad_limit(limit: object) -> None:
    topo = build_topology(design(star_edges(3)))
    with pytest.raises(ValueError, match="limit"):
        iter_solutions(topo, observed(star_edges(3)), limit=limit)  # type: ignore[arg-type]


def test_star_of_300_is_counted_exactly_and_enumerated_lazily() -> None:
    topo = build_topology(design(star_edges(300)))
    graph = observed(star_edges(300))
    t0 = time.perf_counter()
    assert count_solutions(topo, graph) == math.factorial(300)
    first = list(itertools.islice(iter_solutions(topo, graph, limit=math.factorial(300)), 50))
    assert time.perf_counter() - t0 < 5.0
    assert len({s.pairs for s in first}) == 50
    for sol in first[:3]:
        assert_valid(topo, graph, sol)


def test_count_beyond_str_digit_limit_is_reported_exactly() -> None:
    # 2000! has 5736 digits, more than int → str allows by default (4300).
    topo = build_topology(design(star_edges(2000)))
    graph = observed(star_edges(2000))
    count = count_solutions(topo, graph)
    assert count == math.factorial(2000)
    with pytest.raises(SolutionSpaceTooLarge) as info:
        iter_solutions(topo, graph)
    digits = max(re.findall(r"\d+", str(info.value)), key=len)
    assert digits == str(Decimal(count)) and len(digits) == 5736


def test_long_path_needs_no_deep_recursion() -> None:
    edges = path_edges(5000)
    topo = build_topology(design(edges))
    graph = observed(edges)
    sols = list(iter_solutions(topo, graph))
    assert count_solutions(topo, graph) == 2 == len(sols)
    ident = {f"s{i}": (f"e{i}", False) for i in range(5000)}
    flip = {f"s{i}": (f"e{4999 - i}", True) for i in range(5000)}
    assert [s.as_dict() for s in sols] == [ident, flip]


# --------------------------------------------------------------------------- #
# Inputs that cannot work


def test_hand_built_graph_with_a_cycle_is_refused() -> None:
    edges = [ObservedEdge("e0", "x", "y", 1.0), ObservedEdge("e1", "y", "z", 1.0)]
    edges.append(ObservedEdge("e2", "z", "x", 1.0))
    incident = {"x": ("e0", "e2"), "y": ("e0", "e1"), "z": ("e1", "e2")}
    graph = ObservedGraph("m", ("x", "y", "z"), tuple(edges), incident, {e.id: e for e in edges})
    topo = build_topology(design([("a", "b"), ("b", "c")]))
    with pytest.raises(InvalidGraph, match="tree"):
        count_solutions(topo, graph)


def test_wrong_input_kind_is_a_type_error() -> None:
    topo = build_topology(paper_harness())
    with pytest.raises(TypeError, match="ObservedGraph"):
        count_solutions(topo, paper_harness())  # type: ignore[arg-type]
