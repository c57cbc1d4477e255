"""One image → DLO instances (routes) and the 2-D observed graph [CVF-DLO]_ §III-A, §III-C."""

from perception.instances.pipeline import (
    CROSSING_MERGE,
    LOOM_OPTIONS,
    METHODS,
    Instances,
    RouteInstance,
    cable_width,
    segment_instances,
)

__all__ = [
    "CROSSING_MERGE",
    "LOOM_OPTIONS",
    "METHODS",
    "Instances",
    "RouteInstance",
    "cable_width",
    "segment_instances",
]
