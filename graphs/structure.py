"""Structural checks shared by designs and observed graphs.

Both are lists of nodes and of segments ``(id, from, to)``; both must have
segments, unique ids, defined end nodes, no self-loops and one connected piece,
and lengths whose total is a finite number (each may be finite while their sum
is not: a thousand segments of 1e308 m). Each failure names the offending
element, as ``segments[3].to``.
"""

from __future__ import annotations

import math
import sys
from collections import Counter, defaultdict, deque
from collections.abc import Iterable, Mapping, Sequence

from schemas.errors import LoomError

__all__ = [
    "Edge",
    "check_structure",
    "count_cycles",
    "degrees",
    "raise_problems",
    "total_length",
    "tree_centre",
]

#: ``(segment id, from node, to node)``
Edge = tuple[str, str, str]


def raise_problems(problems: Sequence[tuple[str | None, str]], error: type[LoomError]) -> None:
    """Raise ``error`` for the first problem, keeping all of them.

    Parameters
    ----------
    problems : sequence of (str or None, str)
        ``(field, message)`` pairs, at least one; the field names the element
        (``segments[3].to``), or is ``None``.
    error : type of LoomError
        The exception to raise.

    Raises
    ------
    LoomError
        Always: ``error`` with the first message, its field and every problem.
    """
    field, message = problems[0]
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    raise error(message + more, field=field, problems=list(problems))


def total_length(
    lengths: Sequence[float | None], *, scale: float = 1.0, error: type[LoomError]
) -> float:
    """The sum of the known lengths, refusing a sum that is not a finite float.

    Parameters
    ----------
    lengths : sequence of float or None
        Each segment's length, in document order (``None`` = unknown, left out).
    scale : float, optional
        Factor applied to each length (document units to metres).
    error : type of LoomError
        The exception to raise.

    Returns
    -------
    float
        ``math.fsum`` of the known lengths, each times ``scale``.

    Raises
    ------
    LoomError
        ``error`` naming ``segments[i].length``, the first segment at which the running
        total leaves the range of a float.
    """
    known = [x * scale for x in lengths if x is not None]
    try:
        total = math.fsum(known)
    except OverflowError:
        total = math.inf
    if math.isfinite(total):
        return total
    running = 0.0
    overflow_at = len(lengths) - 1
    for i, x in enumerate(lengths):
        running += (x or 0.0) * scale
        if not math.isfinite(running):
            overflow_at = i
            break
    raise error(
        f"the segment lengths add up to more than a float can hold "
        f"({sys.float_info.max:.3g}) from this segment on",
        field=f"segments[{overflow_at}].length",
    )


def degrees(edges: Sequence[Edge]) -> Counter[str]:
    """Number of segments at each node.

    Parameters
    ----------
    edges : sequence of Edge
        ``(segment id, from node, to node)`` triples.

    Returns
    -------
    Counter of str
        Node id → degree (nodes on no edge are absent).
    """
    degree: Counter[str] = Counter()
    for _, a, b in edges:
        degree[a] += 1
        degree[b] += 1
    return degree


def _duplicates(ids: Sequence[str]) -> list[tuple[int, str]]:
    seen: set[str] = set()
    out = []
    for i, x in enumerate(ids):
        if x in seen:
            out.append((i, x))
        seen.add(x)
    return out


def count_cycles(nodes: Sequence[str], edges: Sequence[Edge]) -> int:
    """Independent cycles (edges − nodes + components), by union-find.

    Parameters
    ----------
    nodes : sequence of str
        Every node id (each end of ``edges`` among them).
    edges : sequence of Edge
        ``(segment id, from node, to node)`` triples.

    Returns
    -------
    int
        The cycle rank; 0 for a forest.
    """
    parent = {n: n for n in nodes}

    def find(x: str) -> str:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    cycles = 0
    for _, a, b in edges:
        ra, rb = find(a), find(b)
        if ra == rb:
            cycles += 1
        else:
            parent[ra] = rb
    return cycles


def _components(nodes: Sequence[str], edges: Sequence[Edge]) -> list[set[str]]:
    adjacency: dict[str, list[str]] = defaultdict(list)
    for _, a, b in edges:
        adjacency[a].append(b)
        adjacency[b].append(a)
    seen: set[str] = set()
    components = []
    for n in nodes:
        if n in seen:
            continue
        comp = {n}
        queue = deque([n])
        while queue:
            x = queue.popleft()
            for y in adjacency[x]:
                if y not in comp:
                    comp.add(y)
                    queue.append(y)
        seen |= comp
        components.append(comp)
    return components


def check_structure(
    nodes: Sequence[str], edges: Sequence[Edge], *, error: type[LoomError], what: str
) -> None:
    """Check segments exist, ids are unique, ends are defined, one piece.

    Parameters
    ----------
    nodes : sequence of str
        The node ids, in document order.
    edges : sequence of Edge
        ``(segment id, from node, to node)`` triples, in document order.
    error : type of LoomError
        The exception raised for a failure.
    what : str
        Names the object in messages ("design", "observed graph").

    Raises
    ------
    LoomError
        ``error``, naming the first offending element and listing all of them.
    """
    problems: list[tuple[str | None, str]] = []
    if not edges:
        problems.append(("segments", f"a {what} needs at least one segment"))
    for i, dup in _duplicates(nodes):
        problems.append((f"nodes[{i}].id", f"duplicate node id {dup!r}"))
    for i, dup in _duplicates([e[0] for e in edges]):
        problems.append((f"segments[{i}].id", f"duplicate segment id {dup!r}"))
    known = set(nodes)
    for i, (sid, a, b) in enumerate(edges):
        for end, ref in (("from", a), ("to", b)):
            if ref not in known:
                problems.append((f"segments[{i}].{end}", f"node {ref!r} is not defined"))
        if a == b:
            problems.append((f"segments[{i}]", f"segment {sid!r} starts and ends at {b!r}"))
    if problems:
        raise_problems(problems, error)

    components = _components(nodes, edges)
    if len(components) > 1:
        main = max(components, key=len)
        stray = sorted(min(c) for c in components if c is not main)
        raise_problems(
            [
                (
                    "segments",
                    f"the {what} has {len(components)} separate pieces; nodes "
                    f"{', '.join(repr(n) for n in stray[:5])} are not connected to the rest",
                )
            ],
            error,
        )


def tree_centre(neighbours: Mapping[str, Iterable[str]]) -> list[str]:
    """The one or two centre nodes of a tree, by peeling leaves layer by layer.

    Ties are broken by sorting, so the result does not depend on the order of
    the input.

    Parameters
    ----------
    neighbours : mapping of str to iterable of str
        Every node of the tree → its neighbours.

    Returns
    -------
    list of str
        The centre node, or the two centres (sorted) of a bicentral tree.
    """
    adjacency = {n: list(a) for n, a in neighbours.items()}
    degree = {n: len(a) for n, a in adjacency.items()}
    remaining = len(degree)
    layer = sorted(n for n, d in degree.items() if d <= 1)
    while remaining > 2:
        remaining -= len(layer)
        nxt = []
        for leaf in layer:
            for other in adjacency[leaf]:
                degree[other] -= 1
                if degree[other] == 1:
                    nxt.append(other)
        layer = sorted(nxt)
    return layer
