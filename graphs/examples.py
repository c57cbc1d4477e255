"""Reference designs: the harness of [Topo23]_ and random trees (tests, benchmarks, demos).

Tests, benchmarks and docstring examples need the same few designs and a way to
observe them as a camera would (relabelled, shuffled, noisy, partly seen); they
live here so that every caller draws them the same way.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import random
from collections.abc import Sequence, Set
from dataclasses import dataclass
from typing import Any

from graphs.observed import ObservedGraph, build_observed
from graphs.topology import Topology, build_topology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology

__all__ = [
    "PAPER_EDGES",
    "PAPER_LENGTHS",
    "Observation",
    "chain_topology",
    "observe",
    "paper_harness",
    "random_tree_edges",
    "star_topology",
]

#: The harness of [Topo23]_ as read in METHOD.md: a caterpillar b1-b2-b3-b4
#: (n4-n1-n2-n3) with two leaves on each end node and one on each middle node;
#: segment s_i ends in node n_(i+1); only s1 (b2-b3) is topologically unique.
PAPER_EDGES: list[tuple[str, str]] = [
    ("n0", "n1"),
    ("n1", "n2"),
    ("n2", "n3"),
    ("n1", "n4"),
    ("n2", "n5"),
    ("n3", "n6"),
    ("n3", "n7"),
    ("n4", "n8"),
    ("n4", "n9"),
]
#: Lengths l0..l8 in metres, from Fig. 7 of [Topo23]_.
PAPER_LENGTHS: list[float] = [0.345, 0.07, 0.155, 0.43, 0.07, 0.445, 0.17, 0.225, 0.1]


def paper_harness() -> HarnessTopology:
    """The harness of [Topo23]_ (Fig. 2, Table I), rooted at n0, lengths from Fig. 7.

    Returns
    -------
    HarnessTopology
        The design document ``paper-fig2``: 10 nodes, 9 segments, in metres.
    """
    return HarnessTopology.model_validate(
        {
            "name": "paper-fig2",
            "units": "m",
            "nodes": [{"id": f"n{i}"} for i in range(10)],
            "segments": [
                {"id": f"s{i}", "from": a, "to": b, "length": PAPER_LENGTHS[i]}
                for i, (a, b) in enumerate(PAPER_EDGES)
            ],
            "root": "n0",
        }
    )


def random_tree_edges(n_segments: int, rng: random.Random) -> list[tuple[str, str]]:
    """A random recursive tree: node ``v{i}`` attaches to a uniformly chosen earlier node.

    Parameters
    ----------
    n_segments : int
        Number of edges; the nodes are ``v0`` … ``v{n_segments}``.
    rng : random.Random
        The source of randomness.

    Returns
    -------
    list of (str, str)
        ``(parent, child)`` node ids, child ``v{i}`` for i = 1 … n_segments.
    """
    return [(f"v{rng.randrange(i)}", f"v{i}") for i in range(1, n_segments + 1)]


def star_topology(lengths: Sequence[float]) -> Topology:
    """A star: one centre ``c`` with a leaf ``l{i}`` per length (segment ``s{i}``).

    The most symmetric design there is (n! automorphisms): the stress case of
    matching and uniqueness.

    Parameters
    ----------
    lengths : sequence of float
        One leaf segment length per leaf, metres.

    Returns
    -------
    Topology
        The design ``star-{n}``.
    """
    return _built(f"star-{len(lengths)}", [("c", f"l{i}") for i in range(len(lengths))], lengths)


def chain_topology(lengths: Sequence[float]) -> Topology:
    """A chain ``v0 – v1 – … – v{n}`` of one segment per length (segment ``s{i}``).

    Parameters
    ----------
    lengths : sequence of float
        One segment length per link, metres.

    Returns
    -------
    Topology
        The design ``chain-{n}``.
    """
    edges = [(f"v{i}", f"v{i + 1}") for i in range(len(lengths))]
    return _built(f"chain-{len(lengths)}", edges, lengths)


def _built(name: str, edges: Sequence[tuple[str, str]], lengths: Sequence[float]) -> Topology:
    nodes = dict.fromkeys(n for e in edges for n in e)
    spec = HarnessTopology.model_validate(
        {
            "name": name,
            "nodes": [{"id": n} for n in nodes],
            "segments": [
                {"id": f"s{i}", "from": a, "to": b, "length": length}
                for i, ((a, b), length) in enumerate(zip(edges, lengths, strict=True))
            ],
        }
    )
    return build_topology(spec)


@dataclass(frozen=True, slots=True)
class Observation:
    """A synthetic observed graph of a design and the true correspondence."""

    graph: ObservedGraph
    truth: dict[str, list[str]]  # design segment -> observed ids
    node_names: dict[str, str]  # design node -> observed node


def observe(
    topo: Topology,
    *,
    rng: random.Random,
    noise: float = 0.0,
    units: str = "m",
    scale: float = 1.0,
    keep: Set[str] | None = None,
    split: Set[str] = frozenset(),
    truncate: dict[str, float] | None = None,
) -> Observation:
    """A shuffled, relabelled observed graph of ``topo`` with relative length noise.

    ``keep`` limits it to those design segments (a partial view); ``split``
    breaks those design segments by a kink into two observed segments (40/60);
    ``truncate`` maps leaf segments to the share of their length that is seen
    (flagged ``truncated``); ``units``/``scale`` write lengths as, e.g., pixels.

    Parameters
    ----------
    topo : Topology
        The design to observe.
    rng : random.Random
        Source of the shuffles, node names, directions and noise.
    noise : float, optional
        Relative length noise: each length is multiplied by 1 + U(−noise, noise).
    units : str, optional
        Units written in the observed graph (``"m"`` or ``"px"``).
    scale : float, optional
        Graph units per metre (e.g. px per metre with ``units="px"``).
    keep : set of str, optional
        Design segment ids to observe (default: all).
    split : set of str, optional
        Design segment ids observed as two segments with a kink node ``k_<id>``.
    truncate : dict of str to float, optional
        Leaf segment id → seen share of its length.

    Returns
    -------
    Observation
        The observed graph, the true segment correspondence and the node names.
    """
    segments = [s for s in topo.segments if keep is None or s.id in keep]
    nodes = sorted({n for s in segments for n in (s.parent, s.child)})
    shuffled = rng.sample(nodes, len(nodes))
    names = {n: f"o{i}" for i, n in enumerate(shuffled)}
    out_nodes = [{"id": v} for v in names.values()]
    out_segments: list[dict[str, Any]] = []
    truth: dict[str, list[str]] = {}
    truncate = truncate or {}
    for s in rng.sample(segments, len(segments)):
        length = (s.length or 0.1) * (1 + rng.uniform(-noise, noise)) * scale
        a, b = s.parent, s.child
        if s.id in truncate:
            length *= truncate[s.id]
        if s.id in split:
            mid = f"k_{s.id}"
            out_nodes.append({"id": mid})
            first = f"e{len(out_segments)}"
            out_segments.append({"id": first, "from": names[a], "to": mid, "length": length * 0.4})
            second = f"e{len(out_segments)}"
            out_segments.append({"id": second, "from": mid, "to": names[b], "length": length * 0.6})
            truth[s.id] = [first, second] if s.design_from == a else [second, first]
            continue
        if rng.random() < 0.5:
            a, b = b, a
        sid = f"e{len(out_segments)}"
        seg = {"id": sid, "from": names[a], "to": names[b], "length": length}
        if s.id in truncate:
            seg["truncated"] = True
        out_segments.append(seg)
        truth[s.id] = [sid]
    spec = ObservedGraphSpec.model_validate(
        {"units": units, "nodes": out_nodes, "segments": out_segments}
    )
    return Observation(build_observed(spec), truth, names)
