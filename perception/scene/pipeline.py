"""The scene pipeline in one call: views → scene route network → designed cables identified.

[CVF-DLO]_ §III-B and §III-C over many posed views, and the LABD experiment of §IV-D:
:func:`run_scene` extracts every view (:func:`~perception.scene.network.extract_view`),
projects its paths onto the laying surfaces or triangulates them across views
(:func:`~perception.scene.network.triangulate_views`), builds the network
(:func:`~perception.scene.network.build_network`) and, given a design, identifies the
cables (:func:`~perception.scene.identify.identify`). It is the one function that sees both the
network and the design, which is why it lives apart from both.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Sequence

from perception.image.masks import clean_mask
from perception.scene.identify import Identification, identify
from perception.scene.network import (
    SceneNet,
    SceneView,
    ViewResult,
    build_network,
    extract_view,
    triangulate_views,
)
from perception.scene.path3d import EPSILON
from perception.scene.surfaces import Surfaces
from schemas.scene import DesignedRoute

__all__ = ["run_scene"]


def run_scene(
    views: Sequence[SceneView | ViewResult],
    surfaces: Surfaces | None,
    *,
    designed: Sequence[DesignedRoute] | None = None,
    eps: float = EPSILON,
    refine: bool = True,
) -> tuple[SceneNet, list[Identification] | None]:
    """Views → scene route network → (with a design) the cables identified.

    ``views`` may mix inputs (:class:`~perception.scene.network.SceneView`) and views that
    already failed (:func:`~perception.scene.network.failed_view`): those are reported, and
    the rest of the scene is still processed. ``surfaces=None`` triangulates across views
    instead of projecting (``--surface none``). Opaque surfaces (primitives, scans:
    approximations of where cables lie) are refined by triangulation where ``refine``; design
    ribbons, which lie on the designed centrelines, are projected onto alone.

    Parameters
    ----------
    views : sequence of SceneView or ViewResult
        The scene's views: images, masks and posed cameras, or views that failed to load.
    surfaces : Surfaces or None
        The cable-laying surfaces; ``None``: triangulate across views.
    designed : sequence of DesignedRoute, optional
        The designed cables to identify; ``None`` (or empty): the network alone.
    eps : float
        Adjacency distance ε of [CVF-DLO]_ Eq. 10 (m) for merging path3Ds.
    refine : bool
        Refine opaque surfaces' projections by triangulation across views.

    Returns
    -------
    net : SceneNet
        The views, path3Ds, End Pairs and candidate routes.
    identification : list of Identification or None
        One per designed cable, in their order; ``None`` without a design.

    Raises
    ------
    SceneError
        No view gave a path3D.

    Examples
    --------
    One camera 1 m in front of a wall, seeing a straight cable 60 cm long:

    >>> import numpy as np
    >>> from perception.scene import PinholeCamera, SceneView, Surfaces, plane_mesh
    >>> from schemas.scene import DesignedRoute
    >>> K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])
    >>> camera = PinholeCamera(K, np.eye(4), 320, 240)  # at the origin, looking along +z
    >>> mask = np.zeros((240, 320), bool)
    >>> mask[118:123, 40:280] = True  # 240 px at f = 400 px and 1 m: 0.6 m
    >>> image = np.where(mask[:, :, None], 255, 0).astype(np.uint8)
    >>> wall = Surfaces((plane_mesh((0, 0, 1), (0, 0, -1)),), label="wall")
    >>> cable = DesignedRoute(id="c0", polyline=[[-0.3, 0, 1], [0.3, 0, 1]])
    >>> net, found = run_scene([SceneView("v0", image, mask, camera)], wall, designed=[cable])
    >>> len(net.paths), len(net.routes), round(net.routes[0].length, 2)
    (1, 1, 0.59)
    >>> found[0].route, found[0].identified
    ('r0', True)
    """
    across = surfaces is None or (refine and surfaces.opaque)
    results = [
        v
        if isinstance(v, ViewResult)
        else extract_view(v.name, v.image, v.mask, v.camera, None if across else surfaces)
        for v in views
    ]
    if across:
        masks = {v.name: clean_mask(v.mask) for v in views if isinstance(v, SceneView)}
        results = triangulate_views(results, masks, surfaces)
    net = build_network(results, eps=eps)
    return net, (identify(net, designed) if designed else None)
