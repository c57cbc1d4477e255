"""Dropping the candidate routes that swap between cables running together."""

from __future__ import annotations

import pytest

from graphs.route_swaps import drop_swapped_routes
from graphs.routes import Route

SINGLE = dict.fromkeys("abcde", True)


def _via(start: str, stop: str, *middle: str) -> Route:
    """A route ``start → middle… → stop`` over paths named by its ends."""
    paths = (start, *middle, stop)
    ends = tuple(e for p in paths for e in (f"{p}0", f"{p}1"))
    return Route((start, *ends[1:-1], stop), paths, tuple(range(len(paths) - 1)))


def _parallel() -> list[Route]:
    # a→c and b→d run together over path m; a→d and b→c swap cables there
    return [_via("a", "c", "m"), _via("b", "d", "m"), _via("a", "d", "m"), _via("b", "c", "m")]


def test_a_decisive_colour_drops_the_swaps() -> None:
    assert drop_swapped_routes(_parallel(), [10.0, 12.0, 70.0, 80.0], SINGLE) == [0, 1]


def test_comparable_costs_keep_every_candidate() -> None:
    # a bundle of mixed colours: no pairing stands out
    assert drop_swapped_routes(_parallel(), [40.0, 55.0, 50.0, 60.0], SINGLE) == [0, 1, 2, 3]


def test_an_end_carrying_several_cables_keeps_its_routes() -> None:
    bundle = {**SINGLE, "a": False}  # a is as wide as two cables
    kept = drop_swapped_routes(_parallel(), [10.0, 12.0, 70.0, 80.0], bundle)
    assert {2} <= set(kept)  # a → d stays: a's second cable may go there
    assert {0, 1} <= set(kept)


def test_a_path_only_a_swap_holds_brings_it_back() -> None:
    routes = _parallel()
    routes[3] = _via("b", "c", "m", "x")  # the only route over path x
    kept = drop_swapped_routes(routes, [10.0, 12.0, 70.0, 80.0], SINGLE)
    assert kept == [0, 1, 3]


def test_uncosted_routes_are_kept_and_prove_nothing() -> None:
    assert drop_swapped_routes(_parallel(), [None, 12.0, 70.0, 80.0], SINGLE) == [0, 1, 2, 3]


def test_an_end_given_a_partner_is_not_given_another() -> None:
    # l→r and g→h win first (g's partner is h); then t→g with l→r would make t→l a swap,
    # but it gives g a second partner: refused, so t→l (t's real route) stays
    routes = [
        _via("l", "r", "m"),
        _via("g", "h", "m"),
        _via("l", "h", "m"),
        _via("g", "r", "m"),
        _via("t", "l", "m"),
        _via("t", "g", "m"),
    ]
    single = dict.fromkeys("lrght", True)
    kept = drop_swapped_routes(routes, [8.0, 7.0, 90.0, 84.0, 77.0, 48.0], single)
    assert {0, 1, 4} <= set(kept)
    assert 2 not in kept and 3 not in kept


def test_closed_loops_are_kept() -> None:
    routes = [*_parallel(), Route((), ("o",), ())]
    assert drop_swapped_routes(routes, [10.0, 12.0, 70.0, 80.0, 0.0], SINGLE) == [0, 1, 4]


@pytest.mark.parametrize("ratio", [0.0, -1.0, 1.5])
def test_ratio_is_checked(ratio: float) -> None:
    with pytest.raises(ValueError, match="ratio"):
        drop_swapped_routes(_parallel(), [1.0] * 4, SINGLE, ratio=ratio)


def test_costs_must_match_routes() -> None:
    with pytest.raises(ValueError, match="costs"):
        drop_swapped_routes(_parallel(), [1.0], SINGLE)
