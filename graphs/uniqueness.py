"""Topological uniqueness ζ of a harness design (Eq. 3 of [Topo23]_) and beyond.

A camera sees branch points and ends, not the degree-2 "inliner" nodes, so
uniqueness is computed on the design *as seen*: every chain of design segments
through inliners is one visible segment. The automorphisms of that collapsed,
undirected tree are exactly the correspondences that topology alone cannot rule
out (with an observed graph isomorphic to the design, the solution space of
[Topo23]_, Algorithms 1–2, has one solution per automorphism).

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
Beyond [Topo23]_: a design segment is *ambiguous* when some automorphism moves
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
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import decimal
import math
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from decimal import Decimal

from graphs._collapsed_tree import CollapsedTree, flip_pairs, sorted_groups
from graphs._matchings import UnionFind, edges_in_some_perfect_matching, perfect_matching
from graphs.collector import collector_paused
from graphs.recursion import ensure_recursion_limit
from graphs.topology import Segment, Topology

__all__ = [
    "Tolerances",
    "Uniqueness",
    "UniquenessStructure",
    "count_automorphisms",
    "format_count",
    "uniqueness",
    "uniqueness_structure",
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
        """Whether any feature is compared at all.

        Returns
        -------
        bool
            True when at least one tolerance is given.
        """
        return any(v is not None for v in (self.length_abs, self.length_rel, self.diameter))

    @property
    def compares_length(self) -> bool:
        """Whether lengths are compared.

        Returns
        -------
        bool
            True when ``length_abs`` or ``length_rel`` is given.
        """
        return self.length_abs is not None or self.length_rel is not None

    def lengths_agree(self, a: float | None, b: float | None) -> bool:
        """Whether two lengths look alike (see the class notes).

        Parameters
        ----------
        a, b : float or None
            Lengths in metres; ``None`` for unknown.

        Returns
        -------
        bool
            True within tolerance, or when either is unknown or lengths are not compared.
        """
        if a is None or b is None or not self.compares_length:
            return True
        tol = max(self.length_abs or 0.0, (self.length_rel or 0.0) * max(a, b))
        return abs(a - b) <= tol

    def diameters_agree(self, a: float | None, b: float | None) -> bool:
        """Whether two diameters look alike (see the class notes).

        Parameters
        ----------
        a, b : float or None
            Diameters in metres; ``None`` for unknown.

        Returns
        -------
        bool
            True within tolerance, or when either is unknown or diameters are not compared.
        """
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
        """Design segments that topology alone identifies.

        Returns
        -------
        tuple of str
            The ids of the segments in singleton orbits, sorted.
        """
        return tuple(sorted(o[0] for o in self.orbits if len(o) == 1))


@dataclass(frozen=True, slots=True)
class UniquenessStructure:
    """The tolerance-independent part of :func:`uniqueness`: collapsed tree, ζ, orbits."""

    tree: CollapsedTree
    result: Uniqueness
    segments: int


def uniqueness_structure(topology: Topology) -> UniquenessStructure:
    """The collapsed tree, ζ, automorphisms and orbits: what every tolerance shares.

    Parameters
    ----------
    topology : Topology
        A harness tree.

    Returns
    -------
    UniquenessStructure
        To pass to :func:`uniqueness` as ``structure`` for each tolerance asked.
    """
    tree = CollapsedTree.from_topology(topology)
    orbits = tree.segment_orbits()
    fixed = sum(1 for o in orbits if len(o) == 1)
    k = len(topology.segments)
    result = Uniqueness(zeta=fixed / k, automorphisms=tree.automorphisms(), orbits=orbits)
    return UniquenessStructure(tree, result, k)


def uniqueness(
    topology: Topology,
    *,
    tolerances: Tolerances | None = None,
    structure: UniquenessStructure | None = None,
) -> Uniqueness:
    """ζ, the automorphism count and orbits of a design; feature-aware ζ on request.

    Parameters
    ----------
    topology : Topology
        A harness tree (see :func:`graphs.topology.build_topology`).
    tolerances : Tolerances, optional
        With any tolerance set, also compute ``zeta_feature`` and the
        ``ambiguous`` groups.
    structure : UniquenessStructure, optional
        :func:`uniqueness_structure` of ``topology``, computed once and shared
        by every tolerance (the service caches it per design version).

    Returns
    -------
    Uniqueness
        ``zeta`` = (design segments fixed by every automorphism) / k (Eq. 3 of
        [Topo23]_), the automorphism count, the segment orbits and, with
        tolerances, ``zeta_feature`` and the ``ambiguous`` groups.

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

    The harness of [Topo23]_ (Fig. 2): only s1 is unique, ζ = 1/9; its lengths
    (Fig. 7) tell every segment apart within 1 cm:

    >>> from graphs.examples import paper_harness
    >>> paper = build_topology(paper_harness())
    >>> u = uniqueness(paper, tolerances=Tolerances(length_abs=0.01))
    >>> u.zeta == 1 / 9, u.automorphisms, u.unique, u.zeta_feature
    (True, 8, ('s1',), 1.0)
    """
    with collector_paused():
        structure = structure or uniqueness_structure(topology)
        tree, result, k = structure.tree, structure.result, structure.segments
        orbits = result.orbits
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
    """The exact number of automorphisms of the design as seen (inliners collapsed).

    Parameters
    ----------
    topology : Topology
        A harness tree.

    Returns
    -------
    int
        |Aut| of the collapsed tree (step 3 of the module Strategy); exact, however large.
    """
    return CollapsedTree.from_topology(topology).automorphisms()


def format_count(n: int) -> str:
    """A possibly astronomically large integer as a decimal string.

    ``str(int)`` refuses more than 4,300 digits (a process-wide limit that is not
    ours to change in a threaded service); ``Decimal`` converts exactly.

    Parameters
    ----------
    n : int
        An integer, e.g. an automorphism count.

    Returns
    -------
    str
        Its decimal digits.
    """
    if n < 0:
        return "-" + format_count(-n)
    with decimal.localcontext() as ctx:  # exact: as many digits as it takes
        ctx.prec, ctx.Emax = decimal.MAX_PREC, decimal.MAX_EMAX
        return str(_to_decimal(n, {}))


def _to_decimal(n: int, powers: dict[int, Decimal]) -> Decimal:
    """``Decimal(n)`` by halves: libmpdec multiplies big numbers fast; ``Decimal(int)``
    is quadratic (100,000!, 456,574 digits: 0.4 s instead of 8 s, holding the GIL)."""
    bits = n.bit_length()
    if bits <= 20_000:
        return Decimal(n)
    half = bits // 2
    if half not in powers:
        powers[half] = Decimal(2) ** half
    high = _to_decimal(n >> half, powers)
    return high * powers[half] + _to_decimal(n & ((1 << half) - 1), powers)


# --------------------------------------------------------------------------- #
# Feature-aware ambiguity


class _FeatureAmbiguity:
    """Which design segments tolerance-respecting automorphisms can move."""

    def __init__(self, tree: CollapsedTree, tolerances: Tolerances) -> None:
        self.tree = tree
        self.tol = tolerances
        self.compat_memo: dict[tuple[str, str], bool] = {}
        self.explored: set[tuple[str, str]] = set()
        self.uf = UnionFind()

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
                for pair in flip_pairs(central):
                    if len(pair) == 2:
                        self.uf.union(*pair)
                self._exchange_children(a, b)
        return sorted_groups([g for g in self.uf.groups() if len(g) > 1])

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
            perfect_matching(edges, len(right)) is not None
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
            for i, j in edges_in_some_perfect_matching(edges, len(right)):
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
            for j in range(i + 1, len(known)):  # an index, not a slice: no quadratic copying
                t, n = known[j]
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
