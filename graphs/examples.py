"""Reference designs: the paper's harness and random trees (tests, benchmarks, demos)."""

from __future__ import annotations

import random

from schemas.topology import HarnessTopology

__all__ = ["PAPER_EDGES", "PAPER_LENGTHS", "paper_harness", "random_tree_edges"]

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
#: Lengths l0..l8 in metres, from the paper's Fig. 7.
PAPER_LENGTHS: list[float] = [0.345, 0.07, 0.155, 0.43, 0.07, 0.445, 0.17, 0.225, 0.1]


def paper_harness() -> HarnessTopology:
    """The paper's harness (Fig. 2, Table I), rooted at n0, lengths from Fig. 7."""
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
    """A random recursive tree: node ``v{i}`` attaches to a uniformly chosen earlier node."""
    return [(f"v{rng.randrange(i)}", f"v{i}") for i in range(1, n_segments + 1)]
