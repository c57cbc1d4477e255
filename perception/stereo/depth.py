"""What a disparity map means in metres: depth and 3-D points of a rectified pinhole camera.

A stereo matcher marks invalid pixels in several ways (0 for Nerian's cameras, −1 or
``minDisparity − 1`` for OpenCV's SGBM, NaN); :func:`clean_disparity` makes every one NaN, so
everything downstream tests validity with ``np.isfinite`` alone and never divides by zero.
Depth is ``z = fx·B/d`` and a pixel ``(row, col)`` back-projects to
``((col − cx)·z/fx, (row − cy)·z/fy, z)`` in the OpenCV camera frame (x right, y down, z
forward): the 3D reconstruction of [Topo23]_ §II-C.

Along a skeleton tree (:class:`TreeDepth`) these rules make that robust:

* **Disparity at a skeleton pixel** is the median of the valid disparities of the cable's
  pixels in a window of half a cable width: the skeleton runs along the top of the tube,
  and the median ignores the invalid pixels and the outliers of stereo matching.
* **Invalid disparity is bridged along the tree**, never placed at infinity: a gap in a
  segment is interpolated linearly in arc length between its valid neighbours; a segment
  with no valid pixel at all takes the disparities of its end nodes (or, failing those, the
  harness's median).
* **At a crossing** (:mod:`perception.stereo.crossings`) the disparity map sees only the cable
  on top. The cable whose depth on both sides of the crossing, bridged across it, is nearest
  (the largest disparity) is on top, and keeps what the map says along its way across; every
  other cable's way across is treated as invalid, so it is bridged from both sides like a gap
  and does not climb over the upper cable.
* **Where something is glued to a cable** (a clip, a label, a tape flag: the mask much wider
  than the path's own cable, away from the path's ends) the skeleton runs over the component's
  top and bends towards its middle. The cable runs under it, on its own course: over such a
  stretch and a margin of the component's size on either side (:func:`glued_stretches`) the
  disparity is bridged like a gap and the course by a cubic curve that joins the cable's
  course on either side.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import gaussian_filter1d

from perception.stereo.crossings import LIFT_SHARE, Confirm, Crossing
from perception.stereo.tree import SkeletonTree, mask_distance, polyline_length
from schemas.sample import StereoCalibration

__all__ = [
    "GLUED_SHARE",
    "LIFT_SHARE",
    "TreeDepth",
    "backproject",
    "clean_disparity",
    "disparity_to_depth",
    "glued_stretches",
    "lifted_crossing",
]

#: A path is wider than its own cable where the mask's inscribed radius exceeds this many times
#: its median along the path (and by at least 1.5 px). Two cables crossing at right angles make
#: about 1.4 times; a component glued beside a cable at least twice (its own width added).
GLUED_SHARE = 1.6


def glued_stretches(radius: NDArray[np.float32]) -> list[tuple[int, int]]:
    """Index ranges ``[a, b]`` of a path where something wider than its cable lies on it.

    Parameters
    ----------
    radius : (N,) ndarray
        The mask's inscribed radius (px) at each pixel of an ordered path.

    Returns
    -------
    list of (int, int)
        Inclusive ranges, ascending, never touching the path's first or last pixel: a wide
        place at an end is a junction, a tip or a housing, each measured on its own. Each range
        is the wide place and, on either side, twice its largest radius: the component reaches
        about its own size along the cable, and its top spreads further through the window
        medians and the smoothing. Overlapping ranges are joined.
    """
    n = len(radius)
    if n < 5:
        return []
    base = float(np.median(radius))
    wide = np.r_[False, radius > max(GLUED_SHARE * base, base + 1.5), False]
    edges = np.flatnonzero(np.diff(wide.astype(np.int8)))
    out: list[tuple[int, int]] = []
    for first, stop in zip(edges[::2], edges[1::2], strict=True):
        last = int(stop) - 1
        if first == 0 or last == n - 1:
            continue
        margin = int(np.ceil(2.0 * float(radius[first : last + 1].max())))
        a, b = max(1, int(first) - margin), min(n - 2, last + margin)
        if out and a <= out[-1][1] + 1:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _bridge_course(xy: NDArray[np.float64], a: int, b: int, span: int) -> None:
    """Replace ``xy[a..b]`` in place by the cubic Hermite curve from ``xy[a - 1]`` to
    ``xy[b + 1]`` whose end tangents are the path's own outside: a cable bends smoothly, so
    under a short component it keeps the course it comes in and goes out on (a straight chord
    would cut a bend's corner). Each tangent is the one-sided second-order difference over
    ``span`` and ``2·span`` pixels, exact on a parabola (a plain secant over the span is turned
    by half the bend it spans)."""
    n = len(xy)
    p0, p1 = xy[a - 1].copy(), xy[b + 1].copy()
    t0 = 3.0 * p0 - 4.0 * xy[max(0, a - 1 - span)] + xy[max(0, a - 1 - 2 * span)]
    t1 = 4.0 * xy[min(n - 1, b + 1 + span)] - xy[min(n - 1, b + 1 + 2 * span)] - 3.0 * p1
    chord = float(np.hypot(*(p1 - p0)))
    for t in (t0, t1):
        norm = float(np.hypot(*t))
        if norm > 0:
            t *= chord / norm
    u = np.linspace(0.0, 1.0, b - a + 3)[1:-1, None]
    u2, u3 = u * u, u * u * u
    xy[a : b + 1] = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * t0
    xy[a : b + 1] += (3 * u2 - 2 * u3) * p1 + (u3 - u2) * t1


def clean_disparity(disparity: ArrayLike) -> NDArray[np.float32]:
    """A float32 copy with every invalid value (0, negative, ±inf, NaN) as NaN.

    Stereo matchers mark invalid pixels with 0 (Nerian), −1 or ``minDisparity − 1``
    (OpenCV's SGBM) or NaN; downstream code tests ``np.isfinite`` only.

    Parameters
    ----------
    disparity : array_like of float
        Any shape, pixels.

    Returns
    -------
    ndarray of float32
        Same shape; finite and > 0, or NaN.

    Examples
    --------
    >>> clean_disparity([2.5, 0.0, -1.0, np.inf])
    array([2.5, nan, nan, nan], dtype=float32)
    """
    values = np.array(disparity, dtype=np.float32, copy=True)
    with np.errstate(invalid="ignore"):
        values[~(np.isfinite(values) & (values > 0))] = np.nan
    return values


def disparity_to_depth(disparity: ArrayLike, calibration: StereoCalibration) -> NDArray[np.float32]:
    """Depth ``z = fx · baseline / d`` in metres (rectified pinhole); NaN where ``d`` is invalid.

    Parameters
    ----------
    disparity : array_like of float
        Any shape, pixels.
    calibration : StereoCalibration
        ``fx`` (px) and ``baseline_m``.

    Returns
    -------
    z : ndarray of float32
        Same shape.

    Examples
    --------
    >>> cal = StereoCalibration(width=4, height=2, fx=1400.0, fy=1400.0, cx=1.5, cy=0.5,
    ...                         baseline_m=0.25)
    >>> disparity_to_depth(np.array([350.0, 0.0]), cal)
    array([ 1., nan], dtype=float32)
    """
    d = clean_disparity(disparity)
    return np.asarray(np.float32(calibration.fx * calibration.baseline_m) / d, dtype=np.float32)


def backproject(
    rows: ArrayLike,
    cols: ArrayLike,
    disparity: ArrayLike,
    calibration: StereoCalibration,
) -> NDArray[np.float64]:
    """3D points (metres, OpenCV camera frame: x right, y down, z forward) of pixels.

    Parameters
    ----------
    rows, cols : (N,) array_like
        Pixel coordinates (row = v, col = u); may be fractional when ``disparity`` is given
        per point.
    disparity : (H, W) or (N,) array_like
        The disparity map, sampled at ``(rows, cols)`` (integers, in bounds), or one
        disparity per point.
    calibration : StereoCalibration
        The intrinsics and the baseline.

    Returns
    -------
    points : (N, 3) ndarray of float64
        ``x = (u − cx)·z/fx``, ``y = (v − cy)·z/fy``, ``z = fx·B/d``; rows of NaN where the
        disparity is invalid.

    Raises
    ------
    ValueError
        Mismatched lengths, or map coordinates that are not integers inside the map.
    """
    r = np.asarray(rows).ravel()
    c = np.asarray(cols).ravel()
    if r.shape != c.shape:
        raise ValueError(f"rows and cols differ in length: {r.size} and {c.size}")
    d = np.asarray(disparity)
    if d.ndim == 2:
        if r.size and not (
            np.issubdtype(r.dtype, np.integer) and np.issubdtype(c.dtype, np.integer)
        ):
            raise ValueError("rows and cols must be integers to sample a disparity map")
        if r.size and (
            r.min() < 0 or c.min() < 0 or r.max() >= d.shape[0] or c.max() >= d.shape[1]
        ):
            raise ValueError(f"pixel coordinates outside the {d.shape} disparity map")
        d = d[r, c]
    elif d.shape != r.shape:
        raise ValueError(f"{r.size} pixels but {d.size} disparities")
    z = disparity_to_depth(d, calibration).astype(np.float64)
    x = (c.astype(np.float64) - calibration.cx) * z / calibration.fx
    y = (r.astype(np.float64) - calibration.cy) * z / calibration.fy
    return np.stack([x, y, z], axis=1)


class TreeDepth:
    """Disparity of the tree's pixels, bridged and smoothed; 3D points and lengths.

    Window medians are computed once per pixel and 3D points once per path, so the pruning
    steps, which measure the same paths again and again, stay cheap.

    Parameters
    ----------
    tree : SkeletonTree
        Its width sets the median window; its nodes get their disparities once.
    fg : (H, W) ndarray of bool
        The harness mask: only its pixels' disparities count.
    disparity : (H, W) ndarray of float32
        Pixels, NaN = invalid; at least one valid pixel on ``fg``.
    calib : StereoCalibration
        The intrinsics and the baseline.
    smooth_px : float
        σ (px along the path) of the disparity smoothing; 0 for none.
    """

    def __init__(
        self,
        tree: SkeletonTree,
        fg: NDArray[np.bool_],
        disparity: NDArray[np.float32],
        calib: StereoCalibration,
        *,
        smooth_px: float,
        dist: NDArray[np.float32] | None = None,
    ) -> None:
        self.calib = calib
        self.smooth_px = smooth_px
        self.dist = mask_distance(fg) if dist is None else dist
        valid = fg & np.isfinite(disparity) & (disparity > 0)
        self._disp = np.where(valid, disparity, np.nan).astype(np.float32)
        self._half = max(1, round(tree.width_px / 4))
        self._global = float(np.median(disparity[valid]))
        self._cache: dict[bytes, NDArray[np.float64]] = {}
        self._median: NDArray[np.float64] | None = None
        self._known: NDArray[np.bool_] = np.zeros((0, 0), dtype=bool)
        #: For each of ``tree.crossings``, the index of the pass on top (``None`` where no
        #: side of any pass has a valid disparity).
        self.upper: tuple[int | None, ...] = tuple(self._hide_lower(c) for c in tree.crossings)
        self._node_disp = self._nodes(tree)

    def _window_median(self, rc: NDArray[np.intp]) -> NDArray[np.float64]:
        """The median valid disparity in each pixel's window (NaN where none), computed once
        per pixel: later paths (pruned, joined, extended) reuse the same pixels."""
        medians = self._start_medians()
        todo = rc[~self._known[rc[:, 0], rc[:, 1]]]
        if len(todo):
            width = medians.shape[1]
            flat = np.unique(todo[:, 0] * width + todo[:, 1])  # each pixel once, row-major
            todo = np.stack([flat // width, flat % width], axis=1)
            medians[todo[:, 0], todo[:, 1]] = _nan_median_windows(self._disp, todo, self._half)
            self._known[todo[:, 0], todo[:, 1]] = True
        return medians[rc[:, 0], rc[:, 1]]

    def _start_medians(self) -> NDArray[np.float64]:
        """The map of window medians (made, empty, the first time it is asked for)."""
        if self._median is None:
            self._median = np.full(self._disp.shape, np.nan, dtype=np.float64)
            self._known = np.zeros(self._disp.shape, dtype=bool)
        return self._median

    def _hide_lower(self, crossing: Crossing) -> int | None:
        """Which pass of ``crossing`` is on top; the others' ways across it made invalid.

        A pass's depth at the crossing is the mean of its two sides' medians (each the median
        of the window medians along a cable width just beyond the cut): the cables on both
        sides, bridged across. The nearest is on top. The others' pixels across the crossing
        (their ends excepted: those are the sides' first pixels) get no disparity of their
        own, so :meth:`disparity_along` bridges them. Where a cable ends on top (a T,
        ``crossing.tips``), every pass is below it, and the answer is ``len(passes)``: the
        first tip.
        """
        if crossing.tips:
            upper = len(crossing.passes)
            self._start_medians()
        else:
            bridged = []
            for way in crossing.passes:
                sides = [self._window_median(side) for side in way.sides if len(side)]
                medians = [
                    float(np.median(v[np.isfinite(v)])) for v in sides if np.isfinite(v).any()
                ]
                bridged.append(float(np.mean(medians)) if medians else -np.inf)
            if not np.isfinite(max(bridged)):
                return None
            upper = int(np.argmax(bridged))
        assert self._median is not None  # made by the window medians above
        for k, way in enumerate(crossing.passes):
            if k != upper and len(way.pixels) > 2:
                rc = way.pixels[1:-1]
                self._median[rc[:, 0], rc[:, 1]] = np.nan
                self._known[rc[:, 0], rc[:, 1]] = True
        return upper

    def _nodes(self, tree: SkeletonTree) -> dict[tuple[int, int], float]:
        """Each node's disparity: its window, else the nearest valid along its segments."""
        values: dict[tuple[int, int], list[float]] = {}
        if tree.segments:  # every window at once: one sort, not one per segment
            self._window_median(np.concatenate([seg.pixels for seg in tree.segments]))
        for seg in tree.segments:
            d = self._window_median(seg.pixels)
            for end, seq in ((tuple(seg.pixels[0]), d), (tuple(seg.pixels[-1]), d[::-1])):
                finite = np.flatnonzero(np.isfinite(seq))
                if finite.size:
                    values.setdefault(end, []).append(float(seq[finite[0]]))
        return {k: float(np.median(v)) for k, v in values.items()}

    def disparity_along(
        self, rc: NDArray[np.intp], *, glued: list[tuple[int, int]] | None = None
    ) -> NDArray[np.float64]:
        """Bridged, smoothed disparity of an ordered path (ends pinned to the nodes').

        Bridged over invalid pixels, the lower passes of crossings and the stretches under
        something glued to the cable (:func:`glued_stretches`).

        Parameters
        ----------
        rc : (N, 2) ndarray of intp
            An ordered pixel path ``(row, col)`` from node to node.
        glued : list of (int, int), optional
            The path's :func:`glued_stretches`, where the caller has them already.

        Returns
        -------
        (N,) ndarray of float64
            Pixels, all finite.
        """
        d = self._window_median(rc)
        if glued is None:
            glued = glued_stretches(self.dist[rc[:, 0], rc[:, 1]])
        if glued:  # what the map sees there is the component's top, not the cable
            d = d.copy()
            for first, last in glued:
                d[first : last + 1] = np.nan
        ends = [self._node_disp.get(tuple(rc[0])), self._node_disp.get(tuple(rc[-1]))]
        finite = np.isfinite(d)
        if not finite.any():  # a segment wholly invalid: between its nodes, else the harness
            a = ends[0] if ends[0] is not None else self._global
            b = ends[1] if ends[1] is not None else self._global
            return np.linspace(a, b, len(rc))
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rc, axis=0), axis=1))]
        d = np.asarray(np.interp(s, s[finite], d[finite]), dtype=np.float64)
        if len(d) >= 3 and self.smooth_px > 0:
            d = gaussian_filter1d(d, self.smooth_px, mode="nearest")
        for i, e in ((0, ends[0]), (-1, ends[1])):
            if e is not None:
                d[i] = e
        return d

    def points(self, rc: NDArray[np.intp]) -> NDArray[np.float64]:
        """3D points of an ordered path, smoothed (pixels at σ = 2 px, disparity as above).

        Under something glued to the cable (:func:`glued_stretches`) the course is bridged by
        a cubic curve tangent to the cable's course on either side.

        Parameters
        ----------
        rc : (N, 2) ndarray of intp
            An ordered pixel path ``(row, col)``.

        Returns
        -------
        (N, 3) ndarray of float64
            Metres, OpenCV camera frame; the same array for the same path.
        """
        key = rc.tobytes()
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        radius = self.dist[rc[:, 0], rc[:, 1]]
        glued = glued_stretches(radius)
        d = self.disparity_along(rc, glued=glued)
        xy = rc.astype(np.float64)
        if glued:  # the skeleton bends onto the component; the cable keeps its course
            span = max(3, round(2.0 * float(np.median(radius))))
            for a, b in glued:
                _bridge_course(xy, a, b, span)
        if len(xy) >= 3:
            inner = gaussian_filter1d(xy, 2.0, axis=0, mode="nearest")
            xy = np.vstack([xy[:1], inner[1:-1], xy[-1:]])
        pts = backproject(xy[:, 0], xy[:, 1], d, self.calib)
        self._cache[key] = pts
        return pts

    def raised_like_a_housing(
        self, rc: NDArray[np.intp], start: int, cable_px: float, fg: NDArray[np.bool_]
    ) -> bool:
        """Whether a leaf's wide tip from ``rc[start]`` on stands at least half its cable's height.

        A connector housing is a solid block that holds the cable's terminals, at least as
        tall as the cable and raised across its whole width; what else widens a tip's mask — a
        shadow or a stain on the table beside it — lies at the table, one cable diameter below
        the cable's top, beside the cable. So the test looks beside the cable: at each tip
        pixel, the mask's pixels half a cable width plus 2 px to either side, off the cable
        itself; the median of their depth less the cable's own (the line fitted to the four
        widths before the tip, extended, as :meth:`points_on_cable` does: a tilted table
        changes the depth along the tip) must be under half the cable's diameter (its width
        at that depth). Where no such pixel has a valid disparity (a housing no wider than a
        thin cable plus 2 px) nothing contradicts a housing: ``True``.
        """
        own = self._window_median(rc)
        xy = rc.astype(np.float64)
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
        valid = np.isfinite(own) & (own > 0)
        before = valid & (s >= s[start] - 4.0 * cable_px) & (s <= s[start] - 0.5 * cable_px)
        before[start:] = False
        if before.sum() < 3 or np.ptp(s[before]) == 0:
            return True
        slope, offset = np.polyfit(s[before], own[before], 1)
        heading = xy[-1] - xy[start] if len(xy) - start > 1 else xy[start] - xy[max(start - 1, 0)]
        norm = float(np.hypot(*heading))
        if norm == 0:
            return True
        side = np.array([-heading[1], heading[0]]) / norm * (0.5 * cable_px + 2.0)
        h, w = self._disp.shape
        beside, where = [], []
        for k in range(start, len(xy)):
            for sign in (-1.0, 1.0):
                r, c = np.rint(xy[k] + sign * side).astype(int)
                if 0 <= r < h and 0 <= c < w and fg[r, c] and np.isfinite(self._disp[r, c]):
                    beside.append(float(self._disp[r, c]))
                    where.append(s[k])
        if not beside:
            return True
        line = offset + slope * np.asarray(where)
        d = np.asarray(beside)
        if not ((line > 0).all() and (d > 0).all()):
            return True
        focal_baseline = self.calib.fx * self.calib.baseline_m
        lower = float(np.median(focal_baseline / d - focal_baseline / line))
        diameter_m = cable_px * (focal_baseline / float(np.median(own[before]))) / self.calib.fx
        return lower <= 0.5 * diameter_m

    def points_on_cable(
        self,
        rc: NDArray[np.intp],
        start: int,
        end: NDArray[np.float64],
        cable_px: float,
    ) -> NDArray[np.float64]:
        """3D points of a leaf path whose cable runs into a housing at ``rc[start]``.

        Up to ``start`` the path is measured as :meth:`points` does; from there the cable runs
        straight to ``end`` (the housing's face, :func:`perception.stereo.housings.find_housing`)
        at the cable's own depth: the disparity along it is the line fitted, in arc length, to
        the cable's window medians over the four cable widths before the housing (less the
        last half width, whose windows reach onto the housing's rounded corner), extended.
        A cable on a table lies in its plane, and over a few centimetres the disparity of a
        plane is linear along a line; the housing's top, which the disparity map sees, is not
        where the cable runs.

        Parameters
        ----------
        rc : (N, 2) ndarray of intp
            The leaf's pixels, ordered from its inner node to its tip.
        start : int
            Index of the path's first pixel on the housing.
        end : (2,) ndarray of float64
            ``(row, col)`` of the housing's face on the cable's line.
        cable_px : float
            The cable's width (px): the length of the fit.

        Returns
        -------
        (M, 3) ndarray of float64
            Metres: the path's first ``start + 1`` points, then points 1 px apart to ``end``.
        """
        head = rc[: start + 1].astype(np.float64)
        run = float(np.hypot(*(end - head[-1])))
        k = max(1, int(np.ceil(run)))
        tail = head[-1] + np.linspace(0.0, 1.0, k + 1)[1:, None] * (end - head[-1])[None, :]
        xy = np.vstack([head, tail])
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
        own = self._window_median(rc[: start + 1])
        finite = np.isfinite(own)
        near = node = self._node_disp.get(tuple(rc[0]))
        s_head = s[: start + 1]
        fit = (
            finite
            & (s_head >= s_head[-1] - 4.0 * cable_px)
            & (s_head <= s_head[-1] - 0.5 * cable_px)
        )
        if fit.sum() >= 3 and np.ptp(s_head[fit]) > 0:
            slope, offset = np.polyfit(s_head[fit], own[fit], 1)
        else:  # too little cable before it: hold the nearest disparity seen before
            if finite.any():
                near = float(own[np.flatnonzero(finite)[-1]])
            slope, offset = 0.0, near if near is not None else self._global
        if finite.any():
            d_head = np.interp(s_head, s_head[finite], own[finite])
        else:
            d_head = offset + slope * s_head
        d = np.r_[d_head, offset + slope * s[start + 1 :]]
        if len(d) >= 3 and self.smooth_px > 0:
            d = gaussian_filter1d(d, self.smooth_px, mode="nearest")
        if node is not None:
            d[0] = node
        if len(xy) >= 3:
            inner = gaussian_filter1d(xy, 2.0, axis=0, mode="nearest")
            xy = np.vstack([xy[:1], inner[1:-1], xy[-1:]])
        return backproject(xy[:, 0], xy[:, 1], d, self.calib)

    def tip_m(self, rc: NDArray[np.intp], z: float) -> float:
        """From the path's last pixel to where the cable ends, along its end direction (m).

        The direction is the mean over the last cable width of the path; the tip is where
        that ray leaves the mask, capped at twice the local radius (a ray that runs along
        the cable at a bend would otherwise overshoot).

        Parameters
        ----------
        rc : (N, 2) ndarray of intp
            An ordered pixel path ending at the leaf.
        z : float
            Depth of the tip (m), to turn pixels into metres.

        Returns
        -------
        float
            Metres.
        """
        end = rc[-1].astype(np.float64)
        radius = float(self.dist[rc[-1][0], rc[-1][1]])
        back = rc[max(0, len(rc) - 1 - max(3, round(2 * radius)))].astype(np.float64)
        u = end - back
        norm = float(np.hypot(u[0], u[1]))
        if norm == 0:
            return radius * z / self.calib.fx
        u /= norm
        h, w = self.dist.shape
        t = 0.0
        while t < 2 * radius + 1:
            r, c = np.rint(end + (t + 0.5) * u).astype(int)
            if not (0 <= r < h and 0 <= c < w) or self.dist[r, c] <= 0:
                break
            t += 0.5
        return min(t, 2 * radius) * z / self.calib.fx

    def length(self, rc: NDArray[np.intp]) -> float:
        """3D length of an ordered path along its smoothed points.

        Parameters
        ----------
        rc : (N, 2) ndarray of intp
            An ordered pixel path ``(row, col)``.

        Returns
        -------
        float
            Metres (:func:`perception.stereo.tree.polyline_length`).
        """
        return polyline_length(self.points(rc))

    def node_disparity(self, pixel: NDArray[np.intp]) -> float:
        """A node's disparity: as found for it, else its window's, else the harness's.

        Parameters
        ----------
        pixel : (2,) ndarray of intp
            The node's ``(row, col)``.

        Returns
        -------
        float
            Pixels.
        """
        key = (int(pixel[0]), int(pixel[1]))
        if key in self._node_disp:
            return self._node_disp[key]
        value = float(self._window_median(np.asarray([key], dtype=np.intp))[0])
        return value if np.isfinite(value) else self._global


