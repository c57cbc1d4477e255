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

__all__ = [
    "BIG",
    "ChildChoice",
    "Entry",
    "Key",
    "ProblemView",
    "SegmentMatch",
    "Solution",
    "block_matches",
]

BIG = 1e18  # a forbidden pairing in an assignment matrix


Key = tuple[str, str, str | None]  # (observed node, design node, arriving design segment)
Entry = tuple[float, tuple["ChildChoice", ...]]


@dataclass(frozen=True, slots=True)
class SegmentMatch:
    """Design segment → observed segment(s).

    ``observed`` has one id, or several (in order from the design segment's
    ``from`` end) where several observed segments make up this design segment.
    ``reversed``: the design segment's ``from`` maps to the observed segment's
    ``to`` (always false for a list, which is already ordered from ``from``).
    """

    segment: str
    observed: tuple[str, ...]
    reversed: bool


def block_matches(block: Block) -> list[SegmentMatch]:
    """What one matched block says of each of its design segments."""
    if len(block.design) == 1:
        d, forward = block.design[0], block.design_forward[0]
        ids = [o.id for o in block.observed]
        if len(ids) == 1:
            return [SegmentMatch(d.id, tuple(ids), reversed=forward != block.observed_forward[0])]
        return [SegmentMatch(d.id, tuple(ids if forward else ids[::-1]), reversed=False)]
    o, o_forward = block.observed[0], block.observed_forward[0]
    return [
        SegmentMatch(d.id, (o.id,), reversed=forward != o_forward)
        for d, forward in zip(block.design, block.design_forward, strict=True)
    ]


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
