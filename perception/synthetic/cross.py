"""Crossings: a fitted layout with leaf branches swung across other cables, as on a real table.

The layout of :mod:`perception.synthetic.grow` never lets a cable touch another; a harness put
on a table does, and each X it makes is a loop in the mask's skeleton. ``crossings`` (0–3)
such places are made after the layout fits: a leaf segment is turned rigidly about its inner
node until it lies across other cables (one, or as many as crossings are still wanted), each
once, at a clean angle (≥ 40°), away from every junction (the climb starts ≥ G/2 from the
leaf's node, the crossing is ≥ 4 cm from the lower cable's ends, 8 cm from other crossings)
and clear of every cable it does not cross by the usual clearance. The leaf is tried as laid
out, mirrored, and pulled straight; turned, it keeps the branch angle at its node and stays in
the frame. Where it crosses, it lies on the lower cable: its
centreline is raised by the lower one's diameter over a short plateau and eased down to the
table over ``max(3 cm, 8 lower radii)`` each side (a raised cosine). The cable does not
stretch: its tip is pulled back by what the climb adds, so its 3D length stays the built one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import Design, SynthKnobs
from perception.synthetic.grow import Crossing, Layout
from perception.synthetic.scene import Scene

__all__ = ["add_crossings"]

#: Smallest angle between the two cables where they cross.
_MIN_CROSS_ANGLE: Final = math.radians(40.0)
#: Closest a crossing may come to an end of the lower cable (a junction or its leaf end).
_FROM_LOWER_ENDS_M: Final = 0.04
#: Cable the leaf keeps on the table past the crossing's ramp, before its tip.
_TAIL_M: Final = 0.015
#: Closest two crossings may be to each other.
_APART_M: Final = 0.08
#: Turns tried per leaf, each with every shape.
_TURNS: Final = 48
#: The leaf's shapes tried: as laid out, mirrored, pulled straight.
_SHAPES: Final = ("as laid", "mirrored", "straight")


def add_crossings(scene: Scene, knobs: SynthKnobs, rng: np.random.Generator) -> Scene | None:
    """``knobs.crossings`` leaves of a fitted scene turned across other cables (module notes).

    Parameters
    ----------
    scene : Scene
        A fitted layout, every cable on the table.
    knobs : SynthKnobs
        ``crossings`` and the frame margin.
    rng : numpy.random.Generator
        Draws the order the leaves are tried in and each leaf's first turn.

    Returns
    -------
    Scene or None
        With ``layout.crossings`` and ``layout.lifts`` set; None when this layout has no room
        for that many crossings (the caller lays out another).
    """
    layout = scene.layout
    while len(layout.crossings) < knobs.crossings:
        crossed = _one_crossing(scene, layout, knobs, rng)
        if crossed is None:
            return None
        layout = crossed
    for _ in range(knobs.tees):
        teed = _one_tee(scene, layout, knobs, rng)
        if teed is None:
            return None
        layout = teed
    return replace(scene, layout=layout)


def _one_tee(
    scene: Scene, layout: Layout, knobs: SynthKnobs, rng: np.random.Generator
) -> Layout | None:
    """The layout with one more leaf turned so that its tip lies on another cable (a T).

    The tip lands within a third of the lower cable's radius of its centreline, at ≥ 40° to it
    and ≥ 4 cm from its ends; the leaf's last ``max(3 cm, 8 lower radii)`` climb onto it (a
    raised cosine up to its diameter, held over the last lower radius), and no other part of
    the leaf comes within the clearance of any cable.
    """
    d = scene.design
    involved, leaves = _free_leaves(d, layout)
    turns = rng.uniform(0, 2 * math.pi) + np.arange(4 * _TURNS * 15) * (
        2 * math.pi / (4 * _TURNS * 15)
    )
    tips = np.stack([np.cos(turns), np.sin(turns)], axis=1)  # unit, turned
    for k in rng.permutation(leaves).tolist():
        for shape in _SHAPES:
            leaf = _turned_path(scene, layout, int(k), shape)
            end = leaf.rel[-1]
            # the tip of the leaf turned by each angle
            at = leaf.origin + tips @ np.array([[end[0], end[1]], [-end[1], end[0]]])
            for j in range(len(layout.paths)):
                if j == k or j in involved:
                    continue
                teed = _tee_onto(scene, layout, int(k), leaf, j, turns, at, knobs)
                if teed is not None:
                    return teed
    return None


def _free_leaves(d: Design, layout: Layout) -> tuple[set[int], list[int]]:
    """The segments in a crossing already, and the leaf segments that are in none."""
    involved = {c.upper for c in layout.crossings} | {c.lower for c in layout.crossings}
    leaves = [
        k
        for k in range(len(d.segment_ids))
        if k not in involved and min(len(d.incident[int(n)]) for n in d.ends[k]) == 1
    ]
    return involved, leaves


def _tee_onto(
    scene: Scene,
    layout: Layout,
    k: int,
    leaf: _Leaf,
    j: int,
    turns: NDArray[np.float64],
    at: NDArray[np.float64],
    knobs: SynthKnobs,
) -> Layout | None:
    """Leaf ``k`` turned so that its tip lies on cable ``j``, if some turn does that cleanly."""
    d = scene.design
    p = layout.paths[j]
    r_lower = float(d.radii[j])
    gaps = np.min(np.linalg.norm(at[:, None, :] - p[None, :, :], axis=2), axis=1)
    for i in np.flatnonzero(gaps <= r_lower / 3.0):
        q = leaf.rel @ _rotation(float(turns[i])).T + leaf.origin
        if not _placeable(scene, layout, k, leaf.inner, q, knobs):
            continue
        s_q = _arc(q)
        close = _close_pairs(scene, layout, k, leaf.inner, q, s_q)
        if [c[0] for c in close] != [j]:
            continue  # near another cable too, or (by the clearance) not near this one
        rows = np.flatnonzero(close[0][1].any(axis=1))
        if rows[-1] != len(q) - 1 or rows[-1] - rows[0] + 1 != len(rows):
            continue  # near the lower cable elsewhere than where it comes down onto it
        m = int(np.argmin(np.linalg.norm(p - q[-1], axis=1)))
        s_j = close[0][2]
        if min(s_j[m], s_j[-1] - s_j[m]) < _FROM_LOWER_ENDS_M:
            continue
        lower_lift = layout.lifts.get(j)
        if lower_lift is not None and float(lower_lift[max(m - 1, 0) : m + 2].max()) > 0:
            continue
        u = q[-1] - q[max(len(q) - 5, 0)]
        v = p[min(m + 1, len(p) - 1)] - p[max(m - 1, 0)]
        cos = abs(float(u @ v)) / (float(np.linalg.norm(u) * np.linalg.norm(v)) or 1.0)
        if math.acos(min(1.0, cos)) < _MIN_CROSS_ANGLE:
            continue
        ramp = max(0.03, 8.0 * r_lower)
        if s_q[-1] - r_lower - ramp < 0.5 * d.exempt:
            continue  # the climb would start inside the leaf's own junction
        off = (s_q[-1] - r_lower) - s_q  # how far before the plateau
        top = 2.0 * r_lower
        lift = np.where(
            off <= 0, top, np.where(off < ramp, 0.5 * top * (1 + np.cos(math.pi * off / ramp)), 0)
        )
        crossing = Crossing(upper=k, lower=j, point=p[m].copy(), lift=top)
        return _laid(layout, leaf, k, q, lift, float(s_q[-1]), [crossing])
    return None


def _one_crossing(
    scene: Scene, layout: Layout, knobs: SynthKnobs, rng: np.random.Generator
) -> Layout | None:
    """The layout with one more leaf turned across other cables, or None if none can be.

    The leaf may lie across as many cables as crossings are still wanted, each a crossing.
    """
    d = scene.design
    _, leaves = _free_leaves(d, layout)
    for k in rng.permutation(leaves).tolist():
        first = rng.uniform(0, 2 * math.pi)
        for turn in first + np.arange(_TURNS) * (2 * math.pi / _TURNS):
            for shape in _SHAPES:
                found = _turned(scene, layout, int(k), float(turn), shape, knobs)
                if found is not None:
                    return found
    return None


def _turned(
    scene: Scene,
    layout: Layout,
    k: int,
    turn: float,
    shape: str,
    knobs: SynthKnobs,
) -> Layout | None:
    """Leaf ``k`` turned by ``turn`` about its inner node, if that makes clean crossings only.

    ``shape`` (:data:`_SHAPES`): the leaf as laid out, its bends mirrored about its first
    heading (a cable laid the other way round), or pulled straight (reaching furthest).
    """
    d = scene.design
    turned = _turned_path(scene, layout, k, shape)
    q = turned.rel @ _rotation(turn).T + turned.origin
    if not _placeable(scene, layout, k, turned.inner, q, knobs):
        return None
    s_q = _arc(q)
    close_pairs = _close_pairs(scene, layout, k, turned.inner, q, s_q)
    wanted = knobs.crossings - len(layout.crossings)
    if not close_pairs or len(close_pairs) > wanted:
        return None
    bumps = []
    for j, near, s_j in close_pairs:
        bump = _bump(scene, layout, q, s_q, j, near, s_j)
        if bump is None:
            return None
        bumps.append(bump)
    bumps.sort(key=lambda b: b[0])
    first, last = bumps[0], bumps[-1]
    if first[0] - first[3] - first[4] < 0.5 * d.exempt:
        return None  # the climb would start inside the leaf's own junction
    if last[0] + last[3] + last[4] + _TAIL_M > s_q[-1]:
        return None  # no cable left past the crossing: a T, not an X
    points = [cr.point for cr in layout.crossings]
    lift = np.zeros(len(q))
    crossings = []
    for s_cross, point, j, plateau, ramp, lift_top in bumps:
        if any(np.linalg.norm(other - point) < _APART_M for other in points):
            return None
        points.append(point)
        off = np.abs(s_q - s_cross) - plateau
        bump_lift = np.where(
            off <= 0,
            lift_top,
            np.where(off < ramp, 0.5 * lift_top * (1 + np.cos(math.pi * off / ramp)), 0.0),
        )
        lift = np.maximum(lift, bump_lift)
        crossings.append(Crossing(upper=k, lower=j, point=point, lift=lift_top))
    return _laid(layout, turned, k, q, lift, float(s_q[-1]), crossings)


@dataclass(frozen=True, slots=True)
class _Leaf:
    """A leaf's path relative to its inner node, ready to be turned about it."""

    tip: int
    inner: int
    reverse: bool  # the layout's path runs from the tip to the inner node
    origin: NDArray[np.float64]  # the inner node
    rel: NDArray[np.float64]  # the path from it to the tip, less the origin


