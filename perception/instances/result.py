"""What :func:`~perception.instances.segment_instances` returns: routes with their masks.

Plain frozen values, the same for both methods; the schema model of the observed graph is made
only when asked for (:attr:`Instances.graph`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from perception.dlo.pairing import Pairing
from perception.dlo.skeleton import Skeleton
from perception.instances.graph import observed_graph
from perception.instances.junctions import JunctionKind
from schemas.graph import ObservedGraphSpec

__all__ = ["Instances", "RouteInstance"]


@dataclass(frozen=True, slots=True)
class RouteInstance:
    """One DLO route found in an image.

    Attributes
    ----------
    pixels : (N, 2) ndarray of intp
        ``(row, col)``, ordered from one route end to the other (for a closed loop, round it);
        consecutive pixels are 8-neighbours, except where a path is met twice.
    mask : (H, W) ndarray of bool
        The route's pixels: drawn with the local cable width (``method="faithful"``,
        :mod:`perception.instances.faithful`) or taken from the mask itself (``"loom"``,
        :mod:`perception.instances.route_masks`).
    ends : tuple
        The route's two ends (:class:`~perception.dlo.skeleton.PathEnd`); ``()`` for a closed loop.
    intersections : tuple of int
        Indices in :attr:`Skeleton.intersections` of the intersections the route passes, in
        order (one may repeat).
    cost : float or None
        C_R of Eq. 11, where computed.
    closed : bool
        A closed loop.
    """

    pixels: NDArray[np.intp]
    mask: NDArray[np.bool_]
    ends: tuple[Any, ...]
    intersections: tuple[int, ...]
    cost: float | None
    closed: bool = False


@dataclass(frozen=True, slots=True)
class Instances:
    """Everything :func:`~perception.instances.segment_instances` found in one image.

    Attributes
    ----------
    routes : tuple of RouteInstance
    skeleton : Skeleton
    pairings : tuple of Pairing
        The End Pairs of each intersection, in :attr:`Skeleton.intersections` order.
    graph : ObservedGraphSpec
        The observed 2-D graph in pixels (``units="px"``, ``frame="image"``): nodes are the
        free ends (``e{path}_{side}``), the intersections (``i{k}``) and one node per closed
        loop (``l{path}``, a segment from it to itself), positions ``(x, y) = (col, row)``;
        segments (``p{path}``) are the skeleton paths with their pixel length, polyline,
        diameter (twice the median half-width) and ``truncated`` where a free end touches the
        image border.
    reason : str or None
        Why there are no routes, when there are none (``"empty mask"``, ``"no skeleton"``,
        ``"no route"``).
    junctions : tuple of {"crossing", "bifurcation"}
        What each intersection of :attr:`skeleton` was taken for, in its order: judged from
        the image with ``branched="auto"`` (:mod:`perception.instances.junctions`), every one
        a bifurcation with ``branched=True`` and a crossing with ``False``. Empty where no
        route was searched for (:attr:`reason` ``"empty mask"`` or ``"no skeleton"``).
    """

    routes: tuple[RouteInstance, ...]
    skeleton: Skeleton
    pairings: tuple[Pairing, ...]
    graph_spec: ObservedGraphSpec | None = field(default=None, repr=False, compare=False)
    reason: str | None = None
    junctions: tuple[JunctionKind, ...] = ()

    @property
    def branched(self) -> bool:
        """Whether any junction was taken for a bifurcation (the image shows a harness).

        Returns
        -------
        bool
            ``False`` for an image with no junction.
        """
        return "bifurcation" in self.junctions

    @property
    def crossings(self) -> int:
        """How many junctions were taken for crossings.

        Returns
        -------
        int
        """
        return self.junctions.count("crossing")

    @property
    def bifurcations(self) -> int:
        """How many junctions were taken for bifurcations.

        Returns
        -------
        int
        """
        return self.junctions.count("bifurcation")

    @property
    def graph(self) -> ObservedGraphSpec:
        """The observed 2-D graph, built from :attr:`skeleton` on first access.

        Built lazily because its polylines (every skeleton pixel as a list of floats) cost
        more than the route search on large images, and the routes do not need it.

        Returns
        -------
        ObservedGraphSpec
            :func:`~perception.instances.graph.observed_graph` of :attr:`skeleton`.
        """
        if self.graph_spec is None:
            object.__setattr__(self, "graph_spec", observed_graph(self.skeleton))
        assert self.graph_spec is not None
        return self.graph_spec