def _nan_median_windows(
    values: NDArray[np.float32], rc: NDArray[np.intp], half: int
) -> NDArray[np.float64]:
    """Median of the finite values in the (2·half + 1)² window of each pixel; NaN if none.

    Sorting puts NaN last, so the median of the k finite values of a row is the mean of its
    ⌊(k − 1)/2⌋-th and ⌊k/2⌋-th sorted values (faster than ``np.nanmedian``).
    """
    h, w = values.shape
    off = np.arange(-half, half + 1)
    rr = np.clip(rc[:, 0, None, None] + off[None, :, None], 0, h - 1)
    cc = np.clip(rc[:, 1, None, None] + off[None, None, :], 0, w - 1)
    patch = np.sort(values[rr, cc].reshape(len(rc), -1), axis=1)
    k = np.isfinite(patch).sum(axis=1)
    rows = np.arange(len(rc))
    last = patch.shape[1] - 1
    lo = patch[rows, np.clip((k - 1) // 2, 0, last)].astype(np.float64)
    hi = patch[rows, np.clip(k // 2, 0, last)].astype(np.float64)
    out = 0.5 * (lo + hi)
    out[k == 0] = np.nan
    return out


def lifted_crossing(
    disparity: NDArray[np.float32],
    fg: NDArray[np.bool_],
    fx: float,
    table: NDArray[np.float64] | None = None,
) -> Confirm:
    """The depth's say on a crossing (:func:`perception.stereo.crossings.resolve_crossings`).

    Where one cable lies across another, the upper one is lifted by the lower one's diameter,
    so the crossing's centre is nearer than the arms around it; at a branch point of the
    harness every branch lies on the table. The say is how far the median disparity of the
    mask within half its widest arm of its centre exceeds the median along its arms (the runs
    just outside it), as a share of the thinnest arm's diameter in disparity there,
    ``d · width / fx`` (a diameter of ``width`` px at depth Z is ``width · Z / fx`` metres,
    and disparity changes by ``d² / (fx · B)`` per metre; the lower cable may be the thinner
    one); from :data:`LIFT_SHARE` on it bears a crossing out. A T (a cable ending on top of
    another) is asked with the path of its tip's climb instead of a centre, and its own cable
    further on as the run: the climb's core (a quarter of the thinnest width about the path)
    against it, as a share of the diameter of the cable under it. Where the disparity is
    invalid at half of those pixels or more, or along every arm, the depth cannot tell:
    ``None`` (for an X the mask's test then stands alone; a T is not resolved).

    Parameters
    ----------
    disparity : (H, W) ndarray of float32
        Pixels; NaN where invalid.
    fg : (H, W) ndarray of bool
        The harness mask.
    fx : float
        Focal length (px).
    table : (3,) ndarray of float64, optional
        The table plane's disparity ``a · col + b · row + c`` as ``(a, b, c)``
        (:func:`perception.stereo.shadows.table_plane`). Given, heights are compared above
        the table: on a tilted table the disparity changes by pixels over a few centimetres,
        and a T's tip lies on one side of the cable under it, so the raw disparity would
        compare it with the cable's far side, higher or lower by the table's slope.
    """
    h, w = fg.shape

    def relief(
        values: NDArray[np.floating], rows: NDArray[np.intp], cols: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        out = values.astype(np.float64)
        if table is None:
            return out
        return out - (table[0] * cols + table[1] * rows + table[2])

    def confirm(
        centre: NDArray[np.float64], runs: Sequence[NDArray[np.intp]], widths: Sequence[float]
    ) -> float | None:
        points = np.asarray(centre, dtype=np.float64).reshape(-1, 2)
        # an X's centre: the disc of half its widest arm; a T's climb: the core of its path
        radius = max(1.0, 0.5 * max(widths) if len(points) == 1 else 0.25 * min(widths))
        top, bottom = (
            max(0, int(points[:, 0].min() - radius)),
            min(h, int(points[:, 0].max() + radius) + 1),
        )
        left, right = (
            max(0, int(points[:, 1].min() - radius)),
            min(w, int(points[:, 1].max() + radius) + 1),
        )
        yy, xx = np.mgrid[top:bottom, left:right]
        near = np.zeros(yy.shape, dtype=bool)
        for r0, c0 in points:
            near |= (yy - r0) ** 2 + (xx - c0) ** 2 <= radius**2
        near &= fg[top:bottom, left:right]
        rows, cols = yy[near], xx[near]
        raw = disparity[rows, cols]
        valid = np.isfinite(raw)
        if 2 * int(valid.sum()) < raw.size:
            return None  # a crossing often hides its own disparity: nothing to tell by
        arms = np.concatenate([np.asarray(run, dtype=np.intp).reshape(-1, 2) for run in runs])
        along = relief(disparity[arms[:, 0], arms[:, 1]], arms[:, 0], arms[:, 1])
        along = along[np.isfinite(along)]
        if not valid.any() or along.size == 0:
            return None
        d_centre = float(np.median(raw[valid]))
        lift = float(np.median(relief(raw[valid], rows[valid], cols[valid])))
        lift -= float(np.median(along))
        return lift / (d_centre * min(widths) / fx)

    return confirm