def _turned_path(scene: Scene, layout: Layout, k: int, shape: str) -> _Leaf:
    """Leaf ``k``'s path in ``shape`` (:data:`_SHAPES`): as laid out, its bends mirrored about
    its first heading (a cable laid the other way round), or pulled straight."""
    d = scene.design
    a, b = (int(x) for x in d.ends[k])
    tip, inner = (a, b) if len(d.incident[a]) == 1 else (b, a)
    path = layout.paths[k]
    reverse = bool(np.linalg.norm(path[0] - layout.nodes[inner]) > 1e-9)
    own = path[::-1] if reverse else path  # from the inner node to the tip
    rel = own - own[0]
    head = rel[min(len(rel) - 1, 4)]
    head = head / np.linalg.norm(head)
    if shape == "mirrored":
        rel = 2.0 * np.outer(rel @ head, head) - rel
    elif shape == "straight":
        rel = np.outer(_arc(rel), head)
    return _Leaf(tip, inner, reverse, own[0].copy(), rel)


def _rotation(turn: float) -> NDArray[np.float64]:
    c, s = math.cos(turn), math.sin(turn)
    return np.array([[c, -s], [s, c]])


def _arc(q: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])


def _placeable(
    scene: Scene, layout: Layout, k: int, inner: int, q: NDArray[np.float64], knobs: SynthKnobs
) -> bool:
    """Whether the turned leaf ``q`` stays in the frame and keeps the branch angle."""
    r = float(scene.design.radii[k])
    camera, plane = scene.camera, scene.plane
    if not camera.in_frame(camera.project(plane.to_camera(q, r)), float(knobs.margin_px)).all():
        return False
    return _keeps_branch_angle(scene.design, layout, k, inner, q)


