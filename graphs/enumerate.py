"""The solution space 𝒳 of [Topo23]_: every topological correspondence of T and G.

Algorithm 1 of [Topo23]_ starts a recursive matching (its Algorithm 2) from
every leaf segment ŝ_i of the observed graph G, matched to the design's root
segment s0 with the observed leaf end on the design root. Algorithm 2 descends
the design tree: having matched design segment s (parent p → child c) to
observed segment ŝ entered at observed node a and left at b, it checks that the
numbers of neighbour segments agree (deg_G(b) = deg_T(c)), then matches the
design children of c one-to-one to the other observed segments at b, over every
bijection, recursing into each. A correspondence is kept when every design
segment is matched. (As printed, Algorithm 2 mixes ŝ_i and s_j and iterates the
children of ŝ_i; this module implements the intent described in its text.)

Everything works on the raw graphs: degree-2 nodes are ordinary nodes of
degree 2, no chain is collapsed. With G isomorphic to T the number of solutions
is the number of automorphisms of T (counted with orientation, so a single
segment has two); with G not isomorphic to T there is none.

Strategy
--------
1. Cheap necessary conditions first: equal segment counts and equal degree
   sequences, or the space is empty.
2. Canonical rooted-subtree classes (AHU), computed *jointly* for the design
   segments (the subtree below the child node) and for both directions of every
   observed segment (the subtree beyond its head), with one interning table:
   a class is the multiset of its children's classes. All observed directions
   are classed in two linear passes by rerooting. Design segment s can be
   matched to directed observed segment a → b with every descendant matched
   iff their classes are equal; this subsumes the degree test of Algorithm 2
   and says exactly when a branch of its backtracking has a completion.
3. Counting: the completions of a matched pair depend on the class only;
   A(class) = ∏ m! · A(child class)^m over the child classes occurring m times,
   and |𝒳| = (observed leaf directions of the class of s0) · A(class of s0).
   No permanent is computed and nothing is enumerated.
4. Enumeration: Algorithm 2's backtracking, pruned by the class test (so it
   never enters a dead end), written as one explicit stack over the design
   segments in breadth-first order: no recursion, any depth.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from decimal import Decimal

from graphs.observed import ObservedGraph
from graphs.topology import Topology
from schemas.errors import InvalidGraph, SolutionSpaceTooLarge

__all__ = [
    "Correspondence",
    "count_solutions",
    "find_solution",
    "has_solution",
    "iter_solutions",
]

#: Default for ``iter_solutions(limit=...)``.
DEFAULT_LIMIT = 100_000


@dataclass(frozen=True, slots=True)
class Correspondence:
    """One solution of Algorithms 1–2 of [Topo23]_: a segment-to-segment bijection.

    ``pairs`` holds ``(design segment id, observed segment id, reversed)`` in the
    design's breadth-first order (``pairs[0]`` is s0). ``reversed`` is true when
    the design segment's ``from`` node (:attr:`Segment.design_from`) maps to the
    observed segment's ``to`` end (``ObservedEdge.b``), i.e. the two documents
    write the segment in opposite directions.
    """

    pairs: tuple[tuple[str, str, bool], ...]

    def as_dict(self) -> dict[str, tuple[str, bool]]:
        """The correspondence as a mapping.

        Returns
        -------
        dict of str to (str, bool)
            ``{design segment id: (observed segment id, reversed)}``.
        """
        return {design: (observed, rev) for design, observed, rev in self.pairs}


def iter_solutions(
    topology: Topology, graph: ObservedGraph, *, limit: int = DEFAULT_LIMIT
) -> Iterator[Correspondence]:
    """Enumerate the solution space 𝒳 (Algorithms 1 and 2 of [Topo23]_), lazily.

    Parameters
    ----------
    topology : Topology
        The directed design tree T, rooted at a leaf.
    graph : ObservedGraph
        The undirected observed tree G.
    limit : int, optional
        The most solutions the caller is prepared to receive. The space is
        counted exactly first (:func:`count_solutions`); if it is larger,
        nothing is enumerated.

    Returns
    -------
    Iterator[Correspondence]
        Every full correspondence, one at a time, in a fixed order: by the
        observed segment chosen for each design segment, taken in design
        breadth-first order; root choices follow ``graph.segments`` (the ``from``
        end before the ``to`` end of a segment whose both ends are leaves),
        other choices follow ``graph.incident``. Empty when G does not match T.

    Raises
    ------
    ValueError
        If ``limit`` is not a non-negative integer.
    SolutionSpaceTooLarge
        If the space holds more than ``limit`` solutions (raised by this call,
        before anything is yielded; the message gives the exact count).
    InvalidGraph
        If ``graph`` is not a tree (possible only for a hand-built graph).

    Notes
    -----
    Preparation costs O(n log n) for n segments in practice (O(Σ_v k_v² log k_v)
    at worst, k_v ≤ deg(v) being the number of distinct subtree classes at node
    v); after it the delay between two solutions is O(n + Σ_v deg(v)²), because
    the class test prunes every branch that cannot be completed. The
    generator uses an explicit stack, so long paths do not hit Python's
    recursion limit.

    Examples
    --------
    >>> from graphs.examples import paper_harness
    >>> from graphs.observed import build_observed
    >>> from graphs.topology import build_topology
    >>> from schemas.graph import ObservedGraphSpec
    >>> spec = paper_harness()
    >>> observed = ObservedGraphSpec.model_validate({
    ...     "nodes": [{"id": n.id} for n in spec.nodes],
    ...     "segments": [{"id": s.id, "from": s.from_, "to": s.to, "length": 1.0}
    ...                  for s in spec.segments]})
    >>> len(list(iter_solutions(build_topology(spec), build_observed(observed))))
    8
    """
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 0:
        raise ValueError(f"limit must be a non-negative integer, got {limit!r}")
    problem = _prepare(topology, graph)
    count = _count(problem)
    if count > limit:
        raise SolutionSpaceTooLarge(
            f"the solution space holds {_decimal(count)} correspondences, more than "
            f"the limit of {limit}; count them or find the best one without enumerating"
        )
    return _solutions(problem)


def find_solution(topology: Topology, graph: ObservedGraph) -> Correspondence | None:
    """The first solution of Algorithms 1–2 of [Topo23]_, or ``None`` if there is none.

    The same solution :func:`iter_solutions` yields first, found without
    enumerating the space or checking its size: O(n log n) in practice.

    Parameters
    ----------
    topology : Topology
        The directed design tree T, rooted at a leaf.
    graph : ObservedGraph
        The undirected observed tree G.

    Returns
    -------
    Correspondence or None
        The first correspondence, or ``None`` when G does not match T.

    Raises
    ------
    InvalidGraph
        If ``graph`` is not a tree (possible only for a hand-built graph).
    """
    return next(_solutions(_prepare(topology, graph)), None)


def has_solution(topology: Topology, graph: ObservedGraph) -> bool:
    """Whether the solution space of [Topo23]_ (Algorithms 1–2) is non-empty.

    True exactly when G is isomorphic to T as an undirected tree. O(n log n)
    in practice.

    Parameters
    ----------
    topology : Topology
        The directed design tree T, rooted at a leaf.
    graph : ObservedGraph
        The undirected observed tree G.

    Returns
    -------
    bool
        Whether at least one correspondence exists.

    Raises
    ------
    InvalidGraph
        If ``graph`` is not a tree (possible only for a hand-built graph).
    """
    return _count(_prepare(topology, graph)) > 0


def count_solutions(topology: Topology, graph: ObservedGraph) -> int:
    """The exact size of the solution space of Algorithms 1–2 of [Topo23]_.

    Counted without enumerating: the completions of a matched (design segment,
    directed observed segment) pair depend only on their common subtree class,
    so the count is a product of ``m!`` over groups of ``m`` isomorphic
    siblings (see the module Strategy). Exact for astronomically large spaces
    (a star of 500 identical leaves has 500! solutions). O(n log n) in
    practice, as for :func:`iter_solutions`.

    Parameters
    ----------
    topology : Topology
        The directed design tree T, rooted at a leaf.
    graph : ObservedGraph
        The undirected observed tree G.

    Returns
    -------
    int
        |𝒳|, the number of correspondences (0 when G does not match T).

    Raises
    ------
    InvalidGraph
        If ``graph`` is not a tree (possible only for a hand-built graph).
    """
    return _count(_prepare(topology, graph))


# --------------------------------------------------------------------------- #
# Preparation: canonical subtree classes of T and of both directions of G
#
# Directed observed segment x = 2k + d is segment k = graph.segments[k] taken
# from a to b (d = 0) or from b to a (d = 1); x ^ 1 is its reverse. Its class is
# that of the subtree beyond its head, seen from its tail.


@dataclass(frozen=True, slots=True)
class _Problem:
    """T and G with their classes; ``feasible`` false means no solution at all."""

    topology: Topology
    graph: ObservedGraph
    feasible: bool
    design_class: tuple[int, ...] = ()  # per design segment, BFS order
    observed_class: tuple[int, ...] = ()  # per directed observed segment
    aut: int = 0  # completions of s0 once matched: A(class of s0)


class _Classes:
    """Interning table of rooted-subtree classes (AHU canonical ids)."""

    def __init__(self) -> None:
        self.ids: dict[tuple[tuple[int, int], ...], int] = {}
        self.keys: list[tuple[tuple[int, int], ...]] = []

    def intern(self, children: Counter[int]) -> int:
        key = tuple(sorted((c, m) for c, m in children.items() if m))
        found = self.ids.get(key)
        if found is None:
            found = self.ids[key] = len(self.keys)
            self.keys.append(key)
        return found


def _prepare(topology: Topology, graph: ObservedGraph) -> _Problem:
    if not isinstance(topology, Topology):
        raise TypeError(f"topology must be a graphs.topology.Topology, got {type(topology)!r}")
    if not isinstance(graph, ObservedGraph):
        raise TypeError(f"graph must be a graphs.observed.ObservedGraph, got {type(graph)!r}")
    _check_tree(graph)
    # Cheap necessary conditions: same size, same degree sequence.
    if len(graph.segments) != len(topology.segments):
        return _Problem(topology, graph, feasible=False)
    design_degrees = sorted(topology.degree(n) for n in topology.nodes)
    if design_degrees != sorted(graph.degree(n) for n in graph.nodes):
        return _Problem(topology, graph, feasible=False)

    classes = _Classes()
    design_class = _design_classes(topology, classes)
    observed_class = _observed_classes(graph, classes)

    # A(class) for the classes below s0, children first (their ids are smaller).
    aut: dict[int, int] = {}
    for cls in sorted(set(design_class)):
        total = 1
        for child, m in classes.keys[cls]:
            total *= math.factorial(m) * aut[child] ** m
        aut[cls] = total
    return _Problem(
        topology,
        graph,
        feasible=True,
        design_class=design_class,
        observed_class=observed_class,
        aut=aut[design_class[0]],
    )


def _check_tree(graph: ObservedGraph) -> None:
    """Refuse a hand-built ``ObservedGraph`` that is not one tree."""
    if not graph.segments:
        raise InvalidGraph("the observed graph has no segments", field="segments")
    cycles = len(graph.segments) - len(graph.nodes) + 1
    if cycles != 0:
        raise InvalidGraph(
            f"the observed graph has {len(graph.nodes)} nodes and {len(graph.segments)} "
            "segments; the matcher needs one tree",
            field="segments",
        )


def _design_classes(topology: Topology, classes: _Classes) -> tuple[int, ...]:
    """Class of each design segment's subtree (below its child), bottom-up."""
    index = {s.id: i for i, s in enumerate(topology.segments)}
    out = [0] * len(topology.segments)
    for i in range(len(topology.segments) - 1, -1, -1):  # reverse BFS: children first
        kids = topology.children[topology.segments[i].child]
        out[i] = classes.intern(Counter(out[index[t]] for t in kids))
    return tuple(out)


