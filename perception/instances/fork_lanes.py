"""Lanes near a fork: where cables part, each owns its own side of the path they shared.

Route masks give a path shared by several routes wholly to each
(:mod:`perception.instances.route_masks`): right where the cables lie stacked or wrapped, wrong just
before a fork, where they lie side by side and each cable's pixels are on the side its branch leaves
to. So near each junction end of a path shared by several routes, where some branches leave to its
left and others to its right, each of those routes gives up the pixels well on the other side of the
path's centreline (a route whose branch point lies exactly on the centreline keeps them all).
Farther along the path nothing changes: there the cables may be stacked, twisted or taped, and the
ground truth of the BWH images gives the trunk to every route through it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Hashable, Sequence

import numpy as np
from numpy.typing import NDArray

from graphs.routes import Route
from perception.dlo.skeleton import PathEnd, Skeleton

__all__ = ["split_fork_lanes"]


def split_fork_lanes(
    skeleton: Skeleton,
    routes: Sequence[Route],
    masks: Sequence[NDArray[np.bool_]],
    element_pixels: Callable[[int], NDArray[np.intp]],
    width: float,
    *,
    reach: float = 2.0,
    margin: float = 0.25,
    lookahead: float = 3.0,
    at: Collection[int] | None = None,
) -> list[NDArray[np.bool_]]:
    """The route masks with each fork's lanes given to their own routes (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton
    routes : sequence of Route
        The kept routes (paths are :attr:`Path.index` values, ends :class:`PathEnd`).
    masks : sequence of (H, W) bool arrays
        Each route's mask, in ``routes`` order. Not modified.
    element_pixels : callable
        ``(N, 2)`` ``(row, col)`` of the pixels of one path's element of the route masks.
    width : float
        The cable width (px); the lengths below are in widths.
    reach : float, optional
        How far along the shared path from the junction the lanes are split.
    margin : float, optional
        A route keeps pixels up to this far on the other side of the centreline.
    lookahead : float, optional
        How far along its branch a route is followed to see which side it leaves to.
    at : collection of int, optional
        The junctions (indices in :attr:`Skeleton.intersections`) that are forks; ``None``:
        every junction. Elsewhere (a crossing) nothing is split.

    Returns
    -------
    list of (H, W) bool arrays
    """
    out = list(masks)
    if width <= 0:
        return out
    on: dict[int, list[int]] = {}
    for k, route in enumerate(routes):
        for p in set(route.paths):
            on.setdefault(int(p), []).append(k)  # type: ignore[call-overload]
    span = max(2, round(width / 2))
    for index, users in on.items():
        path = skeleton.paths[index]
        if len(users) < 2 or path.closed or len(path) < 3:
            continue
        if any(routes[k].closed or list(routes[k].paths).count(index) != 1 for k in users):
            continue
        pixels: NDArray[np.intp] | None = None
        for end in path.ends:
            if end.intersection is None or (at is not None and end.intersection not in at):
                continue
            run = path.pixels if end.side == 0 else path.pixels[::-1]  # from the junction on
            run = run[: max(3, round((reach + 1.0) * width))]
            into = _tangent(run, np.array([0]), max(span, round(lookahead * width / 3)))[0]
            sides = [
                _side(skeleton, routes[k], index, end, run[0], into, lookahead * width)
                for k in users
            ]
            if not (1 in sides and -1 in sides):
                continue
            if pixels is None:
                pixels = element_pixels(index)
            half = float(skeleton.distance[run[:, 0], run[:, 1]].max())  # local half-width
            pts = _near(pixels, run[0], reach * width + half + 1.0)
            if pts.shape[0] == 0:
                continue
            nearest = _nearest(pts, run)
            offset = _cross(_tangent(run, nearest, span), (pts - run[nearest]).astype(np.float64))
            zone = nearest < reach * width
            for k, side in zip(users, sides, strict=True):
                if side == 0:
                    continue  # goes straight on: keeps the whole width
                drop = zone & (offset * side < -margin * width)
                if drop.any():
                    if out[k] is masks[k]:
                        out[k] = masks[k].copy()
                    out[k][pts[drop, 0], pts[drop, 1]] = False
    return out


def _near(pixels: NDArray[np.intp], centre: NDArray[np.intp], radius: float) -> NDArray[np.intp]:
    """The pixels within ``radius`` of ``centre``."""
    d2 = ((pixels - centre) ** 2).sum(axis=1)
    return pixels[d2 <= radius * radius]


def _nearest(pts: NDArray[np.intp], run: NDArray[np.intp]) -> NDArray[np.intp]:
    """Index in ``run`` of the pixel nearest to each of ``pts`` (both short: brute force)."""
    p = pts.astype(np.float32)
    r = run.astype(np.float32)
    d2 = (p[:, :1] - r[None, :, 0]) ** 2 + (p[:, 1:] - r[None, :, 1]) ** 2
    return np.asarray(d2.argmin(axis=1), dtype=np.intp)


def _cross(t: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """z of the cross product of ``(row, col)`` vectors: its sign is the side of ``v``."""
    return np.asarray(t[..., 0] * v[..., 1] - t[..., 1] * v[..., 0])


def _tangent(run: NDArray[np.intp], at: NDArray[np.intp], span: int) -> NDArray[np.float64]:
    """Unit tangent along ``run`` (first → last pixel) at indices ``at``, over ``±span``."""
    lo = np.clip(at - span, 0, len(run) - 1)
    hi = np.clip(at + span, 0, len(run) - 1)
    t = (run[hi] - run[lo]).astype(np.float64)
    return t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-9)


def _side(
    skeleton: Skeleton,
    route: Route,
    index: int,
    end: PathEnd,
    origin: NDArray[np.intp],
    into: NDArray[np.float64],
    ahead: float,
) -> int:
    """Which side of the line ``origin + s·into`` (+1, −1; 0 unknown) ``route`` leaves to.

    The route is followed through the junction at ``end`` of path ``index`` to the path it
    takes next; the point ``ahead`` pixels along that path gives the side.
    """
    ends: tuple[Hashable, ...] = route.ends
    k = list(route.paths).index(index)
    here = ends.index(end, 2 * k, 2 * k + 2)
    beyond = here + 1 if here == 2 * k + 1 else here - 1  # the next route end, past the junction
    if beyond < 0 or beyond >= len(ends):
        return 0
    nxt = ends[beyond]
    assert isinstance(nxt, PathEnd)
    branch = skeleton.paths[nxt.path].pixels
    if nxt.side == 1:
        branch = branch[::-1]
    point = branch[min(int(ahead), len(branch) - 1)]
    return int(np.sign(_cross(into, (point - origin).astype(np.float64))))
