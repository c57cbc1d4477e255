"""The designed cables identified among the scene's candidate routes (beyond [CVF-DLO]_).

[CVF-DLO]_ §IV-D counts 84 candidate routes on LABD, 14 of which match the 14 cables, and stops
there: choosing among the candidates needs more information. The design is that information.
:func:`identify` scores every (designed cable, candidate) pair by shape and terminals and
assigns one route per cable, one-to-one, with the Hungarian method
(:func:`scipy.optimize.linear_sum_assignment`) on

``cost = (1 − coverage) + (1 − precision) + min(terminal gap / 0.1 m, 1)``,

where *coverage* is the share of the designed centreline within ``tolerance`` (30 mm) of
the route, *precision* the share of the route within ``tolerance`` of the design, and the
terminal gap the mean distance from the two designed terminals to the route's two ends
(best pairing). A cable is identified when its route covers at least ``coverage_required``
(80 %) of it (and, by the assignment, no other cable has that route). Each cable gets a
deviation profile: along its design, the distance to the route, and the stretches where it
is beyond ``tolerance``; and the error of Fig. 8 (:func:`route_error`).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.scene.network import SceneNet
from perception.scene.path3d import STEP, resample
from schemas.scene import DesignedRoute

__all__ = ["COVERAGE_REQUIRED", "TOLERANCE", "Identification", "identify", "route_error"]

#: A designed cable is identified when its route lies within this distance (m) …
TOLERANCE: Final = 0.030
#: … of at least this share of its designed centreline.
COVERAGE_REQUIRED: Final = 0.80
#: Terminal gap (m) at which the terminal term of the identification cost saturates.
_TERMINAL_SCALE: Final = 0.10


@dataclass(frozen=True, slots=True)
class Identification:
    """The candidate route of one designed cable and how far it is from its design.

    Attributes
    ----------
    cable : str
        The designed cable's id.
    route : str or None
        The candidate route assigned to it (``None``: none left, or none near it).
    identified : bool
        The route covers at least ``coverage_required`` of the design.
    coverage : float
        Share of the designed centreline within ``tolerance`` of the route, in [0, 1].
    terminal_distance : tuple of float
        Distance (m) from each designed terminal to the route end it pairs with.
    error : (samples,) ndarray or None
        :func:`route_error` of the route (m).
    profile_s, profile_d : (K,) ndarray or None
        Along the design every 5 mm: arc length (m) and distance to the route (m).
    excursions : tuple of (float, float, float)
        ``(start, stop, max distance)`` (m) of each stretch beyond ``tolerance``.
    """

    cable: str
    route: str | None
    identified: bool
    coverage: float
    terminal_distance: tuple[float, ...]
    error: NDArray[np.float64] | None = field(compare=False)
    profile_s: NDArray[np.float64] | None = field(compare=False)
    profile_d: NDArray[np.float64] | None = field(compare=False)
    excursions: tuple[tuple[float, float, float], ...] = ()


def identify(
    net: SceneNet,
    designed: Sequence[DesignedRoute],
    *,
    tolerance: float = TOLERANCE,
    coverage_required: float = COVERAGE_REQUIRED,
    samples: int = 200,
) -> list[Identification]:
    """Assign one candidate route to each designed cable, one-to-one (see the module notes).

    Parameters
    ----------
    net : SceneNet
        The scene route network; its routes are the candidates.
    designed : sequence of DesignedRoute
        The designed cables (centrelines and terminals, m).
    tolerance : float
        Distance (m) within which a route point and a design point agree.
    coverage_required : float
        Share of the design the route must cover for the cable to be identified.
    samples : int
        Points along the route of :func:`route_error`.

    Returns
    -------
    list of Identification
        In the order of ``designed``; ``route`` is ``None`` where there are fewer candidates
        than cables.
    """
    from scipy.optimize import linear_sum_assignment

    if not designed:
        return []
    design = [(d.id, resample(np.asarray(d.polyline, float), STEP), d) for d in designed]
    routes = [(r, resample(r.polyline, STEP)) for r in net.routes]
    n_r = len(routes)
    cost, cover, term = _scores(design, [pts for _, pts in routes], tolerance)
    rows, cols = (
        linear_sum_assignment(cost[:, :n_r]) if n_r else (np.array([], int), np.array([], int))
    )
    chosen = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    out = []
    for i, (cid, dpts, d) in enumerate(design):
        pick = chosen.get(i)
        if pick is None or cost[i, pick] >= 10.0:
            out.append(Identification(cid, None, False, 0.0, (), None, None, None))
            continue
        route, rpts = routes[pick]
        cov = float(cover[i, pick])
        err = route_error(route.polyline, np.asarray(d.polyline, float), samples=samples)
        prof_s, prof_d = _profile(dpts, rpts)
        out.append(
            Identification(
                cid,
                route.id,
                cov >= coverage_required,
                cov,
                tuple(float(x) for x in term[i, pick] if np.isfinite(x)),
                err,
                prof_s,
                prof_d,
                _excursions(prof_s, prof_d, tolerance),
            )
        )
    return out


def route_error(
    route: NDArray[np.float64], design: NDArray[np.float64], *, samples: int = 200
) -> NDArray[np.float64]:
    """[CVF-DLO]_ Fig. 8's error of a route against its designed centreline.

    Parameters
    ----------
    route : (M, 3) ndarray
        The route's polyline (m).
    design : (K, 3) ndarray
        The designed centreline (m), resampled every 1 mm here.
    samples : int
        How many points are spread evenly along the route.

    Returns
    -------
    (samples,) ndarray
        Each point's distance to the nearest point of the design (m).
    """
    from scipy.spatial import cKDTree

    r = np.asarray(route, float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))]
    t = np.linspace(0.0, s[-1], samples)
    pts = np.stack([np.interp(t, s, r[:, k]) for k in range(3)], axis=1)
    return cKDTree(resample(design, 0.001)).query(pts)[0]


def _scores(
    design: Sequence[tuple[str, NDArray[np.float64], DesignedRoute]],
    routes: Sequence[NDArray[np.float64]],
    tolerance: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The assignment cost (10 where a route's box misses the design's), coverage and
    terminal gaps of every (cable, route) pair; routes and designs sampled every 5 mm."""
    from scipy.spatial import cKDTree

    n_c, n_r = len(design), len(routes)
    cost = np.full((n_c, max(n_r, 1)), 10.0)
    cover = np.zeros((n_c, max(n_r, 1)))
    term = np.full((n_c, max(n_r, 1), 2), np.inf)
    trees = [cKDTree(pts) for _, pts, _ in design]
    boxes = [(pts.min(0) - tolerance, pts.max(0) + tolerance) for _, pts, _ in design]
    for j, pts in enumerate(routes):
        rtree = cKDTree(pts)
        lo_r, hi_r = pts.min(0), pts.max(0)
        for i, (_, dpts, d) in enumerate(design):
            lo, hi = boxes[i]
            if np.any(hi < lo_r) or np.any(hi_r < lo):
                continue
            cov = float(np.mean(rtree.query(dpts, distance_upper_bound=tolerance)[0] <= tolerance))
            prec = float(
                np.mean(trees[i].query(pts, distance_upper_bound=tolerance)[0] <= tolerance)
            )
            gaps = _terminal_gaps(d, pts)
            gap = float(np.mean(gaps)) if len(gaps) else 0.0
            cover[i, j] = cov
            term[i, j, : len(gaps)] = gaps
            cost[i, j] = (1.0 - cov) + (1.0 - prec) + min(gap / _TERMINAL_SCALE, 1.0)
    return cost, cover, term


