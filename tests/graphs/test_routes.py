"""Route search (Algorithm 1), Eq. 11 and route selection of CVF-DLO (graphs/routes.py)."""

from __future__ import annotations

import math
import random

import pytest

from graphs.routes import (
    Connection,
    Route,
    RouteGraph,
    consistency_cost,
    count_routes,
    hsv_cost,
    iter_routes,
    route_consistency,
    select_routes,
)
from schemas.errors import InvalidGraph, LoomError, SolutionSpaceTooLarge

RED = (0.0, 1.0, 1.0)
BLUE = (4.0 * math.pi / 3.0, 1.0, 1.0)


def _undirected(route: Route) -> frozenset[tuple[object, ...]]:
    return frozenset({route.ends, route.ends[::-1]})


def _x_crossing(*, all_pairs: bool = False) -> RouteGraph:
    # Cable a: a1 -A1- x1 | x2 -A2- a2; cable b: b1 -B1- y1 | y2 -B2- b2; one intersection.
    pairs: list[tuple[str, str] | tuple[str, str, float]] = [("x1", "x2", 0.1), ("y1", "y2", 0.2)]
    if all_pairs:
        pairs += [("x1", "y1"), ("x1", "y2"), ("x2", "y1"), ("x2", "y2")]
    return RouteGraph(
        paths={"A1": ("a1", "x1"), "A2": ("x2", "a2"), "B1": ("b1", "y1"), "B2": ("y2", "b2")},
        connections=tuple(pairs),  # type: ignore[arg-type]
        free_ends=frozenset({"a1", "a2", "b1", "b2"}),
    )


def _table_i() -> RouteGraph:
    """Fig. 5(b): two cables crossing twice, ends numbered as in Table I."""
    return RouteGraph(
        paths={
            "P0": (0, 3),
            "P1": (1, 2),
            "P2": (4, 5),
            "P3": (6, 8),
            "P4": (7, 10),
            "P5": (11, 13),
            "P6": (12, 9),
            "P7": (14, 15),
        },
        connections=tuple(
            Connection(a, b)
            for a, b in [(3, 4), (2, 4), (5, 6), (5, 7), (8, 11), (10, 11), (13, 12), (13, 14)]
        ),
        free_ends=frozenset({0, 1, 9, 15}),
    )


TABLE_I: dict[tuple[object, ...], float] = {
    (0, 3, 4, 5, 6, 8, 11, 13, 12, 9): 44.814,
    (0, 3, 4, 5, 6, 8, 11, 13, 14, 15): 4.767,
    (0, 3, 4, 5, 7, 10, 11, 13, 12, 9): 44.831,
    (0, 3, 4, 5, 7, 10, 11, 13, 14, 15): 4.784,
    (1, 2, 4, 5, 6, 8, 11, 13, 12, 9): 13.169,
    (1, 2, 4, 5, 6, 8, 11, 13, 14, 15): 55.988,
    (1, 2, 4, 5, 7, 10, 11, 13, 12, 9): 13.075,
    (1, 2, 4, 5, 7, 10, 11, 13, 14, 15): 55.894,
}


def test_single_path_is_one_route() -> None:
    g = RouteGraph(paths={"P": ("u", "v")}, free_ends=frozenset({"u", "v"}))
    assert list(iter_routes(g)) == [Route(("u", "v"), ("P",), ())]
    assert count_routes(g) == 1


def test_x_crossing_gives_the_two_straight_routes() -> None:
    routes = list(iter_routes(_x_crossing()))
    assert {r.ends for r in routes} == {("a1", "x1", "x2", "a2"), ("b1", "y1", "y2", "b2")}
    assert [r.paths for r in routes] == [("A1", "A2"), ("B1", "B2")]
    assert [r.connections for r in routes] == [(0,), (1,)]


def test_y_branch_trunk_paired_with_each_branch() -> None:
    # Fig. 3: the leftover end of a bifurcation is paired again, with the trunk end t.
    g = RouteGraph(
        paths={"T": ("root", "t"), "B1": ("b1", "leaf1"), "B2": ("b2", "leaf2")},
        connections=(("t", "b1"), ("t", "b2")),  # type: ignore[arg-type]
        free_ends=frozenset({"root", "leaf1", "leaf2"}),
    )
    routes = list(iter_routes(g))
    assert [r.paths for r in routes] == [("T", "B1"), ("T", "B2")]  # they share the trunk
    assert all(r.start == "root" for r in routes)


def test_y_branch_unpaired_end() -> None:
    # The intersection's third end b2 is in no End Pair: Algorithm 1 finds no route through it.
    g = RouteGraph(
        paths={"T": ("root", "t"), "B1": ("b1", "leaf1"), "B2": ("b2", "leaf2")},
        connections=(("t", "b1"),),  # type: ignore[arg-type]
        free_ends=frozenset({"root", "leaf1", "leaf2"}),
    )
    assert [r.ends for r in iter_routes(g)] == [("root", "t", "b1", "leaf1")]
    as_free = [r.ends for r in iter_routes(g, unpaired="free")]
    assert as_free == [("root", "t", "b1", "leaf1"), ("b2", "leaf2")]
    with pytest.raises(InvalidGraph, match="'b2'") as err:
        list(iter_routes(g, unpaired="error"))
    assert err.value.field == "paths['B2']"


