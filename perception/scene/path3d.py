"""path3Ds: the one representation of a cable stretch in 3-D that every scene step shares.

[CVF-DLO]_ §III-B calls the surface hits of one skeleton path its *path3D* and fits each with
a quasi-uniform cubic B-spline (Eq. 9) before merging across views. Projection
(:mod:`perception.scene.projection`), triangulation (:mod:`perception.scene.triangulation`),
merging (:mod:`perception.scene.merge`) and the network (:mod:`perception.scene.network`) all
make, read or split the same :class:`Path3D`, so it lives here with what it is built from:

* :func:`fit_bspline`: a quasi-uniform (clamped, uniform interior knots) cubic B-spline with
  ``m + 1`` control points, ``m = max(round(N / 100), 6)`` for ``N`` points
  (:func:`control_count`, [CVF-DLO]_ Eq. 9), by least squares over the chord-length
  parameter (:func:`scipy.interpolate.make_lsq_spline`), sampled every :data:`STEP`;
* :func:`resample` and :func:`locate`: polylines at an even step, and the arc length of the
  nearest point of a polyline, with which merged path3Ds place their members' points and
  carried path ends;
* :class:`CarriedEnd`: a view's path end riding on a path3D, so that the End Pairs of every
  view can be moved onto the merged path3Ds.

The two lengths every step agrees on are here too: :data:`STEP`, the discretisation of the
curves, and :data:`EPSILON`, the adjacency distance ε of [CVF-DLO]_ Eq. 10.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EPSILON",
    "STEP",
    "CarriedEnd",
    "Curve",
    "EndKey",
    "Path3D",
    "control_count",
    "fit_bspline",
    "locate",
    "resample",
]

#: ε of [CVF-DLO]_ Eq. 10 (m): path3Ds closer than this are adjacent.
EPSILON: Final = 0.015
#: Discretisation step of the curves (m).
STEP: Final = 0.005

#: A path end of one view: ``(view, path index, side)``.
EndKey = tuple[str, int, int]


@dataclass(frozen=True, slots=True, eq=False)
class Curve:
    """A fitted B-spline and its samples every :data:`STEP` along the arc.

    Attributes
    ----------
    spline : scipy.interpolate.BSpline
        ``C(u)`` for ``u`` in ``[0, 1]``; 3-D values.
    samples : (K, 3) ndarray
        Points every ``step`` of arc length, both ends included.
    length : float
        Arc length (m).
    """

    spline: Any
    samples: NDArray[np.float64]
    length: float


@dataclass(frozen=True, slots=True)
class CarriedEnd:
    """A view's path end carried onto a path3D.

    ``s`` is where it sits (arc length along the path3D's reference, m); ``inward`` is +1
    where the member path lies at larger ``s`` than the end, −1 where at smaller ``s``.
    """

    key: EndKey
    s: float
    inward: int
    point: tuple[float, float, float]


@dataclass(frozen=True, slots=True, eq=False)
class Path3D:
    """A cable stretch on the laying surfaces, seen in one view or merged from several.

    Attributes
    ----------
    id : str
    views : tuple of str
        The views whose paths it holds.
    points : (N, 3) ndarray
        The projected points, ordered along the stretch.
    s : (N,) ndarray
        Arc length of each point along :attr:`reference` (non-decreasing).
    reference : (R, 3) ndarray
        The polyline ``s`` is measured on (the points themselves for a single view).
    curve : Curve
    carried : tuple of CarriedEnd
        The path ends of the views that lie on this path3D.
    members : tuple of str
        Ids of the single-view path3Ds merged into it (itself for a single view).
    refined : (N, 3) ndarray, optional
        Where triangulation across views corrected the surface hits
        (:func:`~perception.scene.triangulation.triangulated_path3ds` with surfaces): each
        point moved along its ray to the cable; ``None`` when nothing was triangulated.
    anchored : (N,) ndarray of bool, optional
        Which refined points were triangulated themselves (the others carry the offset of
        the nearest triangulated ones).
    """

    id: str
    views: tuple[str, ...]
    points: NDArray[np.float64]
    s: NDArray[np.float64]
    reference: NDArray[np.float64]
    curve: Curve
    carried: tuple[CarriedEnd, ...]
    members: tuple[str, ...]
    refined: NDArray[np.float64] | None = None
    anchored: NDArray[np.bool_] | None = None

    def subset(self, sel: NDArray[np.bool_]) -> tuple[Any, Any]:
        """``refined`` and ``anchored`` of some of the points (``None`` stays ``None``).

        Parameters
        ----------
        sel : (N,) ndarray of bool
            Which of :attr:`points` to keep.

        Returns
        -------
        refined : (M, 3) ndarray or None
        anchored : (M,) ndarray of bool or None
        """
        if self.refined is None or self.anchored is None:
            return None, None
        return self.refined[sel], self.anchored[sel]

    @property
    def length(self) -> float:
        """Reference length: the ``s`` range the ends are placed on.

        Returns
        -------
        float
            Metres; 0 for a path3D without points.
        """
        return float(self.s[-1] - self.s[0]) if len(self.s) else 0.0


def control_count(n_points: int) -> int:
    """How many control points the B-spline of a path gets ([CVF-DLO]_ Eq. 9).

    Parameters
    ----------
    n_points : int
        ``N``, the number of path points.

    Returns
    -------
    int
        ``m + 1`` with ``m = max(round(N / 100), 6)``.

    Examples
    --------
    >>> control_count(250), control_count(1260)
    (7, 14)
    """
    return max(round(n_points / 100), 6) + 1


def fit_bspline(
    points: ArrayLike,
    *,
    parameter: ArrayLike | None = None,
    controls: int | None = None,
    step: float = STEP,
) -> Curve:
    """Least-squares quasi-uniform cubic B-spline through ordered points ([CVF-DLO]_ Eq. 9).

    Parameters
    ----------
    points : (N, 3) array_like
        Ordered points, N ≥ 2.
    parameter : (N,) array_like, optional
        Non-decreasing curve parameter of each point (default: chord length).
    controls : int, optional
        Number of control points (default :func:`control_count` of N), reduced where too
        few distinct parameters support it; fewer than 4 distinct parameters give a
        polyline of degree 1.
    step : float
        Sampling step of :attr:`Curve.samples` (m).

    Returns
    -------
    Curve
        The spline on ``u`` in ``[0, 1]``, its samples and its arc length.

    Raises
    ------
    ValueError
        Fewer than two points, or a parameter of another length or decreasing.
    """
    from scipy.interpolate import make_lsq_spline

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        raise ValueError(f"a curve needs at least two points, got {len(p)}")
    if parameter is None:
        u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    else:
        u = np.asarray(parameter, dtype=np.float64).reshape(-1)
        if len(u) != len(p) or np.any(np.diff(u) < 0):
            raise ValueError("parameter must be non-decreasing, one value per point")
    span = u[-1] - u[0]
    if span <= 0:
        raise ValueError("the points do not spread along the curve (zero length)")
    x = (u - u[0]) / span
    distinct = len(np.unique(np.round(x, 9)))
    n = min(controls or control_count(len(p)), distinct)
    degree = 3 if n >= 4 else 1
    n = max(n, degree + 1)
    spline = None
    while spline is None:
        knots = np.r_[
            np.zeros(degree + 1), np.linspace(0, 1, n - degree + 1)[1:-1], np.ones(degree + 1)
        ]
        try:
            spline = make_lsq_spline(x, p, knots, k=degree)
            if not np.all(np.isfinite(spline.c)):
                spline = None
                raise ValueError("singular least-squares system")
        except (ValueError, np.linalg.LinAlgError):  # Schoenberg–Whitney fails: coarser
            if n <= degree + 1:
                if degree == 1:
                    raise
                degree, n = 1, 2
            else:
                n = max(degree + 1, n // 2)
    samples, length = _sample(spline, step)
    return Curve(spline, samples, length)


def resample(polyline: ArrayLike, step: float) -> NDArray[np.float64]:
    """Points every ``step`` of arc length along a polyline (both ends kept).

    Parameters
    ----------
    polyline : (M, 3) array_like
        Ordered points (m).
    step : float
        Spacing (m); the last interval is shortened to end on the last point.

    Returns
    -------
    (K, 3) ndarray
        ``K = ceil(length / step) + 1``; a copy of the input for fewer than two points,
        its first point for a polyline of zero length.

    Examples
    --------
    >>> resample([[0, 0, 0], [0.01, 0, 0]], 0.004)[:, 0].round(4).tolist()
    [0.0, 0.0033, 0.0067, 0.01]
    """
    p = np.asarray(polyline, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        return p.copy()
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    if s[-1] <= 0:
        return p[:1].copy()
    n = max(math.ceil(s[-1] / step), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], axis=1)


def locate(
    polyline: ArrayLike, points: ArrayLike, *, step: float = 0.002
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Arc length of the nearest point of ``polyline`` to each point, and the distance.

    The polyline is resampled every ``step`` (m) and searched with a KD-tree, so ``s`` and
    the distance are within ``step / 2`` of exact.

    Parameters
    ----------
    polyline : (M, 3) array_like
        The line arc length is measured on (m).
    points : (N, 3) or (3,) array_like
        Points to place on it (m).
    step : float
        Resampling step of the search (m).

    Returns
    -------
    s : (N,) ndarray
        Arc length of each point's nearest point of the polyline (m, from its first point).
    distance : (N,) ndarray
        Distance to it (m).
    """
    from scipy.spatial import cKDTree

    dense = resample(polyline, step)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    d, i = cKDTree(dense).query(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    return s[i], d


def _sample(spline: Any, step: float) -> tuple[NDArray[np.float64], float]:
    """Points every ``step`` of arc length along a spline on [0, 1]."""
    dense_u = np.linspace(0.0, 1.0, 1024)
    dense = spline(dense_u)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    length = float(s[-1])
    if length <= 0:
        return dense[:1], 0.0
    k = max(math.ceil(length / step), 1)
    u = np.interp(np.linspace(0.0, length, k + 1), s, dense_u)
    return spline(u), length
