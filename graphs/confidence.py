"""How sure the matcher is of each design segment: exact min-marginals of the tree programme.

For each design segment s, the best correspondence that assigns s differently from the best
one (another observed segment, or the other direction) is found exactly, by solving the
dynamic programme again with that one pairing forbidden
(:meth:`graphs._match_programme.Problem.solve_forbidding`) — not sampled, and not limited to
the k ranked alternatives. Its extra cost is s's ``margin``; the segments it assigns
differently too are those s would be ``exchanges_with``. Where s is not sure, the next
alternatives that assign s otherwise still (its images so far forbidden too) add their
exchanges while they stay within their bound, up to :data:`MAX_ALTERNATIVES`: a camera that
cannot tell s from two partners names both.

A segment is ``sure`` when no such correspondence exists, or when its extra cost is more than
the noise model can explain. An exchange X (s and the segments it exchanges with) changes the
length cost of each block in X; an error δ on an observed length and a deviation ε of the
built length from the design can move each of those terms by at most |δ| + |ε| in the best
and in the alternative alike, so the margin can be made up by noise only if

    margin ≤ 2 · w · Σ_{i ∈ X} (k · σ + τ · L_i)

(σ: the standard deviation of an observed length; τ: the manufacturing tolerance, relative;
L_i: design length; w: the length weight; k = 2). Above it, s is sure.

A whole match is ``ok`` (every segment sure, every block's length error within
3 · (σ + τ · L)), ``doubtful`` (some segment not sure) or ``mismatch`` (some block's length
error beyond that: the harness seen is not the design, e.g. a branch built at a wrong length).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from graphs._match_programme import Problem, Solution
from graphs._match_types import SegmentMatch
from graphs.cost import Block
from graphs.topology import Topology

__all__ = ["NoiseModel", "SegmentConfidence", "segment_confidence", "verdict"]

#: Most alternatives within the noise bound looked at for one segment's ``exchanges_with``.
MAX_ALTERNATIVES = 8

#: Designs above this many segments get no per-segment confidence: it costs one partial solve
#: per segment (a 40-segment design about 50 ms, a 183-segment one 0.6 s on 2 cores).
MAX_SEGMENTS = 64


@dataclass(frozen=True, slots=True)
class NoiseModel:
    """What a length measurement and a built harness may deviate by.

    ``length_sigma_m``: standard deviation of an observed length (the stereo chain's measured
    mean error on synthetic samples is 1.3 mm, σ ≈ 1.6 mm for a half-normal; 2 mm by default).
    ``length_tolerance_rel``: the manufacturing tolerance of a segment's length, relative
    (``LOOM_LENGTH_TOLERANCE_REL``, 1 % by default). ``k``: how many σ count as noise.
    """

    length_sigma_m: float = 0.002
    length_tolerance_rel: float = 0.01
    k: float = 2.0

    def allowance(self, length: float | None) -> float:
        """What noise may add to one segment's length term, metres."""
        return self.k * self.length_sigma_m + self.length_tolerance_rel * (length or 0.0)


@dataclass(frozen=True, slots=True)
class SegmentConfidence:
    """How sure the best correspondence is of one design segment."""

    segment: str
    margin: float | None  # extra cost of the best correspondence assigning it otherwise
    exchanges_with: tuple[str, ...]  # what that correspondence assigns otherwise too
    sure: bool


def segment_confidence(
    problem: Problem,
    topology: Topology,
    best: Sequence[SegmentMatch],
    best_cost: float,
    scale: float,
    noise: NoiseModel,
    assignment_of: Callable[[Solution], Sequence[SegmentMatch]],
) -> tuple[SegmentConfidence, ...]:
    """Each matched design segment's margin, exchanges and ``sure`` (module docstring)."""
    lengths = {s.id: s.length for s in topology.segments}
    weight = problem.weights.length
    base = {m.segment: m for m in best}

    def bound(changed: Sequence[str]) -> float:  # ``changed`` includes the segment itself
        return 2.0 * weight * sum(noise.allowance(lengths.get(s)) for s in changed)

    def changed_by(solution: Solution) -> tuple[dict[str, SegmentMatch], list[str]]:
        theirs = {m.segment: m for m in assignment_of(solution)}
        return theirs, [s for s, m in base.items() if theirs.get(s) != m]

    out = []
    for item in best:
        forbidden = frozenset({item})
        other = problem.solve_forbidding(forbidden, scale=scale)
        if other is None:
            out.append(SegmentConfidence(item.segment, None, (), True))
            continue
        margin = max(0.0, other.cost - best_cost)
        theirs, changed = changed_by(other)
        exchanged = [s for s in changed if s != item.segment]
        if margin > bound(changed):
            out.append(SegmentConfidence(item.segment, margin, tuple(exchanged), True))
            continue
        # Not sure: every further alternative within its bound names more possible partners
        # (in cost order, until one is beyond its bound).
        for _ in range(MAX_ALTERNATIVES - 1):
            if item.segment not in theirs:
                break  # it leaves the segment unseen: there is no image left to forbid
            forbidden |= {theirs[item.segment]}
            other = problem.solve_forbidding(forbidden, scale=scale)
            if other is None:
                break
            theirs, changed = changed_by(other)
            if other.cost - best_cost > bound(changed):
                break
            exchanged += [s for s in changed if s != item.segment and s not in exchanged]
        out.append(SegmentConfidence(item.segment, margin, tuple(exchanged), False))
    return tuple(out)


def verdict(
    confidence: Sequence[SegmentConfidence],
    blocks: Sequence[Block],
    noise: NoiseModel,
    weight: float,
) -> str:
    """``ok``, ``doubtful`` or ``mismatch`` for a whole match (module docstring)."""
    for block in blocks:
        design = [s.length for s in block.design]
        if any(length is None for length in design):
            continue
        total = sum(length for length in design if length is not None)
        allowed = 3.0 * (noise.length_sigma_m + noise.length_tolerance_rel * total)
        if block.length > weight * allowed:  # block.length: its weighted length error
            return "mismatch"
    return "ok" if all(c.sure for c in confidence) else "doubtful"