def _observed_classes(graph: ObservedGraph, classes: _Classes) -> tuple[int, ...]:
    """Class of both directions of every observed segment, by rerooting.

    Pass 1 classes the directions pointing away from an arbitrary root,
    bottom-up; pass 2, top-down, classes each direction w → v pointing back to
    the root as the multiset of all directions leaving v less the one to w
    (computed once per distinct class among v's children).
    """
    head, out_at = _directions(graph)
    start = graph.nodes[0]
    entry: dict[str, int] = {start: -1}  # direction by which BFS reached a node
    order = [start]
    for v in order:
        for x in out_at[v]:
            if x ^ 1 == entry[v]:
                continue
            w = head[x]
            if w in entry:
                raise InvalidGraph("the observed graph contains a cycle", field="segments")
            entry[w] = x
            order.append(w)
    if len(order) != len(graph.nodes):
        raise InvalidGraph("the observed graph is not connected", field="segments")

    cls = [-1] * len(head)
    for v in reversed(order[1:]):
        back = entry[v] ^ 1
        cls[entry[v]] = classes.intern(Counter(cls[x] for x in out_at[v] if x != back))
    for v in order:
        back = entry[v] ^ 1 if entry[v] >= 0 else -1
        full = Counter(cls[x] for x in out_at[v])
        without: dict[int, int] = {}
        for x in out_at[v]:
            if x == back:
                continue
            c = cls[x]
            if c not in without:
                full[c] -= 1
                without[c] = classes.intern(full)
                full[c] += 1
            cls[x ^ 1] = without[c]
    return tuple(cls)