def _close_pairs(
    scene: Scene,
    layout: Layout,
    k: int,
    inner: int,
    q: NDArray[np.float64],
    s_q: NDArray[np.float64],
) -> list[tuple[int, NDArray[np.bool_], NDArray[np.float64]]]:
    """The other cables the turned leaf ``q`` comes within their clearance of (away from the
    junctions), each with the points that do and its arc lengths."""
    d = scene.design
    r = float(d.radii[k])
    close_pairs = []
    for j in range(len(layout.paths)):
        p = layout.paths[j]
        if j == k or len(p) < 2:
            continue
        s_j = _arc(p)
        fj, tj = _path_ends(d, layout, j)
        along = np.minimum(
            s_q[:, None] + d.geodesic[inner, fj] + s_j[None, :],
            s_q[:, None] + d.geodesic[inner, tj] + s_j[-1] - s_j[None, :],
        )
        gap = r + float(d.radii[j]) + d.clearance
        diff = q[:, None, :] - p[None, :, :]
        near = (np.einsum("ijk,ijk->ij", diff, diff) < gap * gap) & (along >= d.exempt)
        if near.any():
            close_pairs.append((j, near, s_j))
    return close_pairs


def _laid(
    layout: Layout,
    leaf: _Leaf,
    k: int,
    q: NDArray[np.float64],
    lift: NDArray[np.float64],
    length: float,
    crossings: list[Crossing],
) -> Layout:
    """The layout with leaf ``k`` laid along ``q`` with ``lift``, its 3D length kept."""
    q, lift = _keep_length(q, lift, length)
    paths = list(layout.paths)
    lifts = dict(layout.lifts)
    paths[k] = q[::-1].copy() if leaf.reverse else q
    lifts[k] = lift[::-1].copy() if leaf.reverse else lift
    nodes = layout.nodes.copy()
    nodes[leaf.tip] = q[-1]
    return Layout(paths, nodes, lifts, [*layout.crossings, *crossings])


