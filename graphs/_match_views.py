"""Design and observed graph as visible nodes joined by chains (for :mod:`graphs.optimal`).

A camera sees ends and branch points, not degree-2 nodes, so the matcher reads the design T and
the observed graph G as their visible nodes (degree ≠ 2) and the chains of segments between them.
For the full view, :class:`JointClasses` gives the rooted sub-trees of both graphs one set of
canonical (AHU) class ids, so only isomorphic sub-trees are ever paired.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator

from graphs.observed import ObservedEdge, ObservedGraph
from graphs.structure import tree_centre
from graphs.topology import Segment, Topology
from schemas.errors import Unmatchable

__all__ = [
    "Chain",
    "DesignView",
    "JointClasses",
    "ObservedView",
    "centre_of",
    "design_chains",
]

#: An observed chain: its edges in order from where it starts, each with "walked from ``a``".
Chain = list[tuple[ObservedEdge, bool]]


class DesignView:
    """Undirected design tree: node → [(segment, neighbour)], plus chain steps."""

    def __init__(self, topology: Topology) -> None:
        self.topology = topology
        self.adjacency: dict[str, list[tuple[Segment, str]]] = defaultdict(list)
        for s in topology.segments:
            self.adjacency[s.parent].append((s, s.child))
            self.adjacency[s.child].append((s, s.parent))
        self.visible = [n for n in topology.nodes if len(self.adjacency[n]) != 2]
        self._chains: dict[tuple[str, str], tuple[list[tuple[Segment, bool]], str]] = {}
        self._toward: dict[str, dict[str, str]] = {}  # cache of :meth:`toward`
        self._paths: dict[
            tuple[str, str, int], tuple[tuple[list[tuple[Segment, bool]], str, int], ...]
        ] = {}  # cache of :meth:`paths`

    def toward(self, segment: str) -> dict[str, str]:
        """Each design node's first segment on its way to ``segment`` (its own at its ends)."""
        hit = self._toward.get(segment)
        if hit is None:
            hit = self._toward[segment] = self._walk_toward(segment)
        return hit

    def _walk_toward(self, segment: str) -> dict[str, str]:
        seg = self.topology.segment(segment)
        out = {seg.parent: segment, seg.child: segment}
        stack = [seg.parent, seg.child]
        while stack:
            node = stack.pop()
            for s, other in self.adjacency[node]:
                if other not in out:
                    out[other] = s.id
                    stack.append(other)
        return out

    def degree(self, node: str) -> int:
        """Number of design segments at ``node``."""
        return len(self.adjacency[node])

    def paths(
        self, start: str, first: Segment, max_hidden: int
    ) -> tuple[tuple[list[tuple[Segment, bool]], str, int], ...]:
        """Design paths from ``start`` beginning with ``first``: (path, end node, hidden).

        Each element is (segment, written forward along the walk). The walk goes
        on through inliners always, and through a branch node into each of its
        other branches while fewer than ``max_hidden`` branch nodes were passed.
        Walked once per arguments (the programme asks for the same paths for every
        observed chain and every forbidding solve); callers must not change the lists.
        """
        key = (start, first.id, max_hidden)
        hit = self._paths.get(key)
        if hit is None:
            hit = self._paths[key] = tuple(self._walk_paths(start, first, max_hidden))
        return hit

    def _walk_paths(
        self, start: str, first: Segment, max_hidden: int
    ) -> Iterator[tuple[list[tuple[Segment, bool]], str, int]]:
        stack = [([(first, first.design_from == start)], first, start, 0)]
        while stack:
            path, seg, came_from, hidden = stack.pop()
            node = seg.child if seg.parent == came_from else seg.parent
            yield path, node, hidden
            onward = [(s, o) for s, o in self.adjacency[node] if s.id != seg.id]
            if not onward:
                continue
            if len(onward) == 1:
                s, _ = onward[0]
                stack.append(([*path, (s, s.design_from == node)], s, node, hidden))
            elif hidden < max_hidden:
                for s, _ in onward:
                    stack.append(([*path, (s, s.design_from == node)], s, node, hidden + 1))

    def chain_from(self, start: str, first: Segment) -> tuple[list[tuple[Segment, bool]], str]:
        """The design chain from ``start`` through ``first`` to the next visible node.

        The one path of :meth:`paths` (``max_hidden`` 0) that ends at a visible node,
        walked in linear time (a chain of n inliners would cost O(n²) there).
        """
        key = (start, first.id)
        hit = self._chains.get(key)
        if hit is None:
            adjacency = self.adjacency
            path = [(first, first.design_from == start)]
            seg, node = first, first.child if first.parent == start else first.parent
            while len(adjacency[node]) == 2:
                a, b = adjacency[node]
                seg = b[0] if a[0] is seg else a[0]
                path.append((seg, seg.design_from == node))
                node = seg.child if seg.parent == node else seg.parent
            hit = self._chains[key] = (path, node)
        return hit


