"""The undirected observed graph G of [Topo23]_, checked and in matcher units.

Lengths of ``m`` and ``mm`` graphs are converted to metres; ``px`` graphs keep
pixels (the matcher fits one scale factor, px per metre). The matcher needs a
tree: a cycle in what the camera saw (a crossing that was not resolved) is an
error naming the graph, not a silent wrong answer.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from graphs.json_input import decode_json
from graphs.structure import Edge, check_structure, count_cycles, total_length
from schemas.errors import InvalidGraph, MalformedGraph
from schemas.graph import GRAPH_UNITS, ObservedGraphSpec
from schemas.validation import validate_as

__all__ = ["ObservedEdge", "ObservedGraph", "build_observed", "parse_observed"]


@dataclass(frozen=True, slots=True)
class ObservedEdge:
    """An observed segment; ``length`` and ``length_std`` (the measurement's standard
    deviation, where perception gives one) in metres, or pixels for ``px`` graphs."""

    id: str
    a: str
    b: str
    length: float
    diameter: float | None = None
    color: str | None = None
    truncated: bool = False
    features: Mapping[str, Any] = field(default_factory=dict)
    length_std: float | None = None

    def other(self, node: str) -> str:
        """The other end of the segment.

        Parameters
        ----------
        node : str
            One end, ``a`` or ``b``.

        Returns
        -------
        str
            The end that is not ``node``.
        """
        return self.b if node == self.a else self.a


@dataclass(frozen=True, slots=True)
class ObservedGraph:
    """G: nodes, segments and, per node, the ids of its segments."""

    units: str  # "m" or "px"
    nodes: tuple[str, ...]
    segments: tuple[ObservedEdge, ...]
    incident: Mapping[str, tuple[str, ...]]
    by_id: Mapping[str, ObservedEdge]

    def degree(self, node: str) -> int:
        """Number of segments at a node.

        Parameters
        ----------
        node : str
            A node id of the graph.

        Returns
        -------
        int
            The node's degree.
        """
        return len(self.incident[node])

    def edge(self, segment_id: str) -> ObservedEdge:
        """The segment with this id.

        Parameters
        ----------
        segment_id : str
            An observed segment id.

        Returns
        -------
        ObservedEdge
            The segment (``KeyError`` for an unknown id).
        """
        return self.by_id[segment_id]

    @property
    def leaves(self) -> tuple[str, ...]:
        """The ends of the graph.

        Returns
        -------
        tuple of str
            The nodes of degree 1, in node order.
        """
        return tuple(n for n in self.nodes if len(self.incident[n]) == 1)


def build_observed(spec: ObservedGraphSpec) -> ObservedGraph:
    """Check an observed graph and convert it to matcher units.

    Parameters
    ----------
    spec : ObservedGraphSpec
        The validated wire document (units ``m``, ``mm`` or ``px``).

    Returns
    -------
    ObservedGraph
        G, with lengths and diameters in metres (``m``, ``mm``) or pixels (``px``).

    Raises
    ------
    InvalidGraph
        Naming the offending element: no segments, duplicate ids, undefined end
        nodes, a self-loop, more than one piece, or a cycle; a polyline point
        that is not 2 or 3 finite numbers; lengths whose total overflows.
    """
    nodes = [n.id for n in spec.nodes]
    edges: list[Edge] = [(s.id, s.from_, s.to) for s in spec.segments]
    check_structure(nodes, edges, error=InvalidGraph, what="observed graph")
    for i, s in enumerate(spec.segments):
        for j, point in enumerate(s.polyline or []):
            if len(point) not in (2, 3):
                raise InvalidGraph(
                    f"a point has {len(point)} coordinates; expected 2 or 3",
                    field=f"segments[{i}].polyline[{j}]",
                )
    cycles = count_cycles(nodes, edges)
    if cycles:
        raise InvalidGraph(
            f"the observed graph contains {cycles} cycle(s); the matcher needs a tree "
            "(resolve crossings before matching)",
            field="segments",
        )
    scale = GRAPH_UNITS[spec.units] or 1.0
    total_length([s.length for s in spec.segments], scale=scale, error=InvalidGraph)
    segments = tuple(
        ObservedEdge(
            id=seg.id,
            a=seg.from_,
            b=seg.to,
            length=seg.length * scale,
            diameter=None if seg.diameter is None else seg.diameter * scale,
            color=seg.color,
            truncated=seg.truncated,
            features=dict(seg.features),
            length_std=None if seg.length_std is None else seg.length_std * scale,
        )
        for seg in spec.segments
    )
    incident: dict[str, list[str]] = defaultdict(list)
    for edge in segments:
        incident[edge.a].append(edge.id)
        incident[edge.b].append(edge.id)
    return ObservedGraph(
        units="px" if spec.units == "px" else "m",
        nodes=tuple(nodes),
        segments=segments,
        incident={n: tuple(incident[n]) for n in nodes},
        by_id={edge.id: edge for edge in segments},
    )


def parse_observed(content: bytes) -> ObservedGraph:
    """Read an observed graph from uploaded JSON bytes (see :mod:`schemas.graph`).

    Parameters
    ----------
    content : bytes
        An :class:`schemas.graph.ObservedGraphSpec` document as JSON.

    Returns
    -------
    ObservedGraph
        As :func:`build_observed` makes it.

    Raises
    ------
    InvalidGraph
        Broken JSON, a document that breaks the contract, or a structural error.
    """
    spec = validate_as(ObservedGraphSpec, decode_json(content, error=MalformedGraph), InvalidGraph)
    return build_observed(spec)