def _bump(
    scene: Scene,
    layout: Layout,
    q: NDArray[np.float64],
    s_q: NDArray[np.float64],
    j: int,
    near: NDArray[np.bool_],
    s_j: NDArray[np.float64],
) -> tuple[float, NDArray[np.float64], int, float, float, float] | None:
    """Where the turned leaf ``q`` crosses cable ``j`` cleanly, and the climb over it.

    Returns the distance along ``q``, the point, ``j``, the plateau's half-length, the ramp's
    length and the lift (the lower cable's diameter); None when it is not one clean crossing.
    """
    rows = np.nonzero(near.any(axis=1))[0]
    if rows[-1] - rows[0] + 1 != len(rows):
        return None  # near the lower cable twice: not one crossing
    hit = _intersection(q, layout.paths[j], rows, np.nonzero(near.any(axis=0))[0])
    if hit is None:
        return None
    i, m, t_q, t_j, angle = hit
    if angle < _MIN_CROSS_ANGLE:
        return None
    s_cross = float(s_q[i] + t_q * (s_q[i + 1] - s_q[i]))
    s_lower = s_j[m] + t_j * (s_j[m + 1] - s_j[m])
    if min(s_lower, s_j[-1] - s_lower) < _FROM_LOWER_ENDS_M:
        return None
    point = q[i] + t_q * (q[i + 1] - q[i])
    lower_lift = layout.lifts.get(j)
    if lower_lift is not None and float(lower_lift[m : m + 2].max()) > 0:
        return None  # the lower cable is raised there itself: it lies on the table only
    r_lower = float(scene.design.radii[j])
    return s_cross, point, j, r_lower, max(0.03, 8.0 * r_lower), 2.0 * r_lower