def _directions(graph: ObservedGraph) -> tuple[list[str], dict[str, list[int]]]:
    """Head node of each direction, and the directions leaving each node."""
    index = {e.id: k for k, e in enumerate(graph.segments)}
    head: list[str] = []
    for e in graph.segments:
        head += [e.b, e.a]
    out_at = {
        v: [2 * index[s] + (graph.segments[index[s]].a != v) for s in graph.incident[v]]
        for v in graph.nodes
    }
    return head, out_at


def _count(problem: _Problem) -> int:
    if not problem.feasible:
        return 0
    return len(_root_choices(problem)) * problem.aut


def _root_choices(problem: _Problem) -> list[int]:
    """Algorithm 1: the leaf directions of G that can take s0, in segment order."""
    graph = problem.graph
    target = problem.design_class[0]
    out = []
    for k, e in enumerate(graph.segments):
        for x, tail in ((2 * k, e.a), (2 * k + 1, e.b)):
            if graph.degree(tail) == 1 and problem.observed_class[x] == target:
                out.append(x)
    return out


# --------------------------------------------------------------------------- #
# The one generator


def _solutions(problem: _Problem) -> Iterator[Correspondence]:
    """Algorithms 1–2 as one explicit-stack backtracking over design segments.

    Slot i is design segment ``segments[i]`` (BFS order, so its parent node is
    matched by an earlier slot). Its candidates are the unused directions
    leaving the image of its parent node whose class equals its own: Algorithm
    2's bijections of children, with the branches that have no completion cut.
    """
    if not problem.feasible:
        return
    roots = _root_choices(problem)
    if not roots:
        return
    topology, graph = problem.topology, problem.graph
    segs = topology.segments
    n = len(segs)
    head, out_at = _directions(graph)
    obs_cls = problem.observed_class
    des_cls = problem.design_class
    ids = [e.id for e in graph.segments]
    flip = [s.reversed_in_design for s in segs]

    # Design nodes by index: root 0, segs[i].child is i + 1.
    node_index = {topology.root: 0} | {s.child: i + 1 for i, s in enumerate(segs)}
    parent_of = [node_index[s.parent] for s in segs]
    image: list[str] = [""] * (n + 1)

    groups: dict[tuple[str, int], list[int]] = {}

    def candidates(node: str, c: int) -> list[int]:
        key = (node, c)
        found = groups.get(key)
        if found is None:
            found = groups[key] = [x for x in out_at[node] if obs_cls[x] == c]
        return found

    used = bytearray(len(graph.segments))
    chosen = [-1] * n
    pos = [0] * n
    cands: list[list[int]] = [[] for _ in range(n)]
    cands[0] = roots
    i = 0
    while i >= 0:
        if chosen[i] >= 0:
            used[chosen[i] >> 1] = 0
            chosen[i] = -1
        options, p = cands[i], pos[i]
        while p < len(options) and used[options[p] >> 1]:
            p += 1
        if p == len(options):
            i -= 1
            continue
        x = options[p]
        pos[i] = p + 1
        chosen[i] = x
        used[x >> 1] = 1
        if i == 0:
            image[0] = head[x ^ 1]
        image[i + 1] = head[x]
        if i == n - 1:
            yield Correspondence(
                tuple(
                    (segs[j].id, ids[y >> 1], bool(y & 1) != flip[j]) for j, y in enumerate(chosen)
                )
            )
            continue
        i += 1
        cands[i] = candidates(image[parent_of[i]], des_cls[i])
        pos[i] = 0


def _decimal(n: int) -> str:
    """``n`` in decimal, however long (``str`` refuses above 4300 digits)."""
    return str(Decimal(n))