def _terminal_gaps(d: DesignedRoute, route: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each designed terminal to the route end it pairs with (best pairing)."""
    t = np.asarray(d.terminals, float).reshape(-1, 3)
    if len(t) == 0:
        return np.empty(0)
    ends = route[[0, -1]]
    dist = np.linalg.norm(t[:, None, :] - ends[None, :, :], axis=2)
    if len(t) == 1:
        return np.array([dist[0].min()])
    straight = dist[0, 0] + dist[1, 1]
    crossed = dist[0, 1] + dist[1, 0]
    return np.array([dist[0, 0], dist[1, 1]] if straight <= crossed else [dist[0, 1], dist[1, 0]])


def _profile(
    design: NDArray[np.float64], route: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Along the design: arc length of each point and its distance to the route."""
    from scipy.spatial import cKDTree

    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(design, axis=0), axis=1))]
    d = cKDTree(resample(route, 0.002)).query(design)[0]
    return s, d


def _excursions(
    s: NDArray[np.float64], d: NDArray[np.float64], tolerance: float
) -> tuple[tuple[float, float, float], ...]:
    """``(start, stop, max distance)`` of each stretch of a profile beyond ``tolerance``."""
    far = np.r_[False, d > tolerance, False].astype(np.int8)

    change = np.flatnonzero(np.diff(far))
    return tuple(
        (float(s[a]), float(s[b - 1]), float(d[a:b].max()))
        for a, b in zip(change[::2], change[1::2], strict=True)
    )