def _keeps_branch_angle(
    d: Design, layout: Layout, k: int, inner: int, q: NDArray[np.float64]
) -> bool:
    """Whether the turned leaf leaves its node at least the branch angle from the others."""
    probe = min(len(q) - 1, 4)
    heading = q[probe] - q[0]
    heading /= np.linalg.norm(heading)
    for j in d.incident[inner]:
        if j == k:
            continue
        p = layout.paths[j]
        at_start = bool(np.linalg.norm(p[0] - layout.nodes[inner]) < 1e-9)
        other = (p[min(len(p) - 1, 4)] - p[0]) if at_start else (p[max(0, len(p) - 5)] - p[-1])
        other = other / np.linalg.norm(other)
        if math.acos(max(-1.0, min(1.0, float(heading @ other)))) < d.branch_angle:
            return False
    return True


def _path_ends(d: Design, layout: Layout, j: int) -> tuple[int, int]:
    """The nodes at segment ``j``'s path start and path end."""
    a, b = (int(x) for x in d.ends[j])
    if np.linalg.norm(layout.paths[j][0] - layout.nodes[a]) < 1e-9:
        return a, b
    return b, a


def _intersection(
    q: NDArray[np.float64],
    p: NDArray[np.float64],
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
) -> tuple[int, int, float, float, float] | None:
    """The one place polylines ``q`` and ``p`` cross, near the given points of each.

    Returns the step indices and fractions along each, and the crossing angle; None when they
    come near without crossing, or cross more than once.
    """
    hits = []
    for i in range(max(0, rows[0] - 1), min(len(q) - 1, rows[-1] + 1)):
        a0, a1 = q[i], q[i + 1]
        for m in range(max(0, cols.min() - 1), min(len(p) - 1, cols.max() + 1)):
            b0, b1 = p[m], p[m + 1]
            da, db = a1 - a0, b1 - b0
            den = da[0] * db[1] - da[1] * db[0]
            if abs(den) < 1e-18:
                continue
            w = b0 - a0
            t = (w[0] * db[1] - w[1] * db[0]) / den
            u = (w[0] * da[1] - w[1] * da[0]) / den
            if 0 <= t < 1 and 0 <= u < 1:
                cos = abs(float(da @ db)) / (np.linalg.norm(da) * np.linalg.norm(db))
                hits.append((i, m, float(t), float(u), math.acos(min(1.0, cos))))
    return hits[0] if len(hits) == 1 else None


def _keep_length(
    q: NDArray[np.float64], lift: NDArray[np.float64], length: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pull the tip back so the climb over the lower cable does not lengthen the cable in 3D."""
    plane_steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    steps = np.hypot(plane_steps, np.diff(lift))
    s3 = np.concatenate([[0.0], np.cumsum(steps)])
    last = int(np.searchsorted(s3, length, side="left"))
    if last >= len(q):
        return q, lift
    frac = (length - s3[last - 1]) / (s3[last] - s3[last - 1])
    end = q[last - 1] + frac * (q[last] - q[last - 1])
    out = np.concatenate([q[:last], end[None, :]])
    raised = lift[last - 1] + frac * (lift[last] - lift[last - 1])  # a T's tip stays up
    return out, np.concatenate([lift[:last], [raised]])
