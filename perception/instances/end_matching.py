"""End Pairs by minimum-cost matching (``method="loom"``): [CVF-DLO]_ §III-A, Eqs. 4–7, Fig. 3.

At each junction, :func:`match_ends` makes a *global* choice of End Pairs: the minimum-cost set
of disjoint pairs (exhaustive over all matchings, :func:`best_matching`; junctions have few
ends), where a pair is allowed only if the turn between the two ends is at most ``max_turn``
and every end left unmatched costs ``unmatched_cost``. The paper's greedy rule (Fig. 3) takes
the cheapest pair first, which at a shallow crossing can be a "V" turn that leaves the other two
ends with a worse pair; a matching weighs both pairs together. Directions come from a window
along the path that scales with the cable width (:func:`end_directions`; the paper's fixed
10 px sees only the part of the skeleton that bends into the junction on wide cables), and the
colours of every end are read in one pass (:func:`fast_end_features`). Ends left over attach to
their cheapest allowed partner where requested (a bifurcation's trunk pairs with each branch).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.dlo.features import EndFeature
from perception.dlo.pairing import EndPair, Pairing, connection_hue_cost, cost_matrix
from perception.dlo.skeleton import PathEnd, Skeleton

__all__ = [
    "MAX_EXHAUSTIVE",
    "best_matching",
    "end_directions",
    "fast_end_features",
    "match_ends",
    "median_rows",
]

#: Junctions with more ends than this are paired greedily (the exhaustive matching grows as
#: the number of involutions: 9 496 for 10 ends).
MAX_EXHAUSTIVE: Final = 10


def end_directions(skeleton: Skeleton, length: int) -> dict[PathEnd, tuple[float, float]]:
    """Unit direction of every end, into its path, from the first ``length`` path pixels.

    The mean offset of those pixels from the end (the paper's sum of offsets, Fig. 2(b), over
    an arc length instead of a square window); ``(0, 0)`` for a one-pixel path.

    Parameters
    ----------
    skeleton : Skeleton
    length : int
        Arc length of the window, px (at least 2 pixels are used).

    Returns
    -------
    dict of PathEnd to (float, float)
        ``(d_row, d_col)``.
    """
    out: dict[PathEnd, tuple[float, float]] = {}
    for path in skeleton.paths:
        for end in path.ends:
            px = path.pixels if end.side == 0 else path.pixels[::-1]
            run = px[: max(int(length), 2)]
            v = (run - run[0]).sum(axis=0).astype(np.float64)
            norm = math.hypot(v[0], v[1])
            out[end] = (v[0] / norm, v[1] / norm) if norm > 0 else (0.0, 0.0)
    return out


def best_matching(
    cost: NDArray[np.float64], allowed: NDArray[np.bool_], unmatched_cost: float
) -> list[tuple[int, int]]:
    """The set of disjoint allowed pairs of least total cost, each end left out costing extra.

    Exhaustive for up to :data:`MAX_EXHAUSTIVE` ends (ties: the first found, ends in order);
    beyond, the greedy rule (cheapest allowed pair first).

    Parameters
    ----------
    cost : (n, n) ndarray of float64
        The cost of each pair.
    allowed : (n, n) ndarray of bool
        The pairs that may be made (the upper triangle is read beyond ``MAX_EXHAUSTIVE``).
    unmatched_cost : float
        What each end left out costs.

    Returns
    -------
    list of (int, int)
        ``(i, j)`` with ``i < j``.
    """
    n = cost.shape[0]
    if n > MAX_EXHAUSTIVE:
        ii, jj = np.nonzero(np.triu(allowed, 1))
        order = np.argsort(cost[ii, jj], kind="stable")
        free = np.ones(n, dtype=bool)
        pairs = []
        for k in order.tolist():
            i, j = int(ii[k]), int(jj[k])
            if free[i] and free[j]:
                pairs.append((i, j))
                free[i] = free[j] = False
        return pairs
    best: list = [math.inf, []]
    cur: list[tuple[int, int]] = []

    def search(free: tuple[int, ...], total: float) -> None:
        if total >= best[0]:
            return
        if not free:
            best[0], best[1] = total, list(cur)
            return
        i, rest = free[0], free[1:]
        for k, j in enumerate(rest):
            if allowed[i, j]:
                cur.append((i, j))
                search(rest[:k] + rest[k + 1 :], total + float(cost[i, j]))
                cur.pop()
        search(rest, total + unmatched_cost)

    search(tuple(range(n)), 0.0)
    return best[1]


def match_ends(
    skeleton: Skeleton,
    features: Mapping[PathEnd, EndFeature],
    image: NDArray[np.uint8],
    *,
    max_turn: float,
    unmatched_cost: float,
    hue_weight: float,
    attach: bool,
) -> tuple[Pairing, ...]:
    """End Pairs of every junction by minimum-cost matching (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton
    features : mapping of PathEnd to EndFeature
        With the directions to use (e.g. :func:`end_directions` put in with
        :func:`dataclasses.replace`).
    image : (H, W, 3) ndarray of uint8
        For ``C_H,conn`` (Eq. 8) of each pair.
    max_turn : float
        Largest turn, in degrees, between one end's path and the other's that a pair may make
        (0 = straight on).
    unmatched_cost : float
        What leaving one end out of every pair costs, against ``C_D + C_C + hue_weight·C_H``
        of a pair.
    hue_weight : float
        Weight of the colour term ``C_H`` (Eq. 4).
    attach : bool
        Pair each end left over with its cheapest allowed partner as well (that partner is
        then in two pairs: a bifurcation's trunk).

    Returns
    -------
    tuple of Pairing
        As :func:`perception.dlo.pairing.pair_ends`; ``costs`` holds the combined cost.
    """
    limit = (1.0 - math.cos(math.radians(max_turn))) / 2.0  # C_D of that turn
    out = []
    for inter in skeleton.intersections:
        feats = [features[e] for e in inter.ends]
        terms = cost_matrix(feats)
        total = terms[1] + terms[2] + hue_weight * terms[0]
        allowed = terms[1] <= limit + 1e-12
        np.fill_diagonal(allowed, False)
        chosen = best_matching(total, allowed, unmatched_cost)
        used = {i for pair in chosen for i in pair}
        alone = [k for k in range(len(feats)) if k not in used]
        if attach:
            still = []
            for k in alone:
                cand = [(float(total[k, j]), j) for j in range(len(feats)) if allowed[k, j]]
                if cand:
                    j = min(cand)[1]
                    chosen.append((min(k, j), max(k, j)))
                else:
                    still.append(k)
            alone = still
        pairs = tuple(
            EndPair(
                inter.ends[i],
                inter.ends[j],
                float(total[i, j]),
                float(terms[0, i, j]),
                float(terms[1, i, j]),
                float(terms[2, i, j]),
                connection_hue_cost(feats[i], feats[j], image),
            )
            for i, j in sorted(set(chosen), key=lambda p: (total[p], p))
        )
        total.setflags(write=False)
        out.append(
            Pairing(inter.index, inter.ends, pairs, tuple(inter.ends[k] for k in alone), total)
        )
    return tuple(out)


def median_rows(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.median(a, axis=0)`` for a small (n ≥ 1, k) array, without its per-call overhead.

    Parameters
    ----------
    a : (n, k) ndarray of float64
        ``n ≥ 1``.

    Returns
    -------
    (k,) ndarray of float64
    """
    s = np.sort(a, axis=0)
    n = s.shape[0]
    if n % 2:
        return s[n // 2]
    return (s[n // 2 - 1] + s[n // 2]) / 2.0


def fast_end_features(
    skeleton: Skeleton,
    image: NDArray[np.uint8],
    directions: Mapping[PathEnd, tuple[float, float]],
    *,
    window: int,
) -> dict[PathEnd, EndFeature]:
    """:func:`perception.dlo.features.end_features` (median colour) with the given directions.

    The same colour samples (the leading run of the path within Chebyshev distance
    ``window`` of the end) and summary, but the image's colours are converted once for every
    skeleton pixel instead of once per end.

    Parameters
    ----------
    skeleton : Skeleton
    image : (H, W, 3) ndarray of uint8
        The source image, BGR.
    directions : mapping of PathEnd to (float, float)
        The direction of every end of an open path (:func:`end_directions`).
    window : int
        Half-size of the colour window, px (Chebyshev).

    Returns
    -------
    dict of PathEnd to EndFeature
        Every end of every open path.
    """
    paths = [p for p in skeleton.paths if not p.closed]
    if not paths:
        return {}
    # Strategy: path pixels are distinct 8-neighbours, so the first one outside the window
    # comes within (2·window + 1)² steps; only those leading runs are looked at, and their
    # colours are converted in one call.
    cap = (2 * window + 1) ** 2 + 1
    runs: list[tuple[PathEnd, NDArray[np.intp]]] = []
    for p in paths:
        for end in p.ends:
            px = p.pixels[:cap] if end.side == 0 else p.pixels[: -cap - 1 : -1]
            outside = np.abs(px - px[0]).max(axis=1) > window
            run = int(np.argmax(outside)) if outside.any() else len(px)
            runs.append((end, px[:run]))
    pixels = np.concatenate([px for _, px in runs])
    bgr = np.ascontiguousarray(image[pixels[:, 0], pixels[:, 1]].reshape(-1, 1, 3))
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(np.float64)
    h = hsv[:, 0] * (np.pi / 90.0)
    s, v = hsv[:, 1] / 255.0, hsv[:, 2] / 255.0
    points = np.stack([v, s * np.cos(h), s * np.sin(h)], axis=1)
    out: dict[PathEnd, EndFeature] = {}
    start = 0
    for end, px in runs:
        colour = median_rows(points[start : start + len(px)])
        start += len(px)
        hue = float(np.arctan2(colour[2], colour[1]) % (2 * np.pi))
        sat = float(np.hypot(colour[1], colour[2]))
        out[end] = EndFeature(
            end,
            (int(px[0, 0]), int(px[0, 1])),
            directions[end],
            (hue, sat, float(colour[0])),
            (float(colour[0]), float(colour[1]), float(colour[2])),
        )
    return out
