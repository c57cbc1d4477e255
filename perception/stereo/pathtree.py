"""A mutable tree of pixel paths: the edits that turn a thinned skeleton into the harness.

The skeleton tree is built and pruned by a handful of edits on node-to-node pixel paths:
contract a short segment into one node (thinning splits a junction of degree 4–7 into several
degree-3 nodes close together), drop a leaf segment, and join the two segments left at a node
of degree 2. :class:`PathTree` holds the paths while they are edited; :mod:`perception.stereo.tree`
decides which edits to make and freezes the result. Paths are ``(row, col)`` pixel arrays, each
ordered from its first node to its second. The pixels of nodes made by a contraction are kept
(``merged``): the lengths of the segments that meet there are less certain (each was extended
along part of the contracted path), which the observed graph's ``length_std`` says.

While crossings are resolved (:mod:`perception.stereo.crossings`) the paths form a graph with
cycles (a harness lying across itself makes loops in its skeleton): :meth:`PathTree.cycle_segments`
finds the segments on a cycle, the small edits (``trim_end``, ``add_segment``, ``join_at``, …)
rewire a junction into the cables passing through it, and :meth:`PathTree.cut_cycles` opens
whatever cycle is left, so the result is a tree again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import NDArray

__all__ = ["LengthOf", "PathTree"]

#: A function giving the length of a segment from its ordered pixels.
LengthOf = Callable[[NDArray[np.intp]], float]


class PathTree:
    """A mutable tree of pixel paths for the merge and prune steps.

    Parameters
    ----------
    nodes : dict of int to (int, int)
        Node id → pixel ``(row, col)``.
    segs : list of (int, int, (N, 2) ndarray of intp)
        The segments: first node, second node, and the pixel path from the first to the
        second. They are keyed by their index here; a joined segment gets a new key.
    merged : iterable of (int, int), optional
        Pixels of nodes an earlier contraction made (:attr:`merged`).
    """

    def __init__(
        self,
        nodes: dict[int, tuple[int, int]],
        segs: list[tuple[int, int, NDArray[np.intp]]],
        merged: Iterable[tuple[int, int]] = (),
    ) -> None:
        self.nodes = {k: (int(v[0]), int(v[1])) for k, v in nodes.items()}
        self.segs: dict[int, tuple[int, int, NDArray[np.intp]]] = dict(enumerate(segs))
        self._next = len(segs)
        self._next_node = max(self.nodes, default=-1) + 1
        #: Pixels ``(row, col)`` where a contraction put a node (a junction merged from several
        #: branch points); a pixel stays listed after its node is gone, so ask per node.
        self.merged: set[tuple[int, int]] = {(int(r), int(c)) for r, c in merged}

    def degrees(self) -> dict[int, int]:
        """The degree of every node.

        Returns
        -------
        dict of int to int
            Node id → number of segments at it.
        """
        deg = dict.fromkeys(self.nodes, 0)
        for a, b, _ in self.segs.values():
            deg[a] += 1
            deg[b] += 1
        return deg

    def merge_junctions(
        self, length: LengthOf, limit: Callable[[tuple[int, int], tuple[int, int]], float]
    ) -> None:
        """Contract short segments between two branch nodes (one node of true degree).

        Shortest first, one at a time, until none is shorter than its limit.

        Parameters
        ----------
        length : callable
            Segment length from its pixels.
        limit : callable
            ``limit(pixel_a, pixel_b)``: the longest segment between branch nodes at these
            pixels that is contracted, in the units of ``length``.
        """
        known: dict[int, tuple[NDArray[np.intp], float]] = {}  # key -> (its pixels, length)

        def length_of(k: int, p: NDArray[np.intp]) -> float:
            hit = known.get(k)
            if hit is None or hit[0] is not p:  # measured again only once contract() changed it
                hit = known[k] = (p, length(p))
            return hit[1]

        while True:
            deg = self.degrees()
            short = [
                (length_of(k, p), k)
                for k, (a, b, p) in self.segs.items()
                if a != b
                and deg[a] >= 3
                and deg[b] >= 3
                and length_of(k, p) < limit(self.nodes[a], self.nodes[b])
            ]
            if not short:
                return
            self.contract(min(short)[1])

    def contract(self, k: int) -> None:
        """Merge the two ends of segment ``k`` into one node, in the segment's middle.

        Parameters
        ----------
        k : int
            The segment's key.
        """
        a, b, rc = self.segs.pop(k)  # rc runs a → b
        # the merged node sits at the middle of the contracted path; every segment of
        # a and of b is extended to it along that path (not one side by all of it)
        mid = len(rc) // 2
        to_a, to_b = rc[: mid + 1][::-1], rc[mid:]  # from the middle to a, to b
        for key, (x, y, q) in list(self.segs.items()):
            for node, lead in ((a, to_a), (b, to_b)):
                if x == node:
                    q = _without_detours(np.concatenate([lead, q[1:]]), head=len(lead))
                    x = -1
                if y == node:
                    q = _without_detours(np.concatenate([q, lead[::-1][1:]]), tail=len(lead))
                    y = -1
            self.segs[key] = (a if x == -1 else x, a if y == -1 else y, q)
        self.nodes[a] = (int(rc[mid][0]), int(rc[mid][1]))
        self.merged.add(self.nodes[a])
        del self.nodes[b]

    def slide(self, k: int, node: int, count: int) -> None:
        """Move ``node`` ``count`` pixels back along segment ``k``, which it ends.

        The node's other segments are extended along the pixels it leaves, so they still
        meet there; where ``k`` has no pixel left, its other end becomes the node (the two
        merge). The new position is listed in :attr:`merged`, as a contraction's is.

        Parameters
        ----------
        k : int
            A segment ending at ``node`` (not at both ends).
        node : int
        count : int
            Pixels to move, ≥ 1.
        """
        a, b, path = self.segs[k]
        if a == b or node not in (a, b) or count < 1:
            raise ValueError(f"cannot slide node {node} along segment {k}")
        rc = path if b == node else path[::-1]  # from the other end to the node
        other = a if b == node else b
        stop = max(len(rc) - 1 - count, 0)
        lead = rc[stop:]  # from the new position to the node's pixel
        if stop == 0:
            del self.segs[k]
            target = other
        else:
            self.segs[k] = (
                (other, node, rc[: stop + 1]) if b == node else (node, other, rc[: stop + 1][::-1])
            )
            target = node
        for key, (x, y, q) in list(self.segs.items()):
            if key == k:
                continue
            if x == node:
                q, x = _without_detours(np.concatenate([lead, q[1:]]), head=len(lead)), target
            if y == node:
                q, y = _without_detours(np.concatenate([q, lead[::-1][1:]]), tail=len(lead)), target
            self.segs[key] = (x, y, q)
        if target != node:
            del self.nodes[node]
        self.nodes[target] = (int(lead[0][0]), int(lead[0][1]))
        self.merged.add(self.nodes[target])

    def reroute_end(self, k: int, node: int, pixels: NDArray[np.intp], keep_from: int) -> None:
        """Replace the start of segment ``k`` at ``node`` by ``pixels``.

        Parameters
        ----------
        k : int
            A segment ending at ``node`` (not at both ends).
        node : int
        pixels : (M, 2) ndarray of intp
            The new way out of ``node``: from its pixel to the segment's pixel ``keep_from``
            (counted from ``node``'s end), both included.
        keep_from : int
            The first pixel of the old path, from ``node``'s end, that is kept.
        """
        a, b, path = self.segs[k]
        if a == b or node not in (a, b) or not 0 <= keep_from < len(path):
            raise ValueError(f"cannot reroute segment {k} at node {node}")
        out = path if a == node else path[::-1]
        if tuple(pixels[0]) != self.nodes[node] or tuple(pixels[-1]) != tuple(out[keep_from]):
            raise ValueError("the new pixels must run from the node to the kept path")
        out = np.concatenate([pixels, out[keep_from + 1 :]])
        self.segs[k] = (a, b, out if a == node else out[::-1])

    def drop_spurs(self, length: LengthOf, limit: float) -> None:
        """Remove leaf segments shorter than ``limit`` at branch nodes, shortest first.

        One at a time: where thinning forks at a blunt tip, dropping the shorter prong
        dissolves the fork and the longer one becomes the cable's end, as it should.

        Parameters
        ----------
        length : callable
            Segment length from its pixels.
        limit : float
            In the units of ``length``.
        """
        known: dict[int, tuple[NDArray[np.intp], float]] = {}  # key -> (its pixels, length)

        def length_of(k: int, p: NDArray[np.intp]) -> float:
            hit = known.get(k)
            if hit is None or hit[0] is not p:  # measured again only where a path changed
                hit = known[k] = (p, length(p))
            return hit[1]

        while True:
            deg = self.degrees()
            spurs = [
                (length_of(k, p), k)
                for k, (a, b, p) in self.segs.items()
                if (deg[a] == 1) != (deg[b] == 1) and max(deg[a], deg[b]) >= 3
            ]
            spurs = [sk for sk in spurs if sk[0] < limit]
            if not spurs:
                return
            self.remove_leaf(min(spurs)[1])

    def remove_leaf(self, key: int) -> None:
        """Drop a leaf segment; a node left with two segments joins them into one.

        Parameters
        ----------
        key : int
            The segment's key.
        """
        a, b, _ = self.segs.pop(key)
        deg = self.degrees()
        for node in (a, b):
            if deg.get(node, 0) == 0:
                self.nodes.pop(node, None)
        for node in (a, b):
            if deg.get(node, 0) == 2:
                self._dissolve(node)

    def copy(self) -> PathTree:
        """An independent copy (the pixel arrays are shared: edits never write into them).

        Returns
        -------
        PathTree
        """
        other = PathTree({}, [], self.merged)
        other.nodes = dict(self.nodes)
        other.segs = dict(self.segs)
        other._next, other._next_node = self._next, self._next_node
        return other

    def add_node(self, pixel: tuple[int, int]) -> int:
        """A new node at ``pixel``, with no segment yet.

        Parameters
        ----------
        pixel : (int, int)
            ``(row, col)``.

        Returns
        -------
        int
            Its id, unused so far.
        """
        node = self._next_node
        self._next_node += 1
        self.nodes[node] = (int(pixel[0]), int(pixel[1]))
        return node

    def add_segment(self, a: int, b: int, pixels: NDArray[np.intp]) -> int:
        """A new segment from node ``a`` to node ``b`` along ``pixels``.

        Parameters
        ----------
        a, b : int
            Existing nodes; ``pixels`` runs from ``a``'s pixel to ``b``'s.
        pixels : (N, 2) ndarray of intp

        Returns
        -------
        int
            Its key.
        """
        key = self._next
        self._next += 1
        self.segs[key] = (a, b, pixels)
        return key

    def remove_segment(self, key: int) -> None:
        """Drop a segment; its nodes stay, whatever their degree now.

        Parameters
        ----------
        key : int
        """
        del self.segs[key]

    def remove_node(self, node: int) -> None:
        """Drop a node that no segment touches any more.

        Parameters
        ----------
        node : int

        Raises
        ------
        ValueError
            A segment still ends at it.
        """
        if any(node in (a, b) for a, b, _ in self.segs.values()):
            raise ValueError(f"node {node} still has segments")
        del self.nodes[node]

    def trim_end(self, key: int, side: int, count: int) -> int:
        """Cut ``count`` pixels off one end of a segment, which then ends at a new node.

        Parameters
        ----------
        key : int
            The segment; it keeps its key.
        side : {0, 1}
            ``0`` for the end at its first node, ``1`` for the end at its second.
        count : int
            Pixels dropped, ≥ 0 and leaving at least two.

        Returns
        -------
        int
            The new node, at the segment's new end pixel; the old end node stays.
        """
        a, b, p = self.segs[key]
        if not 0 <= count <= len(p) - 2:
            raise ValueError(f"cannot cut {count} of the {len(p)} pixels of segment {key}")
        if side == 0:
            p = p[count:]
            a = self.add_node((int(p[0][0]), int(p[0][1])))
            self.segs[key] = (a, b, p)
            return a
        p = p[: len(p) - count]
        b = self.add_node((int(p[-1][0]), int(p[-1][1])))
        self.segs[key] = (a, b, p)
        return b

    def join_at(self, node: int) -> None:
        """Join the two segments at a node of degree 2 into one, and drop the node.

        Nothing happens where both ends of one segment meet there (a closed ring).

        Parameters
        ----------
        node : int
            Of degree 2.
        """
        if sum(node in (a, b) for a, b, _ in self.segs.values()) == 2:
            self._dissolve(node)

    def cycle_segments(self) -> set[int]:
        """The segments that lie on a cycle of the graph (those whose removal disconnects
        nothing): a self-loop, and every segment on the tree path that a chord of a spanning
        forest closes.

        Returns
        -------
        set of int
            Segment keys; empty for a tree.
        """
        parent, depth, chords = self._spanning_forest()
        on: set[int] = set()
        for key in chords:
            a, b, _ = self.segs[key]
            on.add(key)
            while a != b:  # climb from the deeper end until the two meet
                if depth[a] < depth[b]:
                    a, b = b, a
                up, via = parent[a]
                on.add(via)
                a = up
        return on

    def cut_cycles(self) -> list[tuple[tuple[int, int], tuple[int, int]]]:
        """Open every cycle once, in the middle of a chord of a spanning forest.

        The chord's two halves end at two new leaves (loose ends, not cable ends); a chord
        of fewer than four pixels is dropped whole (two nodes next to each other).

        Returns
        -------
        list of ((int, int), (int, int))
            The pixels of the two loose ends of each cut.
        """
        _, _, chords = self._spanning_forest()
        cuts = []
        for key in chords:
            a, b, p = self.segs.pop(key)
            if len(p) < 4:
                continue
            mid = len(p) // 2
            x = self.add_node((int(p[mid - 1][0]), int(p[mid - 1][1])))
            y = self.add_node((int(p[mid][0]), int(p[mid][1])))
            self.add_segment(a, x, p[:mid])
            self.add_segment(y, b, p[mid:])
            cuts.append((self.nodes[x], self.nodes[y]))
        return cuts

    def components(self) -> int:
        """How many connected pieces the nodes and segments make.

        Returns
        -------
        int
        """
        root = {n: n for n in self.nodes}

        def find(n: int) -> int:
            while root[n] != n:
                root[n] = root[root[n]]
                n = root[n]
            return n

        for a, b, _ in self.segs.values():
            root[find(a)] = find(b)
        return sum(1 for n in self.nodes if find(n) == n)

    def _spanning_forest(
        self,
    ) -> tuple[dict[int, tuple[int, int]], dict[int, int], list[int]]:
        """A breadth-first spanning forest: each node's (parent, segment to it), its depth,
        and the segments left out of the forest (the chords; each closes one cycle)."""
        incident: dict[int, list[tuple[int, int]]] = {n: [] for n in self.nodes}
        for key, (a, b, _) in self.segs.items():
            incident[a].append((key, b))
            if a != b:
                incident[b].append((key, a))
        parent: dict[int, tuple[int, int]] = {}
        depth: dict[int, int] = {}
        used: set[int] = set()
        for start in sorted(self.nodes):
            if start in depth:
                continue
            depth[start] = 0
            queue = [start]
            for node in queue:
                for key, other in incident[node]:
                    if key in used or other in depth:
                        continue
                    used.add(key)
                    depth[other] = depth[node] + 1
                    parent[other] = (node, key)
                    queue.append(other)
        chords = [k for k in sorted(self.segs) if k not in used]
        return parent, depth, chords

    def _dissolve(self, node: int) -> None:
        """Join the two segments at a node of degree 2 into one."""
        (k1, (a1, b1, p1)), (k2, (a2, b2, p2)) = [
            (k, v) for k, v in self.segs.items() if node in (v[0], v[1])
        ]
        if k1 == k2:
            return
        if b1 != node:  # make the first end at node
            a1, b1, p1 = b1, a1, p1[::-1]
        if a2 != node:  # make the second start at node
            a2, b2, p2 = b2, a2, p2[::-1]
        del self.segs[k1], self.segs[k2]
        self.segs[self._next] = (a1, b2, np.concatenate([p1, p2[1:]]))
        self._next += 1
        del self.nodes[node]

    def freeze(
        self, shape: tuple[int, int], border_px: int
    ) -> tuple[dict[int, tuple[int, int]], list[tuple[int, int, NDArray[np.intp], bool]]]:
        """The tree, its nodes numbered 0, 1, … in the order of their ids.

        Parameters
        ----------
        shape : (int, int)
            Image height and width.
        border_px : int
            A segment with a pixel this close to the image border is truncated.

        Returns
        -------
        nodes : dict of int to (int, int)
            New node id → pixel ``(row, col)``.
        segments : list of (int, int, (N, 2) ndarray of intp, bool)
            First node, second node, the read-only pixel path, and whether it is truncated.
        """
        h, w = shape
        renumber = {old: new for new, old in enumerate(sorted(self.nodes))}
        segments = []
        for a, b, p in self.segs.values():
            rc = np.array(p, dtype=np.intp)
            cut = bool(
                (rc[:, 0] < border_px).any()
                or (rc[:, 1] < border_px).any()
                or (rc[:, 0] >= h - border_px).any()
                or (rc[:, 1] >= w - border_px).any()
            )
            rc.setflags(write=False)
            segments.append((renumber[a], renumber[b], rc, cut))
        nodes = {renumber[k]: v for k, v in self.nodes.items()}
        return nodes, segments


def _without_detours(path: NDArray[np.intp], *, head: int = 0, tail: int = 0) -> NDArray[np.intp]:
    """The path with every excursion that comes back to a pixel it left cut out, where the
    excursion starts in its first ``head`` pixels or returns in its last ``tail``.

    Extending a segment along a contracted junction path (the lead, at the head or the tail)
    can make it run out and back over the same pixels (where the segment left the junction on
    the far side); lengths would count that twice. Only returns that involve the lead count: a
    cable that passes one crossing twice (a loop lying across itself) visits the crossing's
    pixel twice, rightly.
    """
    keys = path[:, 0].astype(np.int64) * 1_000_003 + path[:, 1]
    if np.unique(keys).size == keys.size:
        return path  # no pixel visited twice: nothing to cut (most paths)
    out: list[int] = []
    seen: dict[int, int] = {}
    first_tail = len(path) - tail
    for i, key in enumerate(keys.tolist()):
        j = seen.get(key)
        if j is not None and (out[j] < head or i >= first_tail):
            for dropped in out[j + 1 :]:
                seen.pop(int(keys[dropped]), None)
            del out[j + 1 :]
            continue
        seen[key] = len(out)
        out.append(i)
    return path[out]
