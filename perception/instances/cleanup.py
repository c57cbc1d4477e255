"""Loom's skeleton clean-up and crossing resolution (the ``method="loom"`` pipeline).

Two steps stand between §III-A's skeleton and the route search where the faithful method loses
most of its routes:

* :func:`simplify_skeleton` — thinning grows *spurs* (short stubs from a junction to a free end,
  towards bumps of the outline and at blunt cable tips, where the skeleton forks). The disc cut
  then leaves junctions of degree 1 or 2 that are no junctions at all, and the cable's true end
  is lost (it is "at an intersection", so no route starts there). Spurs shorter than a fraction
  of the cable width are dropped, then junctions of degree 2 are bridged (their two paths become
  one, or a closed loop) and junctions of degree 1 become free ends, until nothing changes.
* :func:`match_ends` — at each junction, a *global* choice of End Pairs: the minimum-cost set
  of disjoint pairs (exhaustive over all matchings; junctions have few ends), where a pair is
  allowed only if the turn between the two ends is at most ``max_turn`` and every end left
  unmatched costs ``unmatched_cost``. The paper's greedy rule takes the cheapest pair first,
  which at a shallow crossing can be a "V" turn that leaves the other two ends with a worse
  pair; a matching weighs both pairs together. Directions come from a window along the path
  that scales with the cable width (the paper's fixed 10 px sees only the part of the
  skeleton that bends into the junction on wide cables). Ends left over attach to their
  cheapest allowed partner where requested (a bifurcation's trunk pairs with each branch).

References
----------
.. [CVF-DLO] the seed paper ``000_960795ffa2cb823f``, §III-A, Eqs. 4–7, Fig. 3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.dlo.pairing import (
    EndFeature,
    EndPair,
    Pairing,
    connection_hue_cost,
    cost_matrix,
)
from perception.dlo.skeleton import Intersection, Path, PathEnd, Skeleton

__all__ = [
    "MAX_EXHAUSTIVE",
    "best_matching",
    "bridge_gaps",
    "end_directions",
    "fast_end_features",
    "line_between",
    "match_ends",
    "median_rows",
    "simplify_skeleton",
]

#: Junctions with more ends than this are paired greedily (the exhaustive matching grows as
#: the number of involutions: 9 496 for 10 ends).
MAX_EXHAUSTIVE: Final = 10


# ---------------------------------------------------------------------------------------------
# skeleton clean-up


def simplify_skeleton(skeleton: Skeleton, *, spur_length: float) -> Skeleton:
    """Drop spurs, bridge degree-2 junctions, free degree-1 ones (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton
        From :func:`perception.dlo.skeleton.skeletonize_mask`.
    spur_length : float
        Open paths of fewer pixels with one free end and one end at a junction of another
        path are dropped. ``0`` keeps them (only degree ≤ 2 junctions are resolved).

    Returns
    -------
    Skeleton
        The same masks and arrays, new paths and intersections (renumbered). A bridged path's
        pixels run through the old junction's disc on a straight line, so consecutive pixels
        stay 8-neighbours.
    """
    paths: list[list] = []  # [pixels, closed, inter_at_start, inter_at_end]
    for p in skeleton.paths:
        if p.closed:
            paths.append([p.pixels, True, None, None])
        else:
            paths.append([p.pixels, False, p.ends[0].intersection, p.ends[1].intersection])
    alive = [True] * len(paths)
    inters = list(skeleton.intersections)
    inter_alive = [True] * len(inters)

    def ends_at(k: int) -> list[tuple[int, int]]:
        return [
            (i, s)
            for i, rec in enumerate(paths)
            if alive[i] and not rec[1]
            for s in (0, 1)
            if rec[2 + s] == k
        ]

    changed = True
    while changed:
        changed = False
        if spur_length > 0:
            spurs = []
            for i, rec in enumerate(paths):
                if not alive[i] or rec[1] or len(rec[0]) >= spur_length:
                    continue
                a, b = rec[2], rec[3]
                if (a is None) != (b is None):
                    spurs.append((i, a if a is not None else b))
            spur_ids = {i for i, _ in spurs}
            for i, k in spurs:
                # keep a junction's spurs when it has nothing else (a blob of stubs)
                if any(j not in spur_ids for j, _ in ends_at(k)):
                    alive[i] = False
                    changed = True
        for k in range(len(inters)):
            if not inter_alive[k]:
                continue
            ends = ends_at(k)
            if len(ends) >= 3:
                continue
            inter_alive[k] = False
            changed = True
            if len(ends) == 1:
                i, s = ends[0]
                paths[i][2 + s] = None
            elif len(ends) == 2:
                (i, si), (j, sj) = ends
                if i == j:  # both ends of one path: a closed loop through the disc
                    px = paths[i][0]
                    paths[i] = [np.concatenate([px, line_between(px[-1], px[0])]), True, None, None]
                    continue
                a = paths[i][0] if si == 1 else paths[i][0][::-1]  # ends at the junction
                b = paths[j][0] if sj == 0 else paths[j][0][::-1]  # starts at the junction
                far_a = paths[i][3 - si]  # the other end of i
                far_b = paths[j][3 - sj]
                joined = np.concatenate([a, line_between(a[-1], b[0]), b])
                paths[i] = [joined, False, far_a, far_b]
                alive[j] = False
    return _rebuild(skeleton, paths, alive, inters, inter_alive)


def _rebuild(
    skeleton: Skeleton,
    paths: list[list],
    alive: list[bool],
    inters: list[Intersection],
    inter_alive: list[bool],
) -> Skeleton:
    renum: dict[int, int] = {}
    for k, ok in enumerate(inter_alive):
        if ok:
            renum[k] = len(renum)
    new_paths: list[Path] = []
    by_inter: list[list[PathEnd]] = [[] for _ in renum]
    for i, rec in enumerate(paths):
        if not alive[i]:
            continue
        index = len(new_paths)
        px = np.ascontiguousarray(rec[0], dtype=np.intp)
        px.setflags(write=False)
        if rec[1]:
            new_paths.append(Path(index, px, True, ()))
            continue
        ends = (
            PathEnd(index, 0, (int(px[0, 0]), int(px[0, 1])), renum.get(rec[2])),
            PathEnd(index, 1, (int(px[-1, 0]), int(px[-1, 1])), renum.get(rec[3])),
        )
        for e in ends:
            if e.intersection is not None:
                by_inter[e.intersection].append(e)
        new_paths.append(Path(index, px, False, ends))
    new_inters = tuple(
        Intersection(renum[k], x.center, x.radius, x.pixels, tuple(by_inter[renum[k]]))
        for k, x in enumerate(inters)
        if inter_alive[k]
    )
    return replace(skeleton, paths=tuple(new_paths), intersections=new_inters)


def line_between(a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """Pixels strictly between ``a`` and ``b`` on a straight 8-connected line."""
    n = int(max(abs(int(b[0]) - int(a[0])), abs(int(b[1]) - int(a[1]))))
    if n <= 1:
        return np.empty((0, 2), dtype=np.intp)
    t = np.arange(1, n) / n
    rows = np.rint(a[0] + t * (b[0] - a[0]))
    cols = np.rint(a[1] + t * (b[1] - a[1]))
    return np.stack([rows, cols], axis=1).astype(np.intp)


# ---------------------------------------------------------------------------------------------
# directions and matching


def end_directions(skeleton: Skeleton, length: int) -> dict[PathEnd, tuple[float, float]]:
    """Unit direction of every end, into its path, from the first ``length`` path pixels.

    The mean offset of those pixels from the end (the paper's sum of offsets, Fig. 2(b), over
    an arc length instead of a square window); ``(0, 0)`` for a one-pixel path.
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


# ---------------------------------------------------------------------------------------------
# gaps


def bridge_gaps(
    skeleton: Skeleton,
    directions: Mapping[PathEnd, tuple[float, float]],
    *,
    max_gap: float,
    max_turn: float,
    junction_gap: float = 0.0,
) -> Skeleton:
    """Join pairs of free ends that face each other across a gap of the mask.

    A mask from a network breaks a cable where it is thin, dim or occluded; each piece then
    becomes a route of its own. Two free ends of different paths, at most ``max_gap`` px
    apart, whose paths both continue along the chord between them (each within ``max_turn``
    degrees of it) are put at a new junction of two ends (no pixels, its disc the chord's
    midpoint and half-length), so that the pairing joins them like any other. Ends are taken
    cheapest first (the sum of the two angles' ``(1 − cos) / 2``), each at most once; ends on
    the image border are left alone (the cable leaves the image there). A free end left over
    that points (within ``max_turn``) at a junction whose disc is at most ``junction_gap`` px
    away joins that junction (the nearest): a cable whose mask breaks just before it passes
    under another.
    """
    h, w = skeleton.shape
    free = [
        e
        for e in skeleton.free_ends
        if 0 < e.pixel[0] < h - 1 and 0 < e.pixel[1] < w - 1 and directions[e] != (0.0, 0.0)
    ]
    if len(free) < 2:
        return skeleton
    loc = np.array([e.pixel for e in free], dtype=np.float64)
    vec = np.array([directions[e] for e in free], dtype=np.float64)
    chord = loc[None, :, :] - loc[:, None, :]  # i → j
    dist = np.linalg.norm(chord, axis=-1)
    unit = np.divide(chord, dist[..., None], out=np.zeros_like(chord), where=dist[..., None] > 0)
    cos_i = -np.einsum("ik,ijk->ij", vec, unit)  # i's path runs away from the gap
    cos_j = np.einsum("jk,ijk->ij", vec, unit)  # j's path continues beyond it
    limit = math.cos(math.radians(max_turn))
    path = np.array([e.path for e in free])
    ok = (dist <= max_gap) & (dist > 0) & (cos_i >= limit) & (cos_j >= limit)
    ok &= path[:, None] != path[None, :]
    cost = (1 - cos_i) / 2 + (1 - cos_j) / 2
    ii, jj = np.nonzero(np.triu(ok, 1))
    order = np.argsort(cost[ii, jj], kind="stable")
    used: set[int] = set()
    joins = []
    for k in order.tolist():
        i, j = int(ii[k]), int(jj[k])
        if i not in used and j not in used:
            used |= {i, j}
            joins.append((free[i], free[j]))
    moved: dict[PathEnd, PathEnd] = {}
    extra: dict[int, list[PathEnd]] = {}
    if junction_gap > 0 and skeleton.intersections:
        centres = np.array([x.center for x in skeleton.intersections], dtype=np.float64)
        radii = np.array([x.radius for x in skeleton.intersections])
        for i in range(len(free)):
            if i in used:
                continue
            to = centres - loc[i]
            d = np.linalg.norm(to, axis=1)
            cos = -(to @ vec[i]) / np.maximum(d, 1e-9)
            near = (d - radii <= junction_gap) & (cos >= limit)
            if near.any():
                j = int(np.flatnonzero(near)[np.argmin(d[near])])
                moved[free[i]] = replace(free[i], intersection=j)
                extra.setdefault(j, []).append(moved[free[i]])
    if not joins and not extra:
        return skeleton
    first = len(skeleton.intersections)
    new_inters = [
        x if x.index not in extra else replace(x, ends=x.ends + tuple(extra[x.index]))
        for x in skeleton.intersections
    ]
    for k, (a, b) in enumerate(joins):
        a2, b2 = replace(a, intersection=first + k), replace(b, intersection=first + k)
        moved[a], moved[b] = a2, b2
        centre = (round((a.pixel[0] + b.pixel[0]) / 2), round((a.pixel[1] + b.pixel[1]) / 2))
        radius = math.dist(a.pixel, b.pixel) / 2
        none = np.empty((0, 2), dtype=np.intp)
        none.setflags(write=False)
        new_inters.append(Intersection(first + k, centre, radius, none, (a2, b2)))
    paths = tuple(
        p
        if not any(e in moved for e in p.ends)
        else Path(p.index, p.pixels, p.closed, tuple(moved.get(e, e) for e in p.ends))
        for p in skeleton.paths
    )
    return replace(skeleton, paths=paths, intersections=tuple(new_inters))


# ---------------------------------------------------------------------------------------------
# features, all ends at once


def median_rows(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.median(a, axis=0)`` for a small (n ≥ 1, k) array, without its per-call overhead."""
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
    """:func:`perception.dlo.pairing.end_features` (median colour) with the given directions.

    The same colour samples (the leading run of the path within Chebyshev distance
    ``window`` of the end) and summary, but the image's colours are converted once for every
    skeleton pixel instead of once per end.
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
