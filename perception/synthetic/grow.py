"""One attempt at a layout: the harness tree grown on the work surface, segment by segment.

Step 2 of :mod:`perception.synthetic`, in plane coordinates (metres). The tree grows
breadth-first from its centre node. Each segment is marched in steps of ≈2.5 mm with a smooth
random curvature (a few sinusoids, bend radius ≥ ``min_bend_radius_m``), rate-limited, and
steered away from obstacles seen ahead (a distance field of the cables placed so far and of the
frame). The polyline has exactly the design length, and because the cable lies flat on the plane
its 3D centreline (at height r above it) has that length too. Branches leave a node in free
directions at least 40° apart (the largest subtree first, continuing the trunk) and run straight
for G/2, so a junction looks like one. Every placed point keeps the clearance rule of
:class:`perception.synthetic.design.Design` (step 3); a segment that breaks it is retried with
other headings and a crowded junction whole, before the attempt gives up (``None``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Final

import cv2
import numpy as np
from numpy.typing import NDArray

from perception.synthetic.design import SHALLOW_ANGLE, STEP_M, Design, SynthKnobs
from perception.synthetic.station import Camera, Plane

__all__ = ["Crossing", "Layout", "Region", "frame_region", "grow_layout"]

#: Cell of the layout distance fields (metres).
_CELL: Final = 0.0025


@dataclass(frozen=True, slots=True)
class Crossing:
    """A place where segment ``upper`` lies across segment ``lower`` (plane coordinates)."""

    upper: int
    lower: int
    point: NDArray[np.float64]  # (2,) where the centrelines cross, on the surface
    lift: float  # how far the upper one is raised there: the lower one's diameter (m)


@dataclass(slots=True)
class Layout:
    """Centreline polylines in plane coordinates (metres), in design segment order.

    ``lifts`` (one per path point, metres) raise a cable off the table where it lies across
    another (``crossings``); without crossings every cable lies on the table (no lifts).
    """

    paths: list[NDArray[np.float64]]
    nodes: NDArray[np.float64]  # (N, 2)
    lifts: dict[int, NDArray[np.float64]] = field(default_factory=dict)
    crossings: list[Crossing] = field(default_factory=list)

    def shifted(self, offset: NDArray[np.float64]) -> Layout:
        """The same layout moved on the surface.

        Parameters
        ----------
        offset : (2,) ndarray of float64
            Plane coordinates (metres).

        Returns
        -------
        Layout
        """
        return Layout(
            [p + offset for p in self.paths],
            self.nodes + offset,
            dict(self.lifts),
            [replace(c, point=c.point + offset) for c in self.crossings],
        )

    def heights(self, k: int, radius: float) -> float | NDArray[np.float64]:
        """Height of segment ``k``'s centreline above the table at each of its points.

        Parameters
        ----------
        k : int
            Segment index.
        radius : float
            Its radius (m): a cable on the table has its centreline that high.

        Returns
        -------
        float or (P,) ndarray of float64
            Metres; a float where the cable lies on the table all along.
        """
        lift = self.lifts.get(k)
        return radius if lift is None else radius + lift


@dataclass(slots=True)
class Region:
    """Distance fields on a grid over the allowed part of the plane."""

    origin: NDArray[np.float64]  # plane coordinates of cell (0, 0)
    shape: tuple[int, int]
    inside: NDArray[np.float32]  # distance to the region's edge (m), 0 outside
    centre: NDArray[np.float64]
    extent: float  # radius of the largest disc inside (m)


def frame_region(camera: Camera, plane: Plane, knobs: SynthKnobs) -> Region:
    """The frame, less its margin, on the surface: a convex quadrilateral, as a distance field.

    Parameters
    ----------
    camera : Camera
    plane : Plane
        The work surface.
    knobs : SynthKnobs
        ``margin_px``: the frame margin the layout keeps free.

    Returns
    -------
    Region
        On a grid of 2.5 mm cells.
    """
    m = float(knobs.margin_px)
    corners = np.array(
        [
            [m, m],
            [camera.width - 1 - m, m],
            [camera.width - 1 - m, camera.height - 1 - m],
            [m, camera.height - 1 - m],
        ]
    )
    quad = plane.from_rays(camera.rays(corners))
    lo = quad.min(axis=0) - 4 * _CELL
    hi = quad.max(axis=0) + 4 * _CELL
    shape = (
        math.ceil((hi[1] - lo[1]) / _CELL) + 1,
        math.ceil((hi[0] - lo[0]) / _CELL) + 1,
    )
    inside = np.zeros(shape, np.uint8)
    cells = np.round((quad - lo) / _CELL * 16).astype(np.int32)
    cv2.fillConvexPoly(inside, cells, 255, cv2.LINE_8, 4)
    field_ = cv2.distanceTransform(inside, cv2.DIST_L2, 5).astype(np.float32) * _CELL
    row, col = np.unravel_index(int(np.argmax(field_)), shape)
    return Region(
        origin=lo,
        shape=shape,
        inside=field_,
        centre=lo + np.array([col, row], np.float64) * _CELL,
        extent=float(field_.max()),
    )


def grow_layout(
    design: Design, region: Region, knobs: SynthKnobs, rng: np.random.Generator
) -> Layout | None:
    """One attempt at laying ``design`` out inside ``region`` (see the module notes).

    Parameters
    ----------
    design : Design
    region : Region
        Where the cables may lie (:func:`frame_region`).
    knobs : SynthKnobs
        The bend and curvature knobs.
    rng : numpy.random.Generator
        Draws the start, the headings and the bends.

    Returns
    -------
    Layout or None
        None when a segment found no room, even after its retries.
    """
    return _Grower(design, region, knobs, rng).grow()


@dataclass(slots=True)
class _Placed:
    """Centreline points placed so far, flat, for the pairwise clearance test."""

    xy: NDArray[np.float64]
    radius: NDArray[np.float64]
    s: NDArray[np.float64]  # arc length from the segment's start node
    length: NDArray[np.float64]  # its segment's length
    first: NDArray[np.int64]  # start node of its segment
    last: NDArray[np.int64]  # end node

    @staticmethod
    def empty() -> _Placed:
        """Nothing placed yet."""
        z = np.zeros(0)
        zi = np.zeros(0, np.int64)
        return _Placed(np.zeros((0, 2)), z, z, z, zi, zi)

    def add(self, path: NDArray[np.float64], radius: float, first: int, last: int) -> _Placed:
        """These points and ``path``'s, a segment from node ``first`` to node ``last``."""
        n = len(path)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        return _Placed(
            np.concatenate([self.xy, path]),
            np.concatenate([self.radius, np.full(n, radius)]),
            np.concatenate([self.s, s]),
            np.concatenate([self.length, np.full(n, s[-1])]),
            np.concatenate([self.first, np.full(n, first, np.int64)]),
            np.concatenate([self.last, np.full(n, last, np.int64)]),
        )


