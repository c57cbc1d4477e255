"""Bipartite and union-find helpers of the feature-aware uniqueness (:mod:`graphs.uniqueness`).

Which children of two sibling sub-trees can be paired is a bipartite matching question: a
pairing exists iff the compatibility graph has a perfect matching (Kuhn's augmenting paths), and
a pair can be exchanged by some tolerance-respecting automorphism iff its edge lies in some
perfect matching (an M-alternating cycle: Tarjan's strongly connected components). The groups
of segments such automorphisms exchange are closed transitively with a union-find.
"""

from __future__ import annotations

from collections import defaultdict

__all__ = ["UnionFind", "edges_in_some_perfect_matching", "perfect_matching", "strongly_connected"]


class UnionFind:
    """Disjoint sets of strings, with path compression."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}

    def find(self, x: str) -> str:
        """The representative of ``x``'s set (``x`` joins as a singleton if new)."""
        parent = self.parent
        parent.setdefault(x, x)
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:
            parent[x], x = root, parent[x]
        return root

    def union(self, a: str, b: str) -> None:
        """Join the sets of ``a`` and ``b``."""
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[ra] = rb

    def groups(self) -> list[list[str]]:
        """Every set, as a list of its members."""
        out: dict[str, list[str]] = defaultdict(list)
        for x in list(self.parent):
            out[self.find(x)].append(x)
        return list(out.values())


def perfect_matching(edges: list[list[int]], n_right: int) -> list[int] | None:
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


def edges_in_some_perfect_matching(edges: list[list[int]], n_right: int) -> list[tuple[int, int]]:
    """Edges (i, j) that belong to at least one perfect matching.

    Given one perfect matching M, an edge outside M lies in another perfect
    matching iff it closes an M-alternating cycle, i.e. both ends are in the same
    strongly connected component of the graph that directs unmatched edges
    left → right and matched edges right → left.
    """
    match = perfect_matching(edges, n_right)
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
    component = strongly_connected(graph)
    return [
        (i, j)
        for i, js in enumerate(edges)
        for j in js
        if match[j] == i or component[i] == component[n_left + j]
    ]


def strongly_connected(graph: list[list[int]]) -> list[int]:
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
