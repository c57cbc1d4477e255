"""From a validated design document to the directed harness tree T of [Topo23]_.

The rules that need the graph live here: every segment names defined nodes,
ids are unique, the design is one connected piece, the root is a leaf. A cycle
is allowed at import (real VEC routing examples contain loops) and reported as
a warning; :func:`build_topology` refuses it, because uniqueness and matching
are defined on trees only.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from collections import Counter, defaultdict, deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from graphs.structure import Edge, check_structure, degrees, raise_problems, total_length
from graphs.structure import count_cycles as _count_cycles
from schemas.errors import InvalidTopology, NotATree
from schemas.topology import LENGTH_UNITS, HarnessTopology

__all__ = [
    "NodeKind",
    "Segment",
    "Topology",
    "TopologySummary",
    "build_topology",
    "check_topology",
    "count_cycles",
    "summarize",
]


class NodeKind(StrEnum):
    """Role of a node, by degree: what a camera can see of it."""

    LEAF = "leaf"  # degree 1: a connector end
    INLINER = "inliner"  # degree 2: kept for features, invisible to topology
    BRANCH = "branch"  # degree >= 3: a breakout


@dataclass(frozen=True, slots=True)
class Segment:
    """A design segment directed parent → child (lengths in metres).

    ``reversed_in_design`` says the design document wrote it child → parent
    (``from`` = child), so results can report orientation as the customer wrote it.
    ``length_tolerance``: how far the built length may lie from ``length`` either way
    (metres), where the design states it; ``None`` leaves it to the matcher's relative
    default (:class:`graphs.confidence.NoiseModel`).
    """

    id: str
    parent: str
    child: str
    length: float | None
    diameter: float | None = None
    color: str | None = None
    labels: tuple[str, ...] = ()
    features: Mapping[str, Any] = field(default_factory=dict)
    reversed_in_design: bool = False
    length_tolerance: float | None = None

    @property
    def design_from(self) -> str:
        """The node the design document names as this segment's ``from``.

        Returns
        -------
        str
            ``child`` if the document writes the segment towards the root, else ``parent``.
        """
        return self.child if self.reversed_in_design else self.parent


@dataclass(frozen=True, slots=True)
class Topology:
    """The directed harness tree T of [Topo23]_, rooted at a leaf.

    ``segments`` are in breadth-first order from the root, so ``segments[0]`` is
    s0 of [Topo23]_ (the root's segment); ``children[n]`` lists the ids of the
    segments leaving node ``n``; ``parent_segment[n]`` the id entering it.
    """

    name: str
    root: str
    nodes: tuple[str, ...]
    segments: tuple[Segment, ...]
    kind: Mapping[str, NodeKind]
    children: Mapping[str, tuple[str, ...]]
    parent_segment: Mapping[str, str]
    node_labels: Mapping[str, str | None] = field(default_factory=dict)
    by_id: Mapping[str, Segment] = field(default_factory=dict)

    @property
    def leaves(self) -> tuple[str, ...]:
        """The ends of the design.

        Returns
        -------
        tuple of str
            The leaf nodes (the root among them), in breadth-first order.
        """
        return tuple(n for n in self.nodes if self.kind[n] is NodeKind.LEAF)

    def segment(self, segment_id: str) -> Segment:
        """The design segment with this id.

        Parameters
        ----------
        segment_id : str
            A design segment id.

        Returns
        -------
        Segment
            The segment (``KeyError`` for an unknown id).
        """
        return self.by_id[segment_id]

    def degree(self, node: str) -> int:
        """Number of design segments at ``node``.

        Parameters
        ----------
        node : str
            A node id of the design.

        Returns
        -------
        int
            The node's degree in the undirected tree.
        """
        return len(self.children[node]) + (node in self.parent_segment)


@dataclass(frozen=True, slots=True)
class TopologySummary:
    """What ``loom topology show`` prints."""

    name: str
    nodes: int
    segments: int
    leaves: int
    branches: int
    inliners: int
    total_length_m: float | None
    cycles: int
    warnings: tuple[str, ...] = ()


def _edges(spec: HarnessTopology) -> list[Edge]:
    return [(s.id, s.from_, s.to) for s in spec.segments]


def _degrees(spec: HarnessTopology) -> Counter[str]:
    return degrees(_edges(spec))


def count_cycles(spec: HarnessTopology) -> int:
    """Independent cycles of the design graph (edges − nodes + components).

    Parameters
    ----------
    spec : HarnessTopology
        A validated design document.

    Returns
    -------
    int
        The cycle rank; 0 for a tree.
    """
    return _count_cycles([n.id for n in spec.nodes], _edges(spec))


def check_topology(spec: HarnessTopology) -> list[str]:
    """Check the structural rules of the contract; return warnings.

    Parameters
    ----------
    spec : HarnessTopology
        A validated design document.

    Returns
    -------
    list of str
        Warnings for what imports but limits use: cycles, unknown lengths.

    Raises
    ------
    InvalidTopology
        Naming the offending element: no segments, duplicate node or segment
        ids, a segment referring to an undefined node, a segment from a node to
        itself, more than one connected component, a root that is not a leaf, or
        lengths whose total overflows (``segments[i].length``).
    """
    check_structure([n.id for n in spec.nodes], _edges(spec), error=InvalidTopology, what="design")
    _total_length_m(spec)
    known = {n.id for n in spec.nodes}
    degree = _degrees(spec)
    if spec.root is not None:
        if spec.root not in known:
            _raise([("root", f"root {spec.root!r} is not a defined node")])
        if degree[spec.root] != 1:
            _raise(
                [
                    (
                        "root",
                        f"root {spec.root!r} has {degree[spec.root]} segments; it must be a leaf",
                    )
                ]
            )

    warnings = []
    cycles = count_cycles(spec)
    if cycles:
        warnings.append(
            f"the design contains {cycles} cycle(s): it imports, but uniqueness and "
            "matching need a tree"
        )
    unknown = sum(1 for s in spec.segments if s.length is None)
    if unknown:
        warnings.append(f"{unknown} of {len(spec.segments)} segment lengths are unknown")
    return warnings


def _total_length_m(spec: HarnessTopology) -> float:
    """The sum of the known lengths in metres; a sum that overflows is an error."""
    lengths = [s.length for s in spec.segments]
    return total_length(lengths, scale=LENGTH_UNITS[spec.units], error=InvalidTopology)


def _raise(problems: list[tuple[str | None, str]]) -> None:
    raise_problems(problems, InvalidTopology)


def _kind(degree: int) -> NodeKind:
    if degree == 1:
        return NodeKind.LEAF
    if degree == 2:
        return NodeKind.INLINER
    return NodeKind.BRANCH


def summarize(spec: HarnessTopology, warnings: list[str] | tuple[str, ...] = ()) -> TopologySummary:
    """Counts of a checked design (inliners included in ``nodes``), lengths in metres.

    Parameters
    ----------
    spec : HarnessTopology
        A design that passed :func:`check_topology`.
    warnings : sequence of str, optional
        The import's warnings, carried into the summary.

    Returns
    -------
    TopologySummary
        Node, segment, leaf, branch and inliner counts, the total length in
        metres (``None`` if any length is unknown) and the number of cycles.
    """
    spec = spec.in_metres()
    degree = _degrees(spec)
    kinds = Counter(_kind(degree[n.id]) for n in spec.nodes)
    unknown = any(s.length is None for s in spec.segments)
    total = None if unknown else _total_length_m(spec)
    return TopologySummary(
        name=spec.name,
        nodes=len(spec.nodes),
        segments=len(spec.segments),
        leaves=kinds[NodeKind.LEAF],
        branches=kinds[NodeKind.BRANCH],
        inliners=kinds[NodeKind.INLINER],
        total_length_m=total,
        cycles=count_cycles(spec),
        warnings=tuple(warnings),
    )


def build_topology(spec: HarnessTopology, *, root: str | None = None) -> Topology:
    """Direct a checked, acyclic design from its root leaf (lengths in metres).

    The root is ``root`` if given, else the design's ``root``, else the leaf whose
    id sorts first as a string.

    Parameters
    ----------
    spec : HarnessTopology
        A validated design document (any units).
    root : str, optional
        The leaf to root the tree at, instead of the document's ``root``.

    Returns
    -------
    Topology
        T, directed away from the root, segments in breadth-first order, lengths
        in metres.

    Raises
    ------
    InvalidTopology
        If the design breaks the contract (see :func:`check_topology`) or the
        requested root is not a leaf.
    NotATree
        If the design contains a cycle.
    """
    check_topology(spec)
    cycles = count_cycles(spec)
    if cycles:
        raise NotATree(
            f"the design contains {cycles} cycle(s); uniqueness and matching need a tree",
            field="segments",
        )
    spec = spec.in_metres()
    degree = _degrees(spec)
    root = root if root is not None else spec.root
    if root is None:
        root = min(n.id for n in spec.nodes if degree[n.id] == 1)
    elif degree.get(root, 0) != 1:
        raise InvalidTopology(f"root {root!r} is not a leaf of the design", field="root")

    incident: dict[str, list[int]] = defaultdict(list)
    for i, s in enumerate(spec.segments):
        incident[s.from_].append(i)
        incident[s.to].append(i)

    order: list[Segment] = []
    children: dict[str, list[str]] = {n.id: [] for n in spec.nodes}
    parent_segment: dict[str, str] = {}
    visited = {root}
    queue = deque([root])
    while queue:
        node = queue.popleft()
        for i in incident[node]:
            s = spec.segments[i]
            other = s.to if s.from_ == node else s.from_
            if other in visited:
                continue
            visited.add(other)
            order.append(
                Segment(
                    id=s.id,
                    parent=node,
                    child=other,
                    length=s.length,
                    diameter=s.diameter,
                    color=s.color,
                    labels=tuple(s.labels),
                    features=dict(s.features),
                    reversed_in_design=s.from_ != node,
                    length_tolerance=s.length_tolerance,
                )
            )
            children[node].append(s.id)
            parent_segment[other] = s.id
            queue.append(other)

    bfs_nodes = [root] + [seg.child for seg in order]
    return Topology(
        name=spec.name,
        root=root,
        nodes=tuple(bfs_nodes),
        segments=tuple(order),
        kind={n: _kind(degree[n]) for n in bfs_nodes},
        children={n: tuple(c) for n, c in children.items()},
        parent_segment=parent_segment,
        node_labels={n.id: n.label for n in spec.nodes},
        by_id={seg.id: seg for seg in order},
    )
