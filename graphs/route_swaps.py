"""Candidate routes that swap between cables running together, and how to drop them.

Where two cables run side by side for a while and part again, [CVF-DLO]_ Algorithm 1 finds
the two real routes (``a → c`` and ``b → d``) and also the two that swap cables in the shared
stretch (``a → d`` and ``b → c``): the paths alone cannot tell them apart. [CVF-DLO]_ keeps every
candidate in branched images, and each swap costs panoptic quality as a false positive. A
harness trunk is different: there every combination can be real (each arm a bundle of several
cables), and a rule that keeps one route per end drops real routes.

Two things separate the cases here. Colour: a cable keeps its colour through the stretch, so
the real pair costs (C_R of Eq. 11) much less than the swapped pair, while in a bundle of mixed
colours neither pairing stands out. Width: a swap needs ends that carry one cable each, so an
end wider than ``single`` times the narrowest end (a bundle) never takes part. Nothing is
dropped that would leave a path on no kept route.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Hashable, Mapping, Sequence

from graphs.routes import Route

__all__ = ["drop_swapped_routes"]


def drop_swapped_routes(
    routes: Sequence[Route],
    costs: Sequence[float | None],
    single: Mapping[Hashable, bool],
    *,
    ratio: float = 0.6,
) -> list[int]:
    """Indices of the routes to keep, in order, once the swaps are dropped.

    Parameters
    ----------
    routes : sequence of Route
        The candidates of one image (:func:`graphs.routes.iter_routes`).
    costs : sequence of float or None
        C_R of each route; an uncosted route is kept and is no evidence against another.
    single : Mapping[end, bool]
        Whether each free end carries one cable (the caller judges it, e.g. by width). Only
        such ends take part in a swap.
    ratio : float, optional
        How decisive the colour must be: a pairing wins when it costs less than ``ratio``
        times the other (0 < ratio ≤ 1; 0.6 by default).

    Returns
    -------
    list of int

    Notes
    -----
    1. **Swapped pairs.** For two routes ``i = a → b`` and ``j = c → d`` with four distinct
       one-cable ends, let ``s, t`` be the cheapest candidates joining the same ends the other
       way (``a → d`` and ``c → b``, or ``a → c`` and ``b → d``). When ``C_i + C_j < ratio ·
       (C_s + C_t)`` every candidate between those end pairs is dropped. Pairs are taken from
       the most decisive; a pair is skipped when one of its routes is already dropped or one
       of its ends was already given another partner by an accepted pair.
    2. **Dominated routes.** Taken by increasing cost, a route between two one-cable ends is
       dropped when, at each of its ends, a kept route costs less than ``ratio`` times its
       own cost: each end's one cable is better explained elsewhere.
    3. **Cover.** Dropped routes come back, cheapest first, while one holds a path that no
       kept route holds.

    Examples
    --------
    Two cables ``a → c`` and ``b → d`` share path ``m``; the swaps cost far more:

    >>> r = lambda s, e: Route((s, "m0", "m1", e), (s, "m", e), (0, 1))
    >>> routes = [r("a", "c"), r("b", "d"), r("a", "d"), r("b", "c")]
    >>> drop_swapped_routes(routes, [10.0, 12.0, 70.0, 80.0], dict.fromkeys("abcd", True))
    [0, 1]
    """
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must lie in (0, 1], got {ratio!r}")
    if len(costs) != len(routes):
        raise ValueError(f"{len(routes)} routes but {len(costs)} costs")
    price = [math.inf if c is None else float(c) for c in costs]
    dropped = _swapped_pairs(routes, price, single, ratio)
    dropped |= _dominated(routes, price, single, ratio, dropped)
    kept = [i for i in range(len(routes)) if i not in dropped]
    covered = {p for i in kept for p in routes[i].paths}
    for i in sorted(dropped, key=lambda k: price[k]):
        if not set(routes[i].paths) <= covered:
            kept.append(i)
            covered |= set(routes[i].paths)
    return sorted(kept)


def _swapped_pairs(
    routes: Sequence[Route],
    price: list[float],
    single: Mapping[Hashable, bool],
    ratio: float,
) -> set[int]:
    between: dict[frozenset[Hashable], list[int]] = {}
    for i, r in enumerate(routes):
        if not r.closed:
            between.setdefault(frozenset((r.start, r.stop)), []).append(i)

    def cheapest(a: Hashable, b: Hashable) -> int | None:
        found = between.get(frozenset((a, b)))
        return None if not found else min(found, key=lambda k: price[k])

    candidates: list[tuple[float, int, int, int, int]] = []
    for i, j in itertools.combinations(range(len(routes)), 2):
        ri, rj = routes[i], routes[j]
        if ri.closed or rj.closed or math.isinf(price[i] + price[j]):
            continue
        a, b, c, d = ri.start, ri.stop, rj.start, rj.stop
        if len({a, b, c, d}) < 4 or not all(single.get(e, False) for e in (a, b, c, d)):
            continue
        for (p, q), (u, v) in (((a, d), (c, b)), ((a, c), (b, d))):
            s, t = cheapest(p, q), cheapest(u, v)
            if s is None or t is None or math.isinf(price[s] + price[t]):
                continue
            other = price[s] + price[t]
            if price[i] + price[j] < ratio * other:
                candidates.append(((price[i] + price[j]) / max(other, 1e-12), i, j, s, t))
    candidates.sort()
    dropped: set[int] = set()
    partner: dict[Hashable, Hashable] = {}
    for _, i, j, s, t in candidates:
        if i in dropped or j in dropped:
            continue
        ends = [(routes[k].start, routes[k].stop) for k in (i, j)]
        if any(partner.get(x, y) != y or partner.get(y, x) != x for x, y in ends):
            continue
        for x, y in ends:
            partner[x], partner[y] = y, x
        for k in (s, t):
            dropped.update(between[frozenset((routes[k].start, routes[k].stop))])
    return dropped


def _dominated(
    routes: Sequence[Route],
    price: list[float],
    single: Mapping[Hashable, bool],
    ratio: float,
    dropped: set[int],
) -> set[int]:
    kept: list[int] = []
    out: set[int] = set()
    for i in sorted((k for k in range(len(routes)) if k not in dropped), key=lambda k: price[k]):
        r = routes[i]
        ends = () if r.closed else (r.start, r.stop)
        bound = ratio * price[i]
        if (
            ends
            and not math.isinf(price[i])
            and all(single.get(e, False) for e in ends)
            and all(_cheaper_at(routes, price, kept, e, bound) for e in ends)
        ):
            out.add(i)
        else:
            kept.append(i)
    return out


def _cheaper_at(
    routes: Sequence[Route], price: list[float], kept: list[int], end: Hashable, bound: float
) -> bool:
    return any(end in (routes[k].start, routes[k].stop) and price[k] < bound for k in kept)
