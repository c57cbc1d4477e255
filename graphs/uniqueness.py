"""Topological uniqueness ζ of a harness design (Eq. 3 of [Topo23]_) and beyond.

A camera sees branch points and ends, not the degree-2 "inliner" nodes, so
uniqueness is computed on the design *as seen*: every chain of design segments
through inliners is one visible segment. The automorphisms of that collapsed,
undirected tree are exactly the correspondences that topology alone cannot rule
out (with an observed graph isomorphic to the design, the paper's solution
space has one solution per automorphism).

Strategy
--------
1. Collapse inliner chains; root the collapsed tree at its centre (a node, or
   the central chain when the tree is bicentral).
2. Give every rooted subtree a canonical class id bottom-up (AHU: the sorted
   tuple of the children's ids, interned), so two subtrees are isomorphic iff
   their ids are equal. O(n log n).
3. ``|Aut|`` is the product, over nodes, of ``m!`` for every class that occurs
   ``m`` times among the node's children, times 2 when the two halves of a
   bicentral tree are isomorphic (the central chain can be flipped).
4. Orbits: a node's orbit is fixed by its parent's orbit and its own class.
   A chain shares the orbit of its child end. Design segments inherit it
   position by position along the chain (counted from the end nearer the
   centre); where chains of different design-segment counts are exchanged,
   all their design segments form one orbit. The central chain is mapped
   onto itself; when it can be flipped, its i-th and (m-1-i)-th design
   segments are exchanged and only a middle one stays fixed. So a path of k
   segments has ζ = 1/k for odd k and 0 for even k.

Feature-aware uniqueness
------------------------
Beyond the paper: a design segment is *ambiguous* when some automorphism moves
it while every segment that automorphism moves lands on one within tolerance.
If any such automorphism exists, one exists that only exchanges two isomorphic
sibling subtrees (or flips the two halves about the central chain), so it is
enough to test every pair of isomorphic siblings for a *tolerance-respecting
isomorphism*: their parent chains agree, and their children can be paired
(a perfect bipartite matching) so that every pair agrees recursively. Groups
are the segments such automorphisms exchange, closed transitively; a pair of
children is exchangeable exactly when its edge lies in some perfect matching.

References
----------
.. [Topo23] Topology Matching of Branched Deformable Linear Objects, Eq. 3.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from decimal import Decimal

from graphs.recursion import ensure_recursion_limit
from graphs.structure import tree_centre
from graphs.topology import Segment, Topology

__all__ = [
    "Tolerances",
    "Uniqueness",
    "count_automorphisms",
    "format_count",
    "uniqueness",
]

# Above this many isomorphic leaf siblings, compatible pairs are found by a
# sorted sweep over lengths instead of comparing every pair.
_SWEEP_MIN_CLASS = 64


@dataclass(frozen=True, slots=True)
class Tolerances:
    """When two segments look alike to a camera (lengths in metres).

    Two lengths are within tolerance when
    ``|l1 - l2| <= max(length_abs, length_rel * max(l1, l2))``; two diameters when
    ``|d1 - d2| <= diameter``. A feature whose tolerance is not given is not
    compared (it cannot tell segments apart); an unknown value agrees with any.
    """

    length_abs: float | None = None
    length_rel: float | None = None
    diameter: float | None = None

    def __post_init__(self) -> None:
        for name in ("length_abs", "length_rel", "diameter"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")

    @property
    def active(self) -> bool:
        """Whether any feature is compared at all."""
        return any(v is not None for v in (self.length_abs, self.length_rel, self.diameter))

    @property
    def compares_length(self) -> bool:
        return self.length_abs is not None or self.length_rel is not None

    def lengths_agree(self, a: float | None, b: float | None) -> bool:
        if a is None or b is None or not self.compares_length:
            return True
        tol = max(self.length_abs or 0.0, (self.length_rel or 0.0) * max(a, b))
        return abs(a - b) <= tol

    def diameters_agree(self, a: float | None, b: float | None) -> bool:
        if a is None or b is None or self.diameter is None:
            return True
        return abs(a - b) <= self.diameter


@dataclass(frozen=True, slots=True)
class Uniqueness:
    """How well topology (and, with tolerances, features) identifies each segment."""

    zeta: float
    automorphisms: int
    orbits: tuple[tuple[str, ...], ...]
    zeta_feature: float | None = None
    ambiguous: tuple[tuple[str, ...], ...] | None = None

    @property
    def unique(self) -> tuple[str, ...]:
        """Design segments that topology alone identifies."""
        return tuple(sorted(o[0] for o in self.orbits if len(o) == 1))


def uniqueness(topology: Topology, *, tolerances: Tolerances | None = None) -> Uniqueness:
    """ζ, the automorphism count and orbits of a design; feature-aware ζ on request.

    Parameters
    ----------
    topology : Topology
        A harness tree (see :func:`graphs.topology.build_topology`).
    tolerances : Tolerances, optional
        With any tolerance set, also compute ``zeta_feature`` and the
        ``ambiguous`` groups.

    Returns
    -------
    Uniqueness
        ``zeta`` = (design segments fixed by every automorphism) / k (Eq. 3).

    Notes
    -----
    O(n log n) for ζ and the orbits; the feature-aware part compares pairs of
    isomorphic sibling subtrees and is O(n²) in the worst case.

    Examples
    --------
    >>> from schemas.topology import HarnessTopology
    >>> from graphs.topology import build_topology
    >>> y = HarnessTopology(name="y", nodes=[{"id": c} for c in "abcd"], segments=[
    ...     {"id": f"s{i}", "from": "a", "to": x, "length": 0.1} for i, x in enumerate("bcd")])
    >>> u = uniqueness(build_topology(y))
    >>> u.automorphisms, u.zeta
    (6, 0.0)
    """
    tree = _CollapsedTree.from_topology(topology)
    k = len(topology.segments)
    orbits = tree.segment_orbits()
    fixed = sum(1 for o in orbits if len(o) == 1)
    result = Uniqueness(zeta=fixed / k, automorphisms=tree.automorphisms(), orbits=orbits)
    if tolerances is None or not tolerances.active:
        return result
    groups = _FeatureAmbiguity(tree, tolerances).groups()
    n_ambiguous = sum(len(g) for g in groups)
    return Uniqueness(
        zeta=result.zeta,
        automorphisms=result.automorphisms,
        orbits=orbits,
        zeta_feature=(k - n_ambiguous) / k,
        ambiguous=groups,
    )


def count_automorphisms(topology: Topology) -> int:
    """The exact number of automorphisms of the design as seen (inliners collapsed)."""
    return _CollapsedTree.from_topology(topology).automorphisms()


def format_count(n: int) -> str:
    """A possibly astronomically large integer as a decimal string.

    ``str(int)`` refuses more than 4,300 digits (a process-wide limit that is not
    ours to change in a threaded service); ``Decimal`` converts exactly.
    """
    return str(Decimal(n))


# --------------------------------------------------------------------------- #
# The collapsed tree, rooted at its centre


@dataclass(slots=True)
class _Chain:
    """A visible segment: design segments between two non-inliner nodes."""

    segments: list[Segment]  # ordered from ``ends[0]`` to ``ends[1]``
    ends: tuple[str, str]

    def oriented_from(self, node: str) -> list[Segment]:
        return self.segments if self.ends[0] == node else self.segments[::-1]


class _CollapsedTree:
    """Inliner-free tree rooted at its centre, with canonical subtree classes."""

    def __init__(
        self,
        chains: list[_Chain],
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
    def from_topology(cls, topology: Topology) -> _CollapsedTree:
        chains = _collapse(topology)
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
        stack = [node]
        while stack:
            x = stack.pop()
            yield from self.chain_of(x)
            stack.extend(self.children[x])

    # -- counting ------------------------------------------------------------ #
    def automorphisms(self) -> int:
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
            groups.extend(_flip_pairs(central) if self.flippable else [[s.id] for s in central])
        return _sorted_groups(groups)


def _collapse(topology: Topology) -> list[_Chain]:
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
            chains.append(_Chain(segments, (start, node)))
    return chains


def _positionwise(chains: list[list[Segment]]) -> list[list[str]]:
    """Orbits of design segments of exchangeable chains (see module notes)."""
    counts = {len(c) for c in chains}
    if len(counts) == 1:
        return [[c[i].id for c in chains] for i in range(counts.pop())]
    return [[s.id for c in chains for s in c]]


def _flip_pairs(segments: Sequence[Segment]) -> list[list[str]]:
    m = len(segments)
    return [
        [segments[i].id] if i == m - 1 - i else [segments[i].id, segments[m - 1 - i].id]
        for i in range((m + 1) // 2)
    ]


def _sorted_groups(groups: list[list[str]]) -> tuple[tuple[str, ...], ...]:
    return tuple(sorted(tuple(sorted(g)) for g in groups if g))


# --------------------------------------------------------------------------- #
# Feature-aware ambiguity


class _UnionFind:
    def __init__(self) -> None:
        self.parent: dict[str, str] = {}

    def find(self, x: str) -> str:
        parent = self.parent
        parent.setdefault(x, x)
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    def union(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[ra] = rb

    def groups(self) -> list[list[str]]:
        out: dict[str, list[str]] = defaultdict(list)
        for x in list(self.parent):
            out[self.find(x)].append(x)
        return list(out.values())


class _FeatureAmbiguity:
    """Which design segments tolerance-respecting automorphisms can move."""

    def __init__(self, tree: _CollapsedTree, tolerances: Tolerances) -> None:
        self.tree = tree
        self.tol = tolerances
        self.compat_memo: dict[tuple[str, str], bool] = {}
        self.explored: set[tuple[str, str]] = set()
        self.uf = _UnionFind()

    def groups(self) -> tuple[tuple[str, ...], ...]:
        tree = self.tree
        ensure_recursion_limit(4 * len(tree.order) + 1000)
        for node in tree.order:
            for members in self._classes_of_children(node).values():
                if len(members) > 1:
                    for a, b in self._compatible_pairs(members):
                        self._exchange(a, b)
        if tree.flippable and tree.central_chain is not None:
            central = tree.chains[tree.central_chain].segments
            a, b = tree.roots
            if self._segments_agree(central, central[::-1]) and self._children_match(a, b):
                for pair in _flip_pairs(central):
                    if len(pair) == 2:
                        self.uf.union(*pair)
                self._exchange_children(a, b)
        return _sorted_groups([g for g in self.uf.groups() if len(g) > 1])

    # -- agreement of features ------------------------------------------------ #
    def _segments_agree(self, a: Sequence[Segment], b: Sequence[Segment]) -> bool:
        tol = self.tol
        if len(a) == len(b):
            return all(
                tol.lengths_agree(x.length, y.length)
                and tol.diameters_agree(x.diameter, y.diameter)
                for x, y in zip(a, b, strict=True)
            )
        return tol.lengths_agree(_total_length(a), _total_length(b)) and tol.diameters_agree(
            _mean_diameter(a), _mean_diameter(b)
        )

    def _compatible(self, a: str, b: str) -> bool:
        """Is there an isomorphism subtree(a) → subtree(b) within tolerance?"""
        key = (a, b) if a < b else (b, a)
        memo = self.compat_memo.get(key)
        if memo is None:
            tree = self.tree
            memo = self._segments_agree(tree.chain_of(a), tree.chain_of(b)) and (
                self._children_match(a, b)
            )
            self.compat_memo[key] = memo
        return memo

    # -- matching of children ------------------------------------------------- #
    def _classes_of_children(self, node: str) -> dict[int, list[str]]:
        by_class: dict[int, list[str]] = defaultdict(list)
        for child in self.tree.children[node]:
            by_class[self.tree.cls[child]].append(child)
        return by_class

    def _bipartite(self, a: str, b: str) -> list[tuple[list[str], list[str], list[list[int]]]]:
        """Per class: children of a, children of b, compatible b-indices per a-child."""
        ca, cb = self._classes_of_children(a), self._classes_of_children(b)
        out = []
        for k, left in ca.items():
            right = cb[k]
            edges = [[j for j, y in enumerate(right) if self._compatible(x, y)] for x in left]
            out.append((left, right, edges))
        return out

    def _children_match(self, a: str, b: str) -> bool:
        return all(
            _perfect_matching(edges, len(right)) is not None
            for _, right, edges in self._bipartite(a, b)
        )

    def _exchange(self, a: str, b: str) -> None:
        """Record that subtrees a and b can be exchanged, down to every segment."""
        key = (a, b) if a < b else (b, a)
        if key in self.explored:
            return
        self.explored.add(key)
        tree = self.tree
        self._union_chains(tree.chain_of(a), tree.chain_of(b))
        self._exchange_children(a, b)

    def _exchange_children(self, a: str, b: str) -> None:
        for left, right, edges in self._bipartite(a, b):
            for i, j in _edges_in_some_perfect_matching(edges, len(right)):
                self._exchange(left[i], right[j])

    def _union_chains(self, a: Sequence[Segment], b: Sequence[Segment]) -> None:
        if len(a) == len(b):
            for x, y in zip(a, b, strict=True):
                self.uf.union(x.id, y.id)
        else:
            first = a[0].id
            for s in (*a, *b):
                self.uf.union(first, s.id)

    # -- compatible sibling pairs --------------------------------------------- #
    def _compatible_pairs(self, members: list[str]) -> Iterator[tuple[str, str]]:
        tree = self.tree
        simple = all(not tree.children[m] and len(tree.chain_of(m)) == 1 for m in members)
        if simple and len(members) >= _SWEEP_MIN_CLASS:
            yield from self._sweep_pairs(members)
            return
        for i, a in enumerate(members):
            for b in members[i + 1 :]:
                if self._compatible(a, b):
                    yield a, b

    def _sweep_pairs(self, members: list[str]) -> Iterator[tuple[str, str]]:
        """Pairs of single-segment leaves within tolerance, by a sorted sweep.

        Sorted by the first compared feature (length, else diameter), if values
        ``v_i`` and ``v_j`` disagree then so do ``v_i`` and every larger ``v_k``
        (the tolerance grows no faster than the gap), so the scan from ``i`` stops
        at the first disagreement. With one feature compared, neighbours in sorted
        order are enough to join the groups. An unknown value agrees with any.
        """
        tol = self.tol
        segs = [(self.tree.chain_of(m)[0], m) for m in members]
        if tol.compares_length:
            key, agree, other = "length", tol.lengths_agree, tol.diameters_agree
            single = tol.diameter is None
        else:
            key, agree, other = "diameter", tol.diameters_agree, tol.lengths_agree
            single = True
        secondary = "diameter" if key == "length" else "length"
        known = sorted(
            (t for t in segs if getattr(t[0], key) is not None), key=lambda t: getattr(t[0], key)
        )
        for i, (s, m) in enumerate(known):
            for t, n in known[i + 1 :]:
                if not agree(getattr(s, key), getattr(t, key)):
                    break
                if other(getattr(s, secondary), getattr(t, secondary)):
                    yield m, n
                    if single:
                        break
        unknown = [m for s, m in segs if getattr(s, key) is None]
        for m in unknown:
            for _, n in segs:
                if n != m and self._compatible(m, n):
                    yield m, n


def _total_length(segments: Sequence[Segment]) -> float | None:
    if any(s.length is None for s in segments):
        return None
    return math.fsum(s.length for s in segments if s.length is not None)


def _mean_diameter(segments: Sequence[Segment]) -> float | None:
    """Length-weighted mean of the known diameters (plain mean if lengths unknown)."""
    known = [s for s in segments if s.diameter is not None]
    if not known:
        return None
    weights = [s.length if s.length is not None else 1.0 for s in known]
    return math.fsum(w * s.diameter for w, s in zip(weights, known, strict=True) if s.diameter) / (
        math.fsum(weights)
    )


def _perfect_matching(edges: list[list[int]], n_right: int) -> list[int] | None:
    """Kuhn's augmenting paths: ``match[j]`` = left index matched to right j."""
    if len(edges) != n_right:
        return None
    match = [-1] * n_right

    def augment(i: int, seen: list[bool]) -> bool:
        for j in edges[i]:
            if not seen[j]:
                seen[j] = True
                if match[j] < 0 or augment(match[j], seen):
                    match[j] = i
                    return True
        return False

    for i in range(len(edges)):
        if not augment(i, [False] * n_right):
            return None
    return match


