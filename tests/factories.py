"""Factories for test designs (the reference designs live in :mod:`graphs.examples`)."""

from __future__ import annotations

from collections.abc import Sequence

from graphs.examples import PAPER_EDGES, PAPER_LENGTHS, paper_harness, random_tree_edges
from schemas.topology import HarnessTopology

__all__ = [
    "PAPER_EDGES",
    "PAPER_LENGTHS",
    "design",
    "paper_harness",
    "path_edges",
    "random_tree_edges",
]


def design(
    edges: Sequence[tuple[str, str]],
    lengths: Sequence[float | None] | None = None,
    *,
    diameters: Sequence[float | None] | None = None,
    name: str = "test",
    root: str | None = None,
    segment_ids: Sequence[str] | None = None,
) -> HarnessTopology:
    nodes = sorted({n for e in edges for n in e})
    ids = segment_ids or [f"s{i}" for i in range(len(edges))]
    segments = [
        {
            "id": ids[i],
            "from": a,
            "to": b,
            "length": 0.1 if lengths is None else lengths[i],
            **({"diameter": diameters[i]} if diameters and diameters[i] is not None else {}),
        }
        for i, (a, b) in enumerate(edges)
    ]
    return HarnessTopology.model_validate(
        {"name": name, "nodes": [{"id": n} for n in nodes], "segments": segments, "root": root}
    )


def path_edges(k: int) -> list[tuple[str, str]]:
    return [(f"p{i:03d}", f"p{i + 1:03d}") for i in range(k)]
