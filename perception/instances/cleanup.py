"""Loom's skeleton clean-up: spurs, false junctions and gaps of the mask (``method="loom"``).

Between the skeleton of [CVF-DLO]_ §III-A and the End Pairs, the faithful method loses most of
its routes to two artefacts of the mask and its thinning:

* :func:`simplify_skeleton` — thinning grows *spurs* (short stubs from a junction to a free end,
  towards bumps of the outline and at blunt cable tips, where the skeleton forks). The disc cut
  then leaves junctions of degree 1 or 2 that are no junctions at all, and the cable's true end
  is lost (it is "at an intersection", so no route starts there). Spurs shorter than a fraction
  of the cable width are dropped, then junctions of degree 2 are bridged (their two paths become
  one, or a closed loop) and junctions of degree 1 become free ends, until nothing changes.
* :func:`bridge_gaps` — a mask from a network breaks a cable where it is thin, dim or occluded,
  and each piece would become a route of its own. Free ends that face each other across a short
  gap are put at a new junction of two ends, and a free end that faces a junction just beyond
  it joins that junction, so that the pairing
  (:func:`~perception.instances.end_matching.match_ends`) joins them like any other.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from perception.dlo.skeleton import Intersection, Path, PathEnd, Skeleton

__all__ = ["bridge_gaps", "line_between", "rebuild_skeleton", "simplify_skeleton"]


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
    return rebuild_skeleton(skeleton, paths, alive, inters, inter_alive)


def rebuild_skeleton(
    skeleton: Skeleton,
    paths: list[list],
    alive: list[bool],
    inters: list[Intersection],
    inter_alive: list[bool],
) -> Skeleton:
    """A skeleton with new paths and junctions, renumbered, its masks and arrays kept.

    Parameters
    ----------
    skeleton : Skeleton
        Where the masks and arrays come from.
    paths : list of [pixels, closed, junction at start, junction at end]
        Each path's record; junctions are indices into ``inters`` (``None``: a free end).
    alive : list of bool
        Which records are kept.
    inters : list of Intersection
        Their centres, radii and pixels are kept; their ends are made from the records.
    inter_alive : list of bool
        Which junctions are kept; a record must not name one that is not.

    Returns
    -------
    Skeleton
        Paths and junctions numbered in order of the kept records and junctions.
    """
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
    """Pixels strictly between ``a`` and ``b`` on a straight 8-connected line.

    Parameters
    ----------
    a, b : (2,) ndarray of intp
        ``(row, col)`` of the two ends.

    Returns
    -------
    (N, 2) ndarray of intp
        From ``a`` towards ``b``, neither included; empty for neighbours.
    """
    n = int(max(abs(int(b[0]) - int(a[0])), abs(int(b[1]) - int(a[1]))))
    if n <= 1:
        return np.empty((0, 2), dtype=np.intp)
    t = np.arange(1, n) / n
    rows = np.rint(a[0] + t * (b[0] - a[0]))
    cols = np.rint(a[1] + t * (b[1] - a[1]))
    return np.stack([rows, cols], axis=1).astype(np.intp)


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

    Parameters
    ----------
    skeleton : Skeleton
    directions : mapping of PathEnd to (float, float)
        Unit direction of every end into its path
        (:func:`~perception.instances.end_matching.end_directions`).
    max_gap : float
        Longest gap joined, px (0: none).
    max_turn : float
        Degrees each path may turn from the chord.
    junction_gap : float, optional
        Farthest a free end may be from a junction's disc to join it, px (0: never).

    Returns
    -------
    Skeleton
        ``skeleton`` itself where nothing is joined; else new intersections after the old ones
        and the moved ends renumbered onto them (pixels unchanged).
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