def _edges_in_some_perfect_matching(edges: list[list[int]], n_right: int) -> list[tuple[int, int]]:
    """Edges (i, j) that belong to at least one perfect matching.

    Given one perfect matching M, an edge outside M lies in another perfect
    matching iff it closes an M-alternating cycle, i.e. both ends are in the same
    strongly connected component of the graph that directs unmatched edges
    left → right and matched edges right → left.
    """
    match = _perfect_matching(edges, n_right)
    if match is None:
        return []
    n_left = len(edges)
    if all(len(e) == n_right for e in edges):
        return [(i, j) for i in range(n_left) for j in range(n_right)]
    # Nodes: left i -> i, right j -> n_left + j.
    graph: list[list[int]] = [[] for _ in range(n_left + n_right)]
    for i, js in enumerate(edges):
        for j in js:
            if match[j] != i:
                graph[i].append(n_left + j)
    for j, i in enumerate(match):
        graph[n_left + j].append(i)
    component = _strongly_connected(graph)
    return [
        (i, j)
        for i, js in enumerate(edges)
        for j in js
        if match[j] == i or component[i] == component[n_left + j]
    ]


def _strongly_connected(graph: list[list[int]]) -> list[int]:
    """Tarjan's algorithm, iterative; returns a component id per node."""
    n = len(graph)
    index = [-1] * n
    low = [0] * n
    on_stack = [False] * n
    comp = [-1] * n
    stack: list[int] = []
    counter = 0
    n_comp = 0
    for start in range(n):
        if index[start] >= 0:
            continue
        work = [(start, 0)]
        while work:
            v, pos = work.pop()
            if pos == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on_stack[v] = True
            if pos < len(graph[v]):
                work.append((v, pos + 1))
                w = graph[v][pos]
                if index[w] < 0:
                    work.append((w, 0))
                elif on_stack[w]:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    comp[w] = n_comp
                    if w == v:
                        break
                n_comp += 1
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return comp