class _Grower:
    """One attempt at a layout: the tree grown breadth-first from its centre node."""

    def __init__(
        self, design: Design, region: Region, knobs: SynthKnobs, rng: np.random.Generator
    ) -> None:
        self.design = design
        self.region = region
        self.knobs = knobs
        self.rng = rng
        self.placed = _Placed.empty()
        self.occupied = np.zeros(region.shape, np.uint8)
        self.free = np.full(region.shape, np.inf, np.float32)  # distance to placed cables
        r_max = float(design.radii.max())
        self.r_max = r_max
        self.kappa_max = 1.0 / max(knobs.min_bend_radius_m, 8 * r_max)
        self.look = max(3.0 * (design.clearance + 2 * r_max), 0.05)

    def grow(self) -> Layout | None:
        """The layout, or None as soon as a segment finds no room."""
        d = self.design
        nodes = np.full((len(d.node_ids), 2), np.nan)
        paths: list[NDArray[np.float64] | None] = [None] * len(d.segment_ids)
        root, region = d.centre, self.region
        towards: float | None = None
        if len(d.incident[root]) == 1:
            # A leaf (a single cable): start off-centre, heading across the frame.
            away = self.rng.uniform(0, 2 * math.pi)
            nodes[root] = region.centre + 0.6 * region.extent * np.array(
                [math.cos(away), math.sin(away)]
            )
            towards = away + math.pi
        else:
            nodes[root] = region.centre + self.rng.uniform(-0.15, 0.15, size=2) * region.extent
        queue: deque[tuple[int, float | None]] = deque([(root, towards)])
        while queue:
            node, arrival = queue.popleft()
            todo = [k for k in d.incident[node] if paths[k] is None]
            if not todo:
                continue
            saved = (self.placed, self.occupied.copy(), self.free)
            for _ in range(3):  # a crowded junction is retried whole before giving up
                grown = self._branch(node, arrival, todo, nodes[node], root)
                if grown is not None:
                    break
                self.placed, occupied, self.free = saved
                self.occupied = occupied.copy()
            if grown is None:
                return None
            for k, other, path, end_heading in grown:
                paths[k] = path
                nodes[other] = path[-1]
                queue.append((other, end_heading))
        return Layout([p for p in paths if p is not None], nodes)

    def _branch(
        self,
        node: int,
        arrival: float | None,
        todo: list[int],
        origin: NDArray[np.float64],
        root: int,
    ) -> list[tuple[int, int, NDArray[np.float64], float]] | None:
        """Grow the segments ``todo`` out of ``node``; None if one of them finds no room."""
        d = self.design
        used = [] if arrival is None or node == root else [arrival + math.pi]
        # The biggest subtree first: it needs the freest direction, and as the trunk it
        # runs on through the junction (within ±20° at an inliner, ±35° at a branch).
        window = math.radians(20.0 if len(d.incident[node]) == 2 else 35.0)
        grown = []
        share = self.knobs.shallow_branches
        for i, k in enumerate(sorted(todo, key=lambda k: -d.depth[k])):
            a, b = d.ends[k]
            other = int(b if a == node else a)
            result: tuple[NDArray[np.float64], float] | None = None
            tried: list[float] = []
            # a branch of this junction placed already (not the cable arriving)
            siblings = used[1:] if used and arrival is not None and node != root else used
            shallow = siblings if share > 0 and siblings and self.rng.random() < share else None
            for _ in range(6):
                heading = self._heading(
                    node, k, origin, used, tried, arrival if i == 0 else None, window, shallow
                )
                if heading is None:
                    break
                result = self._march(k, node, other, origin, heading)
                if result is not None:
                    used.append(heading)
                    break
                tried.append(heading)
            if result is None:
                return None
            path, end_heading = result
            self._place(path, float(d.radii[k]), node, other)
            grown.append((k, other, path, end_heading))
        return grown

    def _heading(
        self,
        start: int,
        k: int,
        origin: NDArray[np.float64],
        used: list[float],
        tried: list[float],
        prefer: float | None,
        window: float,
        shallow: list[float] | None = None,
    ) -> float | None:
        """A direction to leave node ``start`` by along segment ``k``, or None if none is free.

        Candidates every 5°, at least the branch angle from the node's other branches, along
        which a straight run of length G (or the segment's, if shorter; :meth:`_march` walks
        the first G/2 straight) keeps every clearance rule. Among them one is drawn with
        probability ∝ the room along the ray beyond the
        junction (from 3G/4 as far as the segment's subtree reaches, 0.35 m at most), so
        branches spread into free space; with no room anywhere, the roomiest. ``prefer`` (an
        trunk, or the start leaf) keeps within ``window`` of it when it can. ``shallow`` (the
        junction's branches placed so far) makes it leave 24–35° from one of them, and at
        least 24° from every other branch, when it can.
        """
        d = self.design
        length, r = float(d.lengths[k]), float(d.radii[k])
        a, b = d.ends[k]
        end = int(b if a == start else a)
        angles: NDArray[np.float64] = self.rng.uniform(0, 2 * math.pi) + np.arange(
            72, dtype=np.float64
        ) * (2 * math.pi / 72)
        cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
        ok = np.ones(len(angles), bool)
        low, high = SHALLOW_ANGLE
        spread = d.branch_angle if shallow is None else low
        for other in used:
            ok &= _angle_between(angles, other) >= spread
        if shallow is not None:
            beside = np.zeros(len(angles), bool)
            for other in shallow:
                beside |= _angle_between(angles, other) <= high
            if (ok & beside).any():
                ok &= beside
            else:  # nowhere beside a branch: as any other branch
                for other in used:
                    ok &= _angle_between(angles, other) >= d.branch_angle
        for other in tried:
            ok &= _angle_between(angles, other) >= math.radians(7.0)
        # Hard: a straight run (as long as G or the segment) keeps every clearance rule.
        straight = min(d.exempt, length)
        rho = np.linspace(straight / 12, straight, 12)
        xs, ys = origin[0] + cos * rho, origin[1] + sin * rho
        ok &= (self._room_at(xs, ys, r, cables=False) >= 0).all(axis=1)
        q_xy, q_min, from_start, from_end = self._neighbours(k, start, end, origin, straight)
        if len(q_xy) and ok.any():
            dx = xs[:, :, None] - q_xy[None, None, :, 0]
            dy = ys[:, :, None] - q_xy[None, None, :, 1]
            along = np.minimum(
                rho[None, :, None] + from_start[None, None, :],
                length - rho[None, :, None] + from_end[None, None, :],
            )
            clash = (dx * dx + dy * dy < q_min) & (along >= d.exempt)
            ok &= ~clash.any(axis=(1, 2))
        if prefer is not None:
            near = ok & (_angle_between(angles, prefer) <= window)
            if near.any():
                ok = near
        if not ok.any():
            return None
        # Soft: room beyond the junction.
        first = min(0.75 * d.exempt, length)
        last = max(first, min(float(d.depth[k]), 0.35))
        rho = np.linspace(first, last, 12)
        room = self._room_at(origin[0] + cos * rho, origin[1] + sin * rho, r).min(axis=1)
        good = ok & (room > 0)
        if good.any():
            weights = np.where(good, room, 0.0)
            return float(angles[self.rng.choice(len(angles), p=weights / weights.sum())])
        return float(angles[ok][int(np.argmax(room[ok]))])

    def _neighbours(
        self, k: int, start: int, end: int, origin: NDArray[np.float64], reach: float
    ) -> tuple[NDArray[np.float64], ...]:
        """Placed points segment ``k`` could come near within ``reach`` of ``origin``.

        Returns their coordinates, the squared distance each needs from a point of ``k``,
        and their distance along the harness from ``start`` and from ``end``.
        """
        d, placed = self.design, self.placed
        r = float(d.radii[k])
        reach = reach + r + self.r_max + d.clearance
        rel = placed.xy - origin
        near = np.einsum("ij,ij->i", rel, rel) <= reach * reach
        geo = d.geodesic
        s_q, l_q = placed.s[near], placed.length[near]
        f_q, t_q = placed.first[near], placed.last[near]
        return (
            placed.xy[near],
            (r + placed.radius[near] + d.clearance) ** 2,
            np.minimum(geo[start, f_q] + s_q, geo[start, t_q] + l_q - s_q),
            np.minimum(geo[end, f_q] + s_q, geo[end, t_q] + l_q - s_q),
        )

    def _place(self, path: NDArray[np.float64], radius: float, first: int, last: int) -> None:
        """Record a grown segment: its points, and its cells in the free-space distance field."""
        self.placed = self.placed.add(path, radius, first, last)
        cells = np.round((path - self.region.origin) / _CELL * 16).astype(np.int32)
        thickness = max(1, round(2 * radius / _CELL))
        cv2.polylines(self.occupied, [cells], False, 255, thickness, cv2.LINE_8, 4)
        self.free = (
            cv2.distanceTransform(255 - self.occupied, cv2.DIST_L2, 5).astype(np.float32) * _CELL
        )

    def _march(
        self, k: int, start: int, end: int, origin: NDArray[np.float64], heading: float
    ) -> tuple[NDArray[np.float64], float] | None:
        """Walk segment ``k`` from node ``start``; None as soon as it breaks a clearance rule."""
        d, rng = self.design, self.rng
        length, r = float(d.lengths[k]), float(d.radii[k])
        n = max(2, math.ceil(length / STEP_M))
        ds = length / n
        c, exempt = d.clearance, d.exempt
        straight = min(exempt / 2, length)
        # Random bends: a few sinusoids, |κ| ≤ bend_curvature_per_m.
        s_all = np.arange(n + 1) * ds
        waves = rng.uniform(0.15, 0.6, size=3)
        phases = rng.uniform(0, 2 * math.pi, size=3)
        weights = rng.uniform(-1, 1, size=3)
        bend = np.sin(2 * math.pi * s_all[:, None] / waves + phases) @ weights
        bend *= (
            self.knobs.bend_curvature_per_m
            * rng.uniform(0.3, 1.0)
            / max(np.abs(weights).sum(), 1e-9)
        )
        q_xy, q_min, from_start, from_end = self._neighbours(k, start, end, origin, length)
        path = np.empty((n + 1, 2))
        path[0] = origin
        self_gap = math.ceil(exempt / ds)
        self_min = (2 * r + c) ** 2
        theta, kappa = heading, 0.0
        rate = self.kappa_max / 0.03 * ds
        free, inside = self.free, self.region.inside
        warn = r + c + self.r_max + 2 * _CELL
        x, y = float(origin[0]), float(origin[1])
        for i in range(1, n + 1):
            s_prev = s_all[i - 1]
            if s_prev < straight:
                target = 0.0
            else:
                target = float(bend[i]) + self._steer(x, y, theta, r)
                target = max(-self.kappa_max, min(self.kappa_max, target))
            kappa += max(-rate, min(rate, target - kappa))
            mid = theta + 0.5 * kappa * ds
            x += ds * math.cos(mid)
            y += ds * math.sin(mid)
            theta += kappa * ds
            path[i] = (x, y)
            row, col = self._cell(x, y)
            if row < 0 or inside[row, col] < r:
                return None
            s_i = s_all[i]
            if free[row, col] < warn and len(q_xy):
                dx = q_xy[:, 0] - x
                dy = q_xy[:, 1] - y
                close = dx * dx + dy * dy < q_min
                if close.any():
                    along = np.minimum(s_i + from_start[close], length - s_i + from_end[close])
                    if (along >= exempt).any():
                        return None
            if i > self_gap:
                own = path[: i - self_gap]
                dx = own[:, 0] - x
                dy = own[:, 1] - y
                if (dx * dx + dy * dy < self_min).any():
                    return None
        return path, theta

    def _steer(self, x: float, y: float, theta: float, r: float) -> float:
        """Curvature that turns away from an obstacle ahead, toward the freer side."""
        ahead = self._room(x, y, theta, r)
        if ahead >= 0.6 * self.look:
            return 0.0
        left = self._room(x, y, theta + 0.6, r)
        right = self._room(x, y, theta - 0.6, r)
        urgency = min(1.0, max(0.3, 1.0 - ahead / (0.6 * self.look)))
        return urgency * self.kappa_max * (1.0 if left >= right else -1.0)

    def _room(self, x: float, y: float, theta: float, r: float) -> float:
        """Free room (m) at the look-ahead point in direction ``theta`` (one :meth:`_room_at`)."""
        row, col = self._cell(x + self.look * math.cos(theta), y + self.look * math.sin(theta))
        if row < 0:
            return -1.0
        return min(
            float(self.region.inside[row, col]) - r,
            float(self.free[row, col]) - r - self.design.clearance,
        )

    def _room_at(
        self, xs: NDArray[np.float64], ys: NDArray[np.float64], r: float, *, cables: bool = True
    ) -> NDArray[np.float64]:
        """Free room (m) at points: the smaller slack to frame and cables; −1 off the grid."""
        cols = np.floor((xs - self.region.origin[0]) / _CELL + 0.5).astype(np.int64)
        rows = np.floor((ys - self.region.origin[1]) / _CELL + 0.5).astype(np.int64)
        h, w = self.region.shape
        valid = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        rows, cols = np.where(valid, rows, 0), np.where(valid, cols, 0)
        room = self.region.inside[rows, cols].astype(np.float64) - r
        if cables:
            room = np.minimum(room, self.free[rows, cols] - r - self.design.clearance)
        return np.where(valid, room, -1.0)

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        """The grid cell ``(row, col)`` of a plane point; ``(-1, -1)`` off the grid."""
        col = math.floor((x - self.region.origin[0]) / _CELL + 0.5)
        row = math.floor((y - self.region.origin[1]) / _CELL + 0.5)
        if 0 <= row < self.region.shape[0] and 0 <= col < self.region.shape[1]:
            return row, col
        return -1, -1


def _angle_between(angles: NDArray[np.float64], other: float) -> NDArray[np.float64]:
    """Unsigned angle (0..π) between each of ``angles`` and ``other``."""
    return np.abs((angles - other + math.pi) % (2 * math.pi) - math.pi)
