"""Junctions where branches part at a shallow angle: moved back to where the cables meet.

Two cables that leave a node at an angle θ overlap in the mask for about w̄ / (2 tan(θ/2)) past
it (w̄ their mean width): 9 mm for 4 mm wires at 24°. Thinning puts the branch point where they
part, so the trunk is measured that much too long and each branch that much too short; where a
third branch leaves the node in between, the node splits in two, joined by a short segment (a
6-way node seen as a 5-way and a 3-way, longer than a contraction takes). Each branch's straight
run just past the branch point, drawn back, meets the other's where the cables truly meet: on
the trunk, a few widths back. The node is slid back along the trunk to that point
(:meth:`perception.stereo.pathtree.PathTree.slide`); where that is (within a width) the trunk's
other end, a branch node, the two merge.

Only the mask's geometry is used; a real Y whose cables part at a wide angle is left as it is
(its overlap is under a width, :data:`MAX_ANGLE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.stereo.pathtree import PathTree

__all__ = ["MAX_ANGLE", "MIN_ANGLE", "part_shallow_junctions"]

#: Widest angle between two branches that is looked at: where their overlap past the node,
#: w̄ / (2 tan(θ/2)), falls below one mean width w̄ (θ = 2·atan(1/2), 53.1°), the branch
#: point's own placement does not resolve it. (It was 45°, an overlap of 1.2 widths: thick
#: branches parting at 46° — movo's 9 and 7 mm ones at Node_12 — were left 8–11 px off.)
MAX_ANGLE: Final = 2.0 * math.atan(0.5)
#: Narrowest: nearly parallel runs meet too far off for their lines to say where.
MIN_ANGLE: Final = math.radians(10.0)
#: The stretch of each branch its line is fitted to, in its own widths from the branch point
#: (the first width still bends from the overlap into the branch's own course).
FIT_FROM: Final = 1.0
FIT_TO: Final = 4.0
#: Farthest back the meeting point may lie along the trunk, in expected overlaps (plus a width).
REACH: Final = 2.0
#: Most the trunk may turn from straight opposite the middle of the two branches.
TRUNK_TURN: Final = math.radians(50.0)


@dataclass(frozen=True, slots=True)
class _Arm:
    """One segment seen from a branch node: its key, pixels outward, width, fitted line."""

    key: int
    out: NDArray[np.intp]
    arc: NDArray[np.float64]
    width: float
    centre: NDArray[np.float64] | None
    direction: NDArray[np.float64] | None


def part_shallow_junctions(work: PathTree, dist: NDArray[np.float32]) -> int:
    """Slide every branch node whose branches part at a shallow angle to where they meet.

    Parameters
    ----------
    work : PathTree
        Edited in place.
    dist : (H, W) ndarray of float32
        The mask's distance transform (the half width at each skeleton pixel).

    Returns
    -------
    int
        The moves made.
    """
    frozen: set[int] = set()  # a node that moved, or took another in: its arms now bend
    moves = 0
    for _ in range(len(work.nodes)):
        move = _next_move(work, dist, frozen)
        if move is None:
            break
        key, node, count, straight = move
        other = _other_end(work, key, node)
        work.slide(key, node, count)
        kept = node if node in work.nodes else other
        for arm in straight:  # its own course from where the cables meet, not the trunk's
            _straighten(work, arm, kept)
        frozen.add(kept)
        moves += 1
    return moves


def _next_move(
    work: PathTree, dist: NDArray[np.float32], frozen: set[int]
) -> tuple[int, int, int, tuple[_Arm, _Arm]] | None:
    """The first slide the geometry asks for: (trunk, node, pixels, the two arms), or None."""
    deg = work.degrees()
    # a node of degree 3: where more cables meet, the lines of two of them drawn back cross
    # some other one's path by chance
    for node in sorted(n for n, d in deg.items() if d == 3 and n not in frozen):
        arms = _arms(work, node, dist)
        best: tuple[tuple[float, int, int], tuple[_Arm, _Arm]] | None = None
        for i, p in enumerate(arms):
            for q in arms[i + 1 :]:
                found = _meeting(node, p, q, arms, work, deg)
                if found is not None and (best is None or found[0] < best[0][0]):
                    best = (found, (p, q))
        if best is not None:
            (_, trunk, count), pair = best
            return trunk, node, count, pair
    return None


def _meeting(
    node: int, p: _Arm, q: _Arm, arms: list[_Arm], work: PathTree, deg: dict[int, int]
) -> tuple[float, int, int] | None:
    """(angle, trunk key, pixels back) where ``p`` and ``q`` drawn back meet a third arm."""
    if p.direction is None or q.direction is None or p.centre is None or q.centre is None:
        return None
    cos = float(np.clip(p.direction @ q.direction, -1.0, 1.0))
    angle = math.acos(cos)
    if not MIN_ANGLE <= angle <= MAX_ANGLE:
        return None
    # p.centre + s · p.direction = q.centre + r · q.direction
    system = np.stack([p.direction, -q.direction], axis=1)
    s, r = np.linalg.solve(system, q.centre - p.centre)
    if s >= 0 or r >= 0:  # they meet ahead of the fitted runs, not behind them
        return None
    meet = p.centre + s * p.direction
    overlap = 0.25 * (p.width + q.width) / math.tan(angle / 2)
    back = -(p.direction + q.direction)
    back /= np.linalg.norm(back)
    best = None
    for t in arms:
        if t.key in (p.key, q.key):
            continue
        ahead = t.out[min(int(np.searchsorted(t.arc, FIT_TO * t.width)), len(t.out) - 1)]
        way = (ahead - t.out[0]).astype(np.float64)
        if np.linalg.norm(way) == 0 or way @ back < math.cos(TRUNK_TURN) * np.linalg.norm(way):
            continue  # not the trunk the two leave: it runs on opposite their middle
        reach = REACH * overlap + t.width
        near = t.arc <= reach
        if not near.any():
            continue
        gaps = np.hypot(*(t.out[near].astype(np.float64) - meet).T)
        m = int(np.argmin(gaps))
        if gaps[m] > 0.5 * t.width + 1.0 or t.arc[m] < 2.0:
            continue
        count = m
        far = _other_end(work, t.key, node)
        if t.arc[-1] - t.arc[m] < t.width:  # (within a width of) the trunk's other end
            if deg.get(far, 0) < 3:
                continue  # a leaf is no junction to merge with
            count = len(t.out) - 1
        if best is None or gaps[m] < best[0]:
            best = (float(gaps[m]), t.key, count)
    if best is None:
        return None
    return angle, best[1], best[2]


def _arms(work: PathTree, node: int, dist: NDArray[np.float32]) -> list[_Arm]:
    """The node's segments, each as an :class:`_Arm` (self-loops left out)."""
    arms = []
    for key, (a, b, path) in work.segs.items():
        if a == b or node not in (a, b):
            continue
        out = path if a == node else path[::-1]
        steps = np.hypot(*np.diff(out, axis=0).T.astype(np.float64))
        arc = np.r_[0.0, np.cumsum(steps)]
        width = max(2.0 * float(np.median(dist[out[:, 0], out[:, 1]])), 1.0)
        run = (arc >= FIT_FROM * width) & (arc <= FIT_TO * width)
        centre = direction = None
        if run.sum() >= 4 and arc[-1] >= (FIT_FROM + 1.0) * width:
            xy = out[run].astype(np.float64)
            centre = xy.mean(axis=0)
            _, _, vt = np.linalg.svd(xy - centre, full_matrices=False)
            direction = vt[0]
            if direction @ (xy[-1] - xy[0]) < 0:  # outward, away from the node
                direction = -direction
        arms.append(_Arm(key, out, arc, width, centre, direction))
    return arms


def _straighten(work: PathTree, arm: _Arm, node: int) -> None:
    """Run ``arm`` straight from ``node`` to the start of its fitted stretch."""
    a, _, path = work.segs[arm.key]
    out = path if a == node else path[::-1]
    start = np.asarray(work.nodes[node], dtype=np.float64)
    # its fitted stretch starts at the same pixel as before the slide (the arm's outward
    # pixels are the old ones after the trunk's)
    first = arm.out[int(np.argmax(arm.arc >= FIT_FROM * arm.width))]
    hits = np.flatnonzero((out == first).all(axis=1))
    if hits.size == 0:
        return
    keep = int(hits[0])
    steps = int(np.ceil(np.abs(out[keep] - start).max()))
    if steps < 1:
        return
    line = np.rint(start + np.linspace(0.0, 1.0, steps + 1)[:, None] * (out[keep] - start))
    line = line.astype(np.intp)
    keep_line = np.r_[True, (np.diff(line, axis=0) != 0).any(axis=1)]
    work.reroute_end(arm.key, node, line[keep_line], keep)


def _other_end(work: PathTree, key: int, node: int) -> int:
    a, b, _ = work.segs[key]
    return b if a == node else a
