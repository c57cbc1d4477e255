"""End Pairs carried onto the merged path3Ds: where a view's path end lands in the scene.

[CVF-DLO]_ §III-B ends with "the connections in *End Pairs* are extended to apply across merged
path3Ds"; this module is how. Each view's path ends ride on the path3Ds as
:class:`~perception.scene.path3d.CarriedEnd` (with their arc length ``s``), through projection
and merging; here they become ends of the scene's path3Ds.

A view's path end lands on a merged path3D at an arc length ``s``. Near either end of the
path3D (within ``end_tol``) it becomes that end (:func:`place_ends`); elsewhere it is inside
the stretch — a path end at the image border, or at a crossing that another view saw through —
and is dropped, unless it is in an End Pair: then it is a junction that another view saw
*across* (that view's path ran on from the trunk into one branch), and the path3D is split
there, the two pieces joined by a connection, so that the pair can still be made
(:func:`split_at_junctions`). Ends in no End Pair after this are the scene's free ends, where
routes start and stop.

Which pairs a view contributes is :func:`scene_pairs`: the pairs of Fig. 3 (by the cost C_P of
Eq. 7), plus a way out of the U-turns that the greedy pairing of §III-A leaves at junctions with
more than three ends.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.dlo.pairing import Pairing
from perception.scene.path3d import CarriedEnd, EndKey, Path3D, fit_bspline
from perception.scene.projection import MIN_POINTS

__all__ = ["PAIR_CEILING", "place_ends", "scene_pairs", "split_at_junctions"]

#: End Pairs dearer than this C_P (Eq. 7) get a cheaper way out (see :func:`scene_pairs`).
PAIR_CEILING: Final = 1.0


def scene_pairs(pairing: Pairing, *, ceiling: float = PAIR_CEILING) -> list[tuple[int, int, float]]:
    """End Pairs of one intersection for the scene: Fig. 3's pairs, plus a way out of U-turns.

    The rule of [CVF-DLO]_ §III-A pairs the cheapest two ends, removes them and repeats, so at
    a junction where a trunk splits into three branches (four ends) the two branches left
    after the trunk's best pair are paired with each other — a U-turn no cable makes
    (C_D ≈ 1, Eq. 5) — and neither can reach the trunk. Every pair of :attr:`Pairing.pairs`
    is kept; where one costs more than ``ceiling``, each of its two ends is also paired with
    its cheapest partner, if that is cheaper.

    Parameters
    ----------
    pairing : Pairing
        One intersection's ends, their pair costs and End Pairs
        (:func:`~perception.dlo.pairing.pair_ends`).
    ceiling : float
        Pairs dearer than this C_P (Eq. 7) get the way out.

    Returns
    -------
    list of (int, int, float)
        ``(i, j, C_P)`` with ``i < j`` indices into :attr:`Pairing.ends`.
    """
    index = {e: k for k, e in enumerate(pairing.ends)}
    costs = np.asarray(pairing.costs, dtype=np.float64)
    out: dict[tuple[int, int], float] = {}
    for pair in pairing.pairs:
        i, j = sorted((index[pair.end_a], index[pair.end_b]))
        out[(i, j)] = float(pair.cost)
        if pair.cost <= ceiling:
            continue
        for k in (i, j):
            row = np.where(np.isfinite(costs[k]), costs[k], np.inf)
            m = int(np.argmin(row))
            if row[m] < pair.cost:
                out.setdefault((min(k, m), max(k, m)), float(row[m]))
    return [(i, j, c) for (i, j), c in out.items()]


def split_at_junctions(
    paths: Sequence[Path3D], paired: set[EndKey], *, end_tol: float, step: float
) -> tuple[list[Path3D], list[tuple[str, str]]]:
    """Split path3Ds where a paired view end lies inside them (a junction seen across).

    Parameters
    ----------
    paths : sequence of Path3D
        The merged path3Ds (:func:`~perception.scene.merge.merge_path3ds`).
    paired : set of EndKey
        The view path ends that are in an End Pair.
    end_tol : float
        Ends within this arc length (m) of a path3D's end are at that end, not inside;
        cuts closer together than this are one.
    step : float
        Sampling step of the pieces' refitted curves (m).

    Returns
    -------
    paths : list of Path3D
        The path3Ds, each split one replaced by its pieces ``{id}.{k}`` (a split that
        would leave a piece of fewer than :data:`~perception.scene.projection.MIN_POINTS`
        points is not made).
    joins : list of (str, str)
        The ends ``({id}.{k}:1, {id}.{k+1}:0)`` that each split joins again.
    """
    out: list[Path3D] = []
    joins: list[tuple[str, str]] = []
    for p in paths:
        lo, hi = float(p.s[0]), float(p.s[-1])
        cuts = sorted(
            c.s for c in p.carried if c.key in paired and lo + end_tol < c.s < hi - end_tol
        )
        merged_cuts: list[float] = []
        for c in cuts:
            if not merged_cuts or c - merged_cuts[-1] > end_tol:
                merged_cuts.append(c)
        if not merged_cuts:
            out.append(p)
            continue
        bounds = [lo, *merged_cuts, hi]
        owner = [_piece_of(c, bounds, end_tol) for c in p.carried]
        pieces: list[Path3D] = []
        for k in range(len(bounds) - 1):
            a, b = bounds[k], bounds[k + 1]
            sel = (p.s >= a) & (p.s <= b)
            if sel.sum() < MIN_POINTS:
                pieces = []
                break
            carried = tuple(c for c, o in zip(p.carried, owner, strict=True) if o == k)
            ref = _sub_polyline(p.reference, a, b)
            curve = fit_bspline(p.points[sel], parameter=p.s[sel], step=step)
            fine, anchor = p.subset(sel)
            pieces.append(
                Path3D(
                    f"{p.id}.{k}",
                    p.views,
                    p.points[sel],
                    p.s[sel],
                    ref,
                    curve,
                    carried,
                    p.members,
                    fine,
                    anchor,
                )
            )
        if not pieces:
            out.append(p)
            continue
        out.extend(pieces)
        joins += [(f"{pieces[k].id}:1", f"{pieces[k + 1].id}:0") for k in range(len(pieces) - 1)]
    return out, joins


def place_ends(
    paths: Sequence[Path3D], *, end_tol: float
) -> tuple[dict[EndKey, str], dict[str, tuple[str, ...]]]:
    """Which path3D end each carried view end became (ends inside a stretch are dropped).

    Parameters
    ----------
    paths : sequence of Path3D
        The scene's path3Ds, after :func:`split_at_junctions`.
    end_tol : float
        How close (m of arc length) to a path3D's end a carried end must lie to become it.

    Returns
    -------
    where : dict of EndKey → str
        The path3D end ``{id}:{side}`` of each placed view end.
    views : dict of str → tuple of str
        The views whose path ends were placed at each path3D end, in order of first placing.
    """
    where: dict[EndKey, str] = {}
    views: dict[str, list[str]] = {}
    for p in paths:
        lo, hi = float(p.s[0]), float(p.s[-1])
        for c in p.carried:
            side = _side(c, lo, hi, end_tol)
            if side is None:
                continue
            end = f"{p.id}:{side}"
            where[c.key] = end
            views.setdefault(end, []).append(c.key[0])
    return where, {e: tuple(dict.fromkeys(v)) for e, v in views.items()}


def _piece_of(c: CarriedEnd, bounds: Sequence[float], end_tol: float) -> int:
    """Which piece of a split path3D a carried end goes to: at a cut, the side its path
    lies on; elsewhere the piece it lies in."""
    for j in range(1, len(bounds) - 1):
        if abs(c.s - bounds[j]) <= end_tol:
            return j if c.inward > 0 else j - 1
    inner = int(np.searchsorted(np.asarray(bounds[1:-1]), c.s, side="right"))
    return min(inner, len(bounds) - 2)


def _side(c: CarriedEnd, lo: float, hi: float, end_tol: float) -> int | None:
    """The end of a path3D spanning ``[lo, hi]`` that a carried end becomes: an end it lies
    near with its path running inward (or on a path3D under ``2 · end_tol`` long), else any
    end it lies near; ``None`` inside the stretch."""
    if c.s - lo <= end_tol and (c.inward > 0 or hi - lo <= 2 * end_tol):
        return 0
    if hi - c.s <= end_tol and (c.inward < 0 or hi - lo <= 2 * end_tol):
        return 1
    if c.s - lo <= end_tol:
        return 0
    if hi - c.s <= end_tol:
        return 1
    return None


def _sub_polyline(ref: NDArray[np.float64], a: float, b: float) -> NDArray[np.float64]:
    """The part of a polyline between arc lengths ``a`` and ``b``, ends interpolated."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))]
    inner = ref[(s > a) & (s < b)]
    pa = np.array([np.interp(a, s, ref[:, k]) for k in range(3)])
    pb = np.array([np.interp(b, s, ref[:, k]) for k in range(3)])
    return np.vstack([pa, inner, pb])
