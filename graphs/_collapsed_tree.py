"""The design as seen, rooted at its centre: the collapsed tree of :mod:`graphs.uniqueness`.

Steps 1–4 of the Strategy of :mod:`graphs.uniqueness`: inliner chains collapsed into visible
segments, the tree rooted at its centre, canonical (AHU) classes of its rooted subtrees, the
automorphism count and the orbits of the design segments. The feature-aware part of
:mod:`graphs.uniqueness` walks the same tree.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from graphs.structure import tree_centre
from graphs.topology import Segment, Topology

__all__ = ["Chain", "CollapsedTree", "collapse", "flip_pairs", "sorted_groups"]


@dataclass(slots=True)
class Chain:
    """A visible segment: design segments between two non-inliner nodes."""

    segments: list[Segment]  # ordered from ``ends[0]`` to ``ends[1]``
    ends: tuple[str, str]

    def oriented_from(self, node: str) -> list[Segment]:
        """The chain's design segments in order from its end ``node``."""
        return self.segments if self.ends[0] == node else self.segments[::-1]


class CollapsedTree:
    """Inliner-free tree rooted at its centre, with canonical subtree classes."""

    def __init__(
        self,
        chains: list[Chain],
        order: list[str],
        parent: dict[str, str],
        parent_chain: dict[str, int],
        roots: tuple[str, ...],
        central_chain: int | None,
    ) -> None:
        self.chains = chains
        self.order = order  # BFS order from the root(s)
        self.parent = parent
        self.parent_chain = parent_chain
        self.roots = roots
        self.central_chain = central_chain
        self.children: dict[str, list[str]] = defaultdict(list)
        for node in order:
            if node in parent:
                self.children[parent[node]].append(node)
        self.cls = self._classes()

    # -- construction ------------------------------------------------------ #
    @classmethod
    def from_topology(cls, topology: Topology) -> CollapsedTree:
        """Collapse ``topology`` and root it at its centre (strategy step 1)."""
        chains = collapse(topology)
        adjacency: dict[str, list[tuple[int, str]]] = defaultdict(list)
        for i, chain in enumerate(chains):
            u, v = chain.ends
            adjacency[u].append((i, v))
            adjacency[v].append((i, u))
        centre = tree_centre({n: [o for _, o in a] for n, a in adjacency.items()})
        central_chain = None
        if len(centre) == 2:
            a, b = centre
            central_chain = next(i for i, other in adjacency[a] if other == b)
        parent: dict[str, str] = {}
        parent_chain: dict[str, int] = {}
        order = list(centre)
        seen = set(centre)
        head = 0
        while head < len(order):
            node = order[head]
            head += 1
            for i, other in adjacency[node]:
                if other not in seen:
                    seen.add(other)
                    parent[other] = node
                    parent_chain[other] = i
                    order.append(other)
        return cls(chains, order, parent, parent_chain, tuple(centre), central_chain)

    def _classes(self) -> dict[str, int]:
        """Canonical AHU class of every rooted subtree (strategy step 2)."""
        intern: dict[tuple[int, ...], int] = {}
        cls: dict[str, int] = {}
        for node in reversed(self.order):
            key = tuple(sorted(cls[c] for c in self.children[node]))
            cls[node] = intern.setdefault(key, len(intern))
        return cls

    @property
    def flippable(self) -> bool:
        """Bicentral with isomorphic halves: the central chain can be reversed."""
        return len(self.roots) == 2 and self.cls[self.roots[0]] == self.cls[self.roots[1]]

    def chain_of(self, node: str) -> list[Segment]:
        """Design segments of the chain above ``node``, from its parent outward."""
        return self.chains[self.parent_chain[node]].oriented_from(self.parent[node])

    def subtree_segments(self, node: str) -> Iterator[Segment]:
        """Every design segment of ``node``'s subtree, its parent chain included."""
        stack = [node]
        while stack:
            x = stack.pop()
            yield from self.chain_of(x)
            stack.extend(self.children[x])

    # -- counting ------------------------------------------------------------ #
    def automorphisms(self) -> int:
        """|Aut|: Π m! over repeated child classes, ×2 if flippable (strategy step 3)."""
        factors: list[int] = []
        for node in self.order:
            multiplicity: dict[int, int] = defaultdict(int)
            for child in self.children[node]:
                multiplicity[self.cls[child]] += 1
            factors.extend(math.factorial(m) for m in multiplicity.values() if m > 1)
        if self.flippable:
            factors.append(2)
        return math.prod(factors)

    def segment_orbits(self) -> tuple[tuple[str, ...], ...]:
        """The orbits of the design segments, sorted (strategy step 4)."""
        intern: dict[tuple[int, int], int] = {}
        orbit: dict[str, int] = {}
        if len(self.roots) == 1:
            orbit[self.roots[0]] = -1
        else:
            a, b = self.roots
            orbit[a] = -1
            orbit[b] = -1 if self.flippable else -2
        for node in self.order:
            if node in self.parent:
                key = (orbit[self.parent[node]], self.cls[node])
                orbit[node] = intern.setdefault(key, len(intern))

        chains_by_orbit: dict[int, list[list[Segment]]] = defaultdict(list)
        for node in self.order:
            if node in self.parent:
                chains_by_orbit[orbit[node]].append(self.chain_of(node))
        groups: list[list[str]] = []
        for members in chains_by_orbit.values():
            groups.extend(_positionwise(members))
        if self.central_chain is not None:
            central = self.chains[self.central_chain].segments
            groups.extend(flip_pairs(central) if self.flippable else [[s.id] for s in central])
        return sorted_groups(groups)


def collapse(topology: Topology) -> list[Chain]:
    """Chains of design segments through inliner (degree-2) nodes."""
    incident: dict[str, list[Segment]] = defaultdict(list)
    for s in topology.segments:
        incident[s.parent].append(s)
        incident[s.child].append(s)
    visible = [n for n in topology.nodes if len(incident[n]) != 2]
    used: set[str] = set()
    chains = []
    for start in visible:
        for first in incident[start]:
            if first.id in used:
                continue
            segments, node, seg = [], start, first
            while True:
                used.add(seg.id)
                segments.append(seg)
                node = seg.child if seg.parent == node else seg.parent
                if len(incident[node]) != 2:
                    break
                a, b = incident[node]
                seg = b if a is seg else a
            chains.append(Chain(segments, (start, node)))
    return chains


def _positionwise(chains: list[list[Segment]]) -> list[list[str]]:
    """Orbits of design segments of exchangeable chains (see module notes)."""
    counts = {len(c) for c in chains}
    if len(counts) == 1:
        return [[c[i].id for c in chains] for i in range(counts.pop())]
    return [[s.id for c in chains for s in c]]


def flip_pairs(segments: Sequence[Segment]) -> list[list[str]]:
    """The i-th and (m-1-i)-th segments of a flippable central chain, paired."""
    m = len(segments)
    return [
        [segments[i].id] if i == m - 1 - i else [segments[i].id, segments[m - 1 - i].id]
        for i in range((m + 1) // 2)
    ]


def sorted_groups(groups: list[list[str]]) -> tuple[tuple[str, ...], ...]:
    """Non-empty groups, each sorted, in sorted order."""
    return tuple(sorted(tuple(sorted(g)) for g in groups if g))
