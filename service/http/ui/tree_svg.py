"""A design drawn as a tree: the root leaf on the left, ends stacked down the right.

Every segment is one ``<g data-segment="<id>">`` (a line and its label), with the class
``ambiguous`` where the segment is ambiguous at the page's tolerance, and its stroke coloured
by its ambiguity class: the contract screen scrapers and the browser tests read. The layout is
a layered tree (x: segments from the root, y: the mean of the ends below), computed without
recursion so a long chain draws as well as a bushy harness.
"""

from __future__ import annotations

from collections import defaultdict, deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from service.http.ui.html import esc

__all__ = ["GROUP_COLOURS", "MAX_DRAWN", "Layout", "layout", "tree_svg"]

#: Ambiguity classes get these strokes in turn; segments told apart stay grey.
GROUP_COLOURS = (
    "#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
    "#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39",
)  # fmt: skip
UNIQUE_COLOUR = "#9aa0a6"
#: Above this many segments the page lists the groups but does not draw the tree.
MAX_DRAWN = 5000
_DX, _DY, _PAD = 150.0, 34.0, 40.0


@dataclass(frozen=True, slots=True)
class Layout:
    """Node positions (pixels) and which segments are tree edges (the rest close cycles)."""

    position: dict[str, tuple[float, float]]
    tree_edges: frozenset[str]
    width: float
    height: float


def layout(document: Mapping[str, Any]) -> Layout:
    """Place the nodes of a design document (Loom JSON): breadth first from the root leaf."""
    nodes = [n["id"] for n in document.get("nodes", [])]
    segments = document.get("segments", [])
    around: dict[str, list[tuple[str, str]]] = defaultdict(list)
    for s in segments:
        around[s["from"]].append((s["id"], s["to"]))
        around[s["to"]].append((s["id"], s["from"]))
    leaves = [n for n in nodes if len(around[n]) == 1]
    first = document.get("root") or (leaves[0] if leaves else (nodes[0] if nodes else None))
    order = [first, *nodes] if first is not None else nodes
    depth: dict[str, int] = {}
    children: dict[str, list[str]] = defaultdict(list)
    tree: set[str] = set()
    visit: list[str] = []
    starts: list[str] = []
    for start in order:
        if start in depth:
            continue
        starts.append(start)
        depth[start] = 0
        queue = deque([start])
        while queue:
            node = queue.popleft()
            visit.append(node)
            for segment, other in around[node]:
                if other not in depth:
                    depth[other] = depth[node] + 1
                    children[node].append(other)
                    tree.add(segment)
                    queue.append(other)
    y: dict[str, float] = {}
    slot = 0
    for node in _post_order(starts, children):
        below = children[node]
        if below:
            y[node] = sum(y[c] for c in below) / len(below)
        else:
            y[node] = _PAD + slot * _DY
            slot += 1
    position = {n: (_PAD + depth[n] * _DX, y[n]) for n in visit}
    width = _PAD * 2 + max(depth.values(), default=0) * _DX + 120
    return Layout(position, frozenset(tree), width, _PAD * 2 + max(slot - 1, 0) * _DY)


def _post_order(roots: Sequence[str], children: Mapping[str, list[str]]) -> list[str]:
    """Children before parents, siblings in their order (no recursion)."""
    out: list[str] = []
    for root in roots:
        stack: list[tuple[str, int]] = [(root, 0)]
        while stack:
            node, index = stack.pop()
            below = children.get(node, [])
            if index < len(below):
                stack.append((node, index + 1))
                stack.append((below[index], 0))
            else:
                out.append(node)
    return out


def tree_svg(
    document: Mapping[str, Any],
    groups: Sequence[Sequence[str]],
    *,
    ambiguous: bool,
) -> str:
    """The design as SVG; ``groups`` are the ambiguity classes (segments in one look alike).

    ``ambiguous``: whether the groups' segments carry the class ``ambiguous`` (the groups of a
    tolerance) or are only coloured.
    """
    colour = {s: GROUP_COLOURS[i % len(GROUP_COLOURS)] for i, g in enumerate(groups) for s in g}
    where = layout(document)
    units = document.get("units", "m")
    parts = []
    for s in document.get("segments", []):
        sid = s["id"]
        (x0, y0), (x1, y1) = where.position[s["from"]], where.position[s["to"]]
        if x1 < x0 or (x1 == x0 and y1 < y0):
            (x0, y0), (x1, y1) = (x1, y1), (x0, y0)
        klass = "segment" + (" ambiguous" if ambiguous and sid in colour else "")
        klass += "" if sid in where.tree_edges else " cycle"
        stroke = colour.get(sid, UNIQUE_COLOUR)
        length = s.get("length")
        label = sid if length is None else f"{sid} · {length:g} {units}"
        parts.append(
            f'<g class="{klass}" data-segment="{esc(sid)}"><title>{esc(label)}</title>'
            f'<line x1="{x0:.1f}" y1="{y0:.1f}" x2="{x1:.1f}" y2="{y1:.1f}" '
            f'stroke="{stroke}"/>'
            f'<text x="{(x0 + x1) / 2:.1f}" y="{(y0 + y1) / 2 - 5:.1f}">{esc(label)}</text></g>'
        )
    for node, (x, y) in where.position.items():
        parts.append(
            f'<g class="node" data-node="{esc(node)}"><circle cx="{x:.1f}" cy="{y:.1f}" r="5"/>'
            f'<text x="{x + 8:.1f}" y="{y + 14:.1f}">{esc(node)}</text></g>'
        )
    return (
        f'<svg class="tree" xmlns="http://www.w3.org/2000/svg" role="img" '
        f'aria-label="design tree" width="{where.width:.0f}" height="{where.height + 20:.0f}" '
        f'viewBox="0 0 {where.width:.0f} {where.height + 20:.0f}">{"".join(parts)}</svg>'
    )