class ObservedView:
    """Observed graph as visible nodes joined by chains of observed segments."""

    def __init__(self, graph: ObservedGraph) -> None:
        self.graph = graph
        self.visible = [n for n in graph.nodes if graph.degree(n) != 2]
        if not self.visible:  # cannot happen for a tree, kept as a guard
            raise Unmatchable("the observed graph has no ends", field="graph")
        # node -> [(chain as (edge, forward) from node, far visible node)]
        self.chains: dict[str, list[tuple[Chain, str]]] = {}
        for start in self.visible:
            out = []
            for eid in graph.incident[start]:
                chain, node, edge = [], start, graph.edge(eid)
                while True:
                    chain.append((edge, edge.a == node))
                    node = edge.other(node)
                    if graph.degree(node) != 2:
                        break
                    a, b = graph.incident[node]
                    edge = graph.edge(b if a == edge.id else a)
                out.append((chain, node))
            self.chains[start] = out

    def truncated_leaf(self, node: str, chain: Chain) -> bool:
        """The chain ends at ``node``, an observed leaf whose segment leaves the view."""
        return self.graph.degree(node) == 1 and chain[-1][0].truncated


# --------------------------------------------------------------------------- #
# Joint canonical classes for the full view


def centre_of(obs: ObservedView) -> list[str]:
    """Centre node(s) of the collapsed observed tree."""
    return tree_centre({n: [far for _, far in obs.chains[n]] for n in obs.visible})


class JointClasses:
    """Canonical classes of rooted sub-trees shared by G (at its centre) and T.

    G is rooted at ``root``; T is rooted at each candidate image of ``root`` (its
    centre node or, if bicentral, each of its two centres). Two sub-trees are
    isomorphic iff their class ids are equal.
    """

    def __init__(self, design: DesignView, observed: ObservedView, root: str) -> None:
        self.intern: dict[tuple[int, ...], int] = {}
        self.observed = self._classes(root, lambda n: [far for _, far in observed.chains[n]])
        chains = design_chains(design)
        centres = tree_centre({n: [f for _, f in chains[n]] for n in chains})
        observed_centres = centre_of(observed)
        self.design_roots = centres if len(centres) == len(observed_centres) else []
        self.design: dict[str, dict[str, int]] = {
            t: self._classes(t, lambda n: [far for _, far in chains[n]]) for t in centres
        }

    def _classes(self, root: str, neighbours: Callable[[str], list[str]]) -> dict[str, int]:
        parent = {root: root}
        order = [root]
        for node in order:
            for far in neighbours(node):
                if far not in parent:
                    parent[far] = node
                    order.append(far)
        cls: dict[str, int] = {}
        kids: dict[str, list[int]] = defaultdict(list)
        for node in reversed(order):
            key = tuple(sorted(kids[node]))
            cls[node] = self.intern.setdefault(key, len(self.intern))
            if node != root:
                kids[parent[node]].append(cls[node])
        return cls

    def same(self, g: str, t: str, via: Segment | None) -> bool:
        """Are g's observed sub-tree and t's design sub-tree (away from ``via``) isomorphic?

        Away from the centres every rooting gives the same classes; a centre is
        the root of its own table, or (reached over the central chain) a child in
        the other centre's table.
        """
        cls = self.design_class(t, via)
        return cls is not None and cls == self.observed.get(g)

    def design_class(self, t: str, via: Segment | None) -> int | None:
        """The class of t's design sub-tree away from ``via`` (see :meth:`same`)."""
        if not self.design_roots:
            return None
        if t in self.design:
            if via is None:
                table = self.design[t]
            else:
                table = self.design[next(c for c in self.design if c != t)]
        else:
            table = self.design[self.design_roots[0]]
        return table.get(t)


def design_chains(design: DesignView) -> dict[str, list[tuple[list[Segment], str]]]:
    """Visible design node → [(its chain's design segments, the far visible node)]."""
    out: dict[str, list[tuple[list[Segment], str]]] = {}
    for start in design.visible:
        chains = []
        for first, _ in design.adjacency[start]:
            path, far = design.chain_from(start, first)
            chains.append(([s for s, _ in path], far))
        out[start] = chains
    return out