def test_path_may_repeat_connection_may_not() -> None:
    # Loop-back: a -P- b, b paired with c and with d, c -Q- d. The route goes out along P,
    # around Q and back along P: P twice, each connection once.
    g = RouteGraph(
        paths={"P": ("a", "b"), "Q": ("c", "d")},
        connections=(("b", "c"), ("b", "d")),  # type: ignore[arg-type]
        free_ends=frozenset({"a"}),
    )
    routes = list(iter_routes(g))
    assert len(routes) == 1  # a-b-c-d-b-a and its reverse a-b-d-c-b-a are one route
    (route,) = routes
    assert route.paths == ("P", "Q", "P")
    assert sorted(route.connections) == [0, 1]
    assert route.ends in {("a", "b", "c", "d", "b", "a"), ("a", "b", "d", "c", "b", "a")}


def test_closed_loop_is_a_route() -> None:
    g = RouteGraph(
        paths={"P": ("u", "v")}, free_ends=frozenset({"u", "v"}), closed_paths=("O", "O")
    )
    routes = list(iter_routes(g))
    assert routes[-1] == Route((), ("O",), ())
    assert routes[-1].closed and routes[-1].start is None
    assert len(routes) == 2


def test_table_i_routes_and_reversal_dedup() -> None:
    routes = list(iter_routes(_table_i()))
    assert {r.ends for r in routes} == set(TABLE_I)  # the paper's eight, in its orientation
    assert len({_undirected(r) for r in routes}) == len(routes) == 8
    for r in routes:
        assert len(r.paths) == 5 and len(r.connections) == 4


@pytest.mark.parametrize("seed", range(5))
def test_result_does_not_depend_on_input_order(seed: int) -> None:
    g = _table_i()
    rng = random.Random(seed)
    items = list(g.paths.items())
    rng.shuffle(items)
    flipped = {p: (b, a) if rng.random() < 0.5 else (a, b) for p, (a, b) in items}
    conns = list(g.connections)
    rng.shuffle(conns)
    h = RouteGraph(paths=flipped, connections=tuple(conns), free_ends=g.free_ends)
    got = {_undirected(r) for r in iter_routes(h)}
    assert got == {_undirected(r) for r in iter_routes(g)}
    assert count_routes(h) == 8


def test_selection_on_table_i() -> None:
    routes = list(iter_routes(_table_i()))
    costs = [TABLE_I[r.ends] for r in routes]
    for rule in ("per_endpoint", "exclusive"):
        chosen = select_routes(routes, costs, rule=rule)  # type: ignore[arg-type]
        assert {r.ends for r in chosen} == {
            (0, 3, 4, 5, 6, 8, 11, 13, 14, 15),
            (1, 2, 4, 5, 7, 10, 11, 13, 12, 9),
        }


def test_selection_picks_the_consistent_cover_by_colour() -> None:
    # All six pairs kept at the intersection: any two free ends may be joined.
    g = _x_crossing(all_pairs=True)
    routes = list(iter_routes(g))
    assert len(routes) == 6
    end_colours = {"a1": RED, "a2": RED, "b1": BLUE, "b2": BLUE}
    path_colours = {"A1": RED, "A2": RED, "B1": BLUE, "B2": BLUE}
    costs = [
        route_consistency(r, end_colours=end_colours, path_colours=path_colours).c_r for r in routes
    ]
    chosen = select_routes(routes, costs, rule="exclusive")
    assert {r.paths for r in chosen} == {("A1", "A2"), ("B1", "B2")}
    assert select_routes(routes, costs) == chosen


def test_per_endpoint_rule_may_be_inconsistent_exclusive_is_not() -> None:
    g = RouteGraph(
        paths={"P": ("p", "x"), "Q": ("y", "q"), "R": ("z", "r")},
        connections=(("x", "y"), ("x", "z"), ("y", "z")),  # type: ignore[arg-type]
        free_ends=frozenset({"p", "q", "r"}),
    )
    routes = list(iter_routes(g))
    by_ends: dict[frozenset[object], Route] = {frozenset({r.start, r.stop}): r for r in routes}
    cost: dict[frozenset[object], float] = {
        frozenset("pq"): 1.0,
        frozenset("qr"): 2.0,
        frozenset("pr"): 3.0,
    }
    costs = [cost[frozenset({r.start, r.stop})] for r in routes]
    # p and q take p-q; r's best is q-r although q is already on a route.
    assert set(select_routes(routes, costs)) == {by_ends[frozenset("pq")], by_ends[frozenset("qr")]}
    assert select_routes(routes, costs, rule="exclusive") == (by_ends[frozenset("pq")],)


