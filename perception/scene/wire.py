"""The scene pipeline's results as ``schemas.scene`` models: the one place they are converted.

The job API (``service.jobs.kinds.scene``) returns a :class:`~schemas.scene.SceneResult`; the
evaluation (``loom eval scene``) reads :func:`view_reports`. Both come from here, so that the
wire form of a path3D, a route or a cable's deviation is written once: :func:`to_schema` puts
together the network (views, path3Ds with their B-splines, ends, End Pairs, routes) and, with a
design, the identification.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from perception.scene.identify import TOLERANCE, Identification
from perception.scene.network import SceneNet
from perception.scene.path3d import resample
from schemas.scene import (
    BSpline,
    CableIdentification,
    CandidateRoute,
    DeviationProfile,
    Excursion,
    SceneEnd,
    SceneEndPair,
    SceneNetwork,
    SceneResult,
    ViewReport,
)
from schemas.scene import Path3D as Path3DModel

__all__ = ["to_schema", "view_reports"]


def view_reports(net: SceneNet) -> list[ViewReport]:
    """What became of each view, with why it was left out or stands alone.

    Parameters
    ----------
    net : SceneNet
        The scene route network.

    Returns
    -------
    list of ViewReport
        One per view, in the order of :attr:`SceneNet.views`; a view whose path3Ds overlap
        no other view's (in a scene of several usable views) says so in ``problem``.
    """
    merged_views = {v for p in net.paths if len(p.views) > 1 for v in p.views}
    usable = sum(1 for v in net.views if v.path3ds)
    reports = []
    for v in net.views:
        problem = v.problem
        if problem is None and v.path3ds and v.name not in merged_views and usable > 1:
            problem = "no overlap with another view: its path3Ds stand alone"
        reports.append(
            ViewReport(
                name=v.name,
                paths=len(v.skeleton.paths) if v.skeleton is not None else 0,
                path3ds=len(v.path3ds),
                hit_fraction=v.hits / v.pixels if v.pixels else 0.0,
                problem=problem,
            )
        )
    return reports


def to_schema(
    net: SceneNet,
    identification: Sequence[Identification] | None,
    *,
    surface: str,
    tolerance: float = TOLERANCE,
) -> SceneResult:
    """The network (and identification) as ``schemas.scene`` models.

    Parameters
    ----------
    net : SceneNet
        The scene route network.
    identification : sequence of Identification, optional
        The designed cables' routes (:func:`~perception.scene.identify.identify`); ``None``
        without a design.
    surface : str
        The label of the laying surfaces used (``"none"`` when triangulated).
    tolerance : float
        The tolerance the identification used (m), reported with each deviation profile.

    Returns
    -------
    SceneResult
        ``network``, and with an identification ``identification``, ``cables_designed`` and
        ``cables_identified``.
    """
    network = SceneNetwork(
        views=view_reports(net),
        surface=surface,
        path3ds=_path3ds(net),
        ends=_ends(net),
        end_pairs=[
            SceneEndPair(a=a, b=b, cost=c, views=list(v))
            for (a, b), (c, v) in net.connections.items()
        ],
        routes=_routes(net),
        truncated=net.truncated,
    )
    if identification is None:
        return SceneResult(network=network)
    cables = [_cable(c, tolerance) for c in identification]
    return SceneResult(
        network=network,
        identification=cables,
        cables_designed=len(cables),
        cables_identified=sum(c.identified for c in cables),
    )


def _ends(net: SceneNet) -> list[SceneEnd]:
    """Both ends of every path3D: where, whether free, which views' path ends they hold."""
    ends = []
    for p in net.paths:
        for side in (0, 1):
            eid = f"{p.id}:{side}"
            pos = p.curve.samples[0 if side == 0 else -1]
            ends.append(
                SceneEnd(
                    id=eid,
                    path=p.id,
                    side=side,
                    position=_pt(pos),
                    free=eid in net.free,
                    views=list(net.end_views.get(eid, ())),
                )
            )
    return ends


def _path3ds(net: SceneNet) -> list[Path3DModel]:
    """Every path3D with its curve's samples and B-spline (degree, knots, control points)."""
    return [
        Path3DModel(
            id=p.id,
            views=list(p.views),
            length=p.curve.length,
            polyline=[_pt(x) for x in p.curve.samples],
            spline=BSpline(
                degree=int(p.curve.spline.k),
                knots=[float(x) for x in p.curve.spline.t],
                control_points=[_pt(x) for x in p.curve.spline.c],
            ),
            ends=[f"{p.id}:0", f"{p.id}:1"],
        )
        for p in net.paths
    ]


def _routes(net: SceneNet) -> list[CandidateRoute]:
    """Every candidate route, its polyline resampled every 10 mm."""
    return [
        CandidateRoute(
            id=r.id,
            ends=list(r.ends),
            paths=list(r.paths),
            reversed=list(r.reversed),
            length=r.length,
            polyline=[_pt(x) for x in resample(r.polyline, 0.01)],
        )
        for r in net.routes
    ]


def _cable(c: Identification, tolerance: float) -> CableIdentification:
    """One designed cable's identification, its deviation profile thinned to ≤ ~400 points."""
    profile = None
    if c.profile_s is not None and c.profile_d is not None:
        every = max(1, len(c.profile_s) // 400)
        profile = DeviationProfile(
            s=[float(x) for x in c.profile_s[::every]],
            distance=[float(x) for x in c.profile_d[::every]],
            tolerance=tolerance,
            excursions=[Excursion(start=a, stop=b, max_distance=m) for a, b, m in c.excursions],
        )
    return CableIdentification(
        cable=c.cable,
        route=c.route,
        identified=c.identified,
        coverage=c.coverage,
        terminal_distance=list(c.terminal_distance),
        error_median=float(np.median(c.error)) if c.error is not None else None,
        error_p90=float(np.percentile(c.error, 90)) if c.error is not None else None,
        deviation=profile,
    )


def _pt(x: NDArray[np.float64]) -> list[float]:
    """A point as a JSON-ready ``[x, y, z]``."""
    return [float(x[0]), float(x[1]), float(x[2])]
