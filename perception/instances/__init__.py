"""One image → DLO routes and the 2-D observed graph: [CVF-DLO]_ §III-A, §III-C.

:func:`segment_instances` (``segment``) checks the input, cleans the mask (``prepare``) and runs
the method named by ``method=`` from a table, with that method's options dataclass
(``options``):

================  =============================================================================
``faithful``      the paper's pipeline as published: skeleton (Eq. 1), greedy End Pairs
                  (Eqs. 2–8, Fig. 3), the route search (Algorithm 1), selection by C_R (Eq. 11)
                  and distance-based route masks
``loom``          Loom's method (the default): the same frame with the steps below
``junctions``     each junction a crossing or a bifurcation, judged from the image
                  (``branched="auto"``, the default), with the crossings thinning split merged
``cleanup``       spurs and false junctions resolved, gaps of the mask bridged
``end_matching``  End Pairs by minimum-cost matching with a turn limit (Eqs. 4–7)
``routes``        End Pairs → the route graph → routes, their C_R (Eq. 11) and centrelines,
                  shared by both methods
``route_masks``   route masks taken from the mask itself: each pixel to its nearest element
``fork_lanes``    near a fork, each route keeps its own side of the shared trunk
``graph``         the 2-D observed graph (:class:`~schemas.graph.ObservedGraphSpec`), the one
                  conversion to schema models
``result``        :class:`Instances` and :class:`RouteInstance`
================  =============================================================================

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from perception.instances.junctions import JUNCTION_KINDS, JunctionKind
from perception.instances.options import (
    CROSSING_MERGE,
    LOOM_OPTIONS,
    FaithfulOptions,
    LoomOptions,
    Method,
)
from perception.instances.prepare import cable_width
from perception.instances.result import Instances, RouteInstance
from perception.instances.segment import METHODS, segment_instances

__all__ = [
    "CROSSING_MERGE",
    "JUNCTION_KINDS",
    "LOOM_OPTIONS",
    "METHODS",
    "FaithfulOptions",
    "Instances",
    "JunctionKind",
    "LoomOptions",
    "Method",
    "RouteInstance",
    "cable_width",
    "segment_instances",
]