def test_tie_prefers_the_longer_route() -> None:
    g = _x_crossing(all_pairs=True)
    routes = [r for r in iter_routes(g) if r.start == "a1"]
    lengths = {"A1": 1.0, "A2": 5.0, "B1": 1.0, "B2": 2.0}
    chosen = select_routes(routes, [1.0] * len(routes), rule="exclusive", lengths=lengths)
    assert [r.stop for r in chosen] == ["a2"]


def test_eq_11_and_hsv_cost() -> None:
    assert consistency_cost(0.5, 0.25) == pytest.approx(50.25)
    assert consistency_cost(0.5, 0.25, weight=1.0) == pytest.approx(0.75)
    assert hsv_cost(RED, RED) == 0.0
    assert hsv_cost((0.0, 0.0, 0.0), (0.0, 0.0, 1.0)) == pytest.approx(0.5)
    r = Route(("s", "x", "y", "t"), ("P", "Q", "P"), (0, 1))
    cost = route_consistency(
        r,
        end_colours={"s": RED, "t": BLUE},
        path_colours={"P": RED, "Q": BLUE},
        colour_cost=lambda a, b: 0.0 if a == b else 1.0,
    )
    # C_H,avg over the *other distinct* paths: Q only.
    assert (cost.c_h_ends, cost.c_h_avg, cost.c_r) == (1.0, 1.0, 101.0)
    assert (
        route_consistency(Route((), ("O",), ()), end_colours={}, path_colours={"O": RED}).c_r == 0
    )
    with pytest.raises(InvalidGraph, match="'t'"):
        route_consistency(r, end_colours={"s": RED}, path_colours={})


def _ladder(n: int) -> RouteGraph:
    # n intersections in a row, each a 4-way with every pair kept: routes explode.
    paths: dict[str, tuple[str, str]] = {"L0": ("s0", "l0a"), "L1": ("s1", "l0b")}
    conns: list[tuple[str, str]] = []
    free = {"s0", "s1"}
    for k in range(n):
        ins = [f"l{k}a", f"l{k}b"]
        outs = [f"r{k}a", f"r{k}b"]
        conns += [(i, o) for i in ins for o in outs]
        nxt = (f"l{k + 1}a", f"l{k + 1}b") if k + 1 < n else ("t0", "t1")
        paths[f"M{k}a"] = (outs[0], nxt[0])
        paths[f"M{k}b"] = (outs[1], nxt[1])
    free |= {"t0", "t1"}
    return RouteGraph(paths=paths, connections=tuple(conns), free_ends=frozenset(free))  # type: ignore[arg-type]


def test_limit_error() -> None:
    g = _ladder(6)
    n = count_routes(g)
    assert n > 64
    assert len(list(iter_routes(g, limit=n))) == n
    with pytest.raises(SolutionSpaceTooLarge, match=f"more than {n - 1} routes"):
        iter_routes(g, limit=n - 1)  # raised by the call, before anything is yielded
    with pytest.raises(SolutionSpaceTooLarge, match="more than 10 steps"):
        iter_routes(g, max_steps=10)
    with pytest.raises(ValueError, match="limit"):
        iter_routes(g, limit=-1)


@pytest.mark.parametrize(
    ("kwargs", "field", "word"),
    [
        ({"paths": {"P": ("u", "u")}}, "paths['P']", "both ends"),
        ({"paths": {"P": ("u", "v"), "Q": ("v", "w")}}, "paths['Q']", "'v'"),
        ({"paths": {"P": ("u", "v")}, "connections": (("u", "z"),)}, "connections[0]", "'z'"),
        ({"paths": {"P": ("u", "v")}, "connections": (("u", "u"),)}, "connections[0]", "itself"),
        (
            {"paths": {"P": ("u", "v")}, "connections": (("u", "v"), ("v", "u"))},
            "connections[1]",
            "repeats",
        ),
        (
            {"paths": {"P": ("u", "v")}, "connections": (("u", "v"),), "free_ends": {"u"}},
            "connections[0]",
            "free end 'u'",
        ),
        ({"paths": {"P": ("u", "v")}, "free_ends": {"w"}}, "free_ends", "'w'"),
        ({"paths": {"P": ("u", "v")}, "closed_paths": ("P",)}, "closed_paths", "'P'"),
        ({"paths": {"P": ("u", "v")}, "connections": ("uv",)}, "connections[0]", "cost"),
    ],
)
def test_invalid_graphs_name_the_element(kwargs: dict[str, object], field: str, word: str) -> None:
    with pytest.raises(InvalidGraph, match=word) as err:
        RouteGraph(**kwargs)  # type: ignore[arg-type]
    assert err.value.field == field
    assert isinstance(err.value, LoomError)
