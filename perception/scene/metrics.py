"""Scene scores that do not reward identifying fewer cables, and the fit's reprojection error.

Two measures beside the identification (:mod:`perception.scene.identify`):

* :func:`all_cable_errors` — the route errors of *every* designed cable: its assigned route
  whether or not it is identified, and for a cable left without one the candidate nearest to
  it by the same measure (the median of :func:`~perception.scene.identify.route_error`). Pooled,
  they cannot improve by identifying fewer cables, as the errors of identified cables alone can.
* :func:`reprojection_errors` — for each fitted 3-D curve (a path3D of the network), its
  samples projected into every view that sees it, each at the pixel distance to the nearest
  skeleton path pixel of that view; the curve's error is the median over all those distances.
  It uses the masks and poses only, never the design. A curve seen by one view only was made
  from that view's rays and reprojects onto its paths by construction (≈ 0.4 px on LABD), so
  the median over curves says little where most of the scene is seen once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.scene.identify import Identification, route_error
from perception.scene.network import SceneNet
from schemas.scene import DesignedRoute

__all__ = ["SEEN", "all_cable_errors", "reprojection_errors"]

#: A view sees a curve when this share of the curve's samples lands in its image.
SEEN: Final = 0.5


def all_cable_errors(
    net: SceneNet,
    found: Sequence[Identification],
    designed: Sequence[DesignedRoute],
    *,
    samples: int = 200,
) -> dict[str, NDArray[np.float64]]:
    """Route errors (m) of every designed cable, identified or not.

    Parameters
    ----------
    net : SceneNet
        The network whose routes were the candidates.
    found : sequence of Identification
        :func:`~perception.scene.identify.identify`'s answer for ``designed``.
    designed : sequence of DesignedRoute
        The designed cables.
    samples : int
        Points along a route (as :func:`~perception.scene.identify.route_error`).

    Returns
    -------
    dict of cable id → (samples,) ndarray
        The assigned route's errors; for a cable without one, those of the candidate with the
        least median error. Cables are missing only when the network has no route at all.
    """
    by_route = {r.id: r for r in net.routes}
    lines = {d.id: np.asarray(d.polyline, float) for d in designed}
    out: dict[str, NDArray[np.float64]] = {}
    for c in found:
        design = lines[c.cable]
        if c.route is not None:
            out[c.cable] = route_error(by_route[c.route].polyline, design, samples=samples)
            continue
        candidates = [route_error(r.polyline, design, samples=samples) for r in net.routes]
        if candidates:
            out[c.cable] = min(candidates, key=lambda e: float(np.median(e)))
    return out


def reprojection_errors(net: SceneNet, *, seen: float = SEEN) -> dict[str, float]:
    """Median reprojection error (px) of each path3D into every view that sees it.

    A view *sees* a path3D when at least ``seen`` of its fitted curve's samples project in
    front of the camera and inside the image — whether or not the view contributed to it, so
    a curve that the other views' masks contradict is not scored by its own view alone
    (occlusion is not modelled: LABD's cables lie on the wall, in front of nothing). Each such
    sample counts at its distance to the nearest pixel of the view's skeleton paths; the
    path3D's error is the median over all its samples in all the views that see it.

    Parameters
    ----------
    net : SceneNet
        The scene route network (its views carry the cameras and skeletons).
    seen : float
        Share of the samples that must land in a view's image for the view to see the curve.

    Returns
    -------
    dict of path3D id → float
        Pixels; a path3D that no view with a skeleton sees is left out.
    """
    from scipy.spatial import cKDTree

    views = [
        (v.camera, cKDTree(np.concatenate([p.pixels for p in v.skeleton.paths]).astype(float)))
        for v in net.views
        if v.camera is not None and v.skeleton is not None and v.skeleton.paths
    ]
    out: dict[str, float] = {}
    for p in net.paths:
        dists = []
        for camera, tree in views:
            px, depth = camera.project(p.curve.samples)
            inside = (
                (depth > 0)
                & (px[:, 0] >= -0.5)
                & (px[:, 0] < camera.height - 0.5)
                & (px[:, 1] >= -0.5)
                & (px[:, 1] < camera.width - 0.5)
            )
            if len(inside) and inside.mean() >= seen:
                dists.append(tree.query(px[inside])[0])
        if dists:
            out[p.id] = float(np.median(np.concatenate(dists)))
    return out
