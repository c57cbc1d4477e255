"""Many views with camera poses → the scene route network → designed cables [CVF-DLO]_ §III-B,
§III-C, §IV-D.

One call runs it all: :func:`run_scene` (in ``pipeline``). The modules, in the order the data
goes through them:

==================  ==========================================================================
``camera``          pose-aware pinhole cameras, HoloLens / Unity pose files (LABD): the rays of
                    §III-B "based on camera pose"
``surfaces``        the cable-laying surfaces as one ray caster (meshes, primitives, design
                    ribbons): §III-B's "collider surfaces"
``design_routes``   LABD's designed cables (tube meshes → ordered centrelines), for the ribbons
                    and the identification of §IV-D
``path3d``          :class:`Path3D`, the B-spline fit of Eq. 9, resampling and arc-length
                    location shared by the steps below
``projection``      one view's skeleton paths projected onto the surfaces: §III-B's path3Ds
``triangulation``   path3Ds from two or more views where there is no surface, or refining
                    approximate ones (beyond [CVF-DLO]_)
``merge``           path3Ds of overlapping views merged: Eq. 10, Fig. 4b
``carry``           End Pairs carried onto the merged path3Ds, split at junctions seen across:
                    the end of §III-B
``network``         per-view extraction (§III-A) and the scene route network: Algorithm 1 of
                    §III-C over the whole scene
``identify``        the designed cables assigned among the candidate routes, route errors as
                    Fig. 8, deviation profiles (beyond [CVF-DLO]_, on §IV-D's experiment)
``metrics``         every designed cable's route error (identified or not) and the reprojection
                    error of the path3Ds into the views that see them
``pipeline``        :func:`run_scene`: all of the above in one call
``wire``            the results as ``schemas.scene`` models (the one place they are converted)
``plot``            a picture of designed and estimated routes (PNG)
==================  ==========================================================================

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from perception.scene.camera import InvalidPose, PinholeCamera, holo_camera, read_holo_pose
from perception.scene.design_routes import InvalidDesignRoute, read_design_dir, read_labd_cable
from perception.scene.identify import (
    COVERAGE_REQUIRED,
    TOLERANCE,
    Identification,
    identify,
    route_error,
)
from perception.scene.network import (
    SceneError,
    SceneNet,
    SceneRoute,
    SceneView,
    ViewResult,
    build_network,
    extract_view,
    failed_view,
    triangulate_views,
)
from perception.scene.path3d import Path3D
from perception.scene.pipeline import run_scene
from perception.scene.plot import scene_png
from perception.scene.surfaces import (
    InvalidSurface,
    Mesh,
    Surfaces,
    cylinder_mesh,
    labd_cylinder,
    plane_mesh,
    read_mesh,
    ribbons,
)
from perception.scene.triangulation import TriangulationParams
from perception.scene.wire import to_schema, view_reports

__all__ = [
    "COVERAGE_REQUIRED",
    "TOLERANCE",
    "Identification",
    "InvalidDesignRoute",
    "InvalidPose",
    "InvalidSurface",
    "Mesh",
    "Path3D",
    "PinholeCamera",
    "SceneError",
    "SceneNet",
    "SceneRoute",
    "SceneView",
    "Surfaces",
    "TriangulationParams",
    "ViewResult",
    "build_network",
    "cylinder_mesh",
    "extract_view",
    "failed_view",
    "holo_camera",
    "identify",
    "labd_cylinder",
    "plane_mesh",
    "read_design_dir",
    "read_holo_pose",
    "read_labd_cable",
    "read_mesh",
    "ribbons",
    "route_error",
    "run_scene",
    "scene_png",
    "to_schema",
    "triangulate_views",
    "view_reports",
]
