"""The values the matcher's programme passes around (for :mod:`graphs.optimal`).

Shared by :mod:`graphs._match_programme`, :mod:`graphs._match_groups` and
:mod:`graphs._match_alternatives`, so that none of them imports another for its types.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from graphs._match_views import Chain, DesignView, JointClasses, ObservedView
from graphs.cost import Block, CostWeights
from graphs.topology import Segment

__all__ = ["BIG", "ChildChoice", "Entry", "Key", "ProblemView", "Solution"]

BIG = 1e18  # a forbidden pairing in an assignment matrix


Key = tuple[str, str, str | None]  # (observed node, design node, arriving design segment)
Entry = tuple[float, tuple["ChildChoice", ...]]


@dataclass(frozen=True, slots=True)
class ChildChoice:
    """How one child chain of an observed node is embedded: its design path and blocks."""

    chain: Chain
    far: str  # observed node
    target: str  # design node
    via: Segment  # last design segment of the path
    branch: str  # first design segment of the path: the branch taken at the parent
    blocks: tuple[Block, ...]


@dataclass(frozen=True, slots=True)
class Solution:
    """A correspondence as the state of every visible observed node."""

    cost: float
    states: Mapping[str, Key]  # observed node -> its key
    choices: Mapping[str, tuple[ChildChoice, ...]]  # observed node -> its children's choices

    @property
    def node_map(self) -> tuple[tuple[str, str], ...]:
        """``(observed node, design node)`` pairs, in observed BFS order."""
        return tuple((g, key[1]) for g, key in self.states.items())

    @property
    def blocks(self) -> tuple[Block, ...]:
        """Every matched block of the correspondence."""
        return tuple(b for cs in self.choices.values() for c in cs for b in c.blocks)


class ProblemView(Protocol):
    """What :mod:`graphs._match_groups` uses of :class:`graphs._match_programme.Problem`."""

    design: DesignView
    observed: ObservedView
    weights: CostWeights
    full: bool
    classes: JointClasses
    group_blocks: dict  # cache of :func:`graphs._match_groups.blocks_at`

    def children(self, g: str) -> list[tuple[Chain, str]]: ...

    def branches(self, t: str, via: Segment | None) -> list[Segment]: ...

    def best_path(
        self,
        chain: Chain,
        far: str,
        t: str,
        first: Segment,
        scale: float,
        exclude: frozenset[str] = ...,
    ) -> tuple[float, ChildChoice | None]: ...

    def unfold(
        self,
        key: Key,
        scale: float,
        states: dict[str, Key],
        choices: dict[str, tuple[ChildChoice, ...]],
    ) -> None: ...

    def ordered(self, states: Mapping[str, Key]) -> dict[str, Key]: ...
