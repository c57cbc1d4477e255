"""Feature cost of a correspondence, f(X) = ||A − X·Â||_Q (Eqs. 1 and 4 of [Topo23]_).

The cost is a weighted L1 norm over features, summed over matched *blocks*: a
block pairs one design segment with one or more consecutive observed segments
(a clip or a kink broke the skeleton), or several consecutive design segments
with one observed segment (a design inliner the camera cannot see). With the
default weights and lengths only, and one-to-one blocks, it is Eq. 4 exactly:
Σ |l_j − l̂_j| in metres, no normalisation.

Weights Q (``CostWeights``):

- ``length`` 1 per metre of length difference;
- ``diameter`` 1 per metre of (length-weighted mean) diameter difference, where
  both sides know it;
- ``color`` 0.1 per design segment whose colour differs from its observed
  partner's, where both sides name one (case-insensitive).

A *truncated* observed segment (it leaves the field of view, so its length is a
lower bound) costs only when it is longer than its design partner.

Pixel graphs: lengths are divided by a scale (px per metre) fitted by
:func:`fit_scale`, so every cost is in metres.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graphs._long_chains import banded_alignment, fits_band
from graphs.observed import ObservedEdge
from graphs.topology import Segment

__all__ = [
    "Block",
    "CostWeights",
    "align_chain",
    "block_cost",
    "fit_scale",
    "lengths_only",
    "weighted_median",
]


@dataclass(frozen=True, slots=True)
class CostWeights:
    """The weights Q of f(X) = ||A − X·Â||_Q (see the module docstring)."""

    length: float = 1.0
    diameter: float = 1.0
    color: float = 0.1

    def __post_init__(self) -> None:
        for name in ("length", "diameter", "color"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"weight {name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class Block:
    """Consecutive design segments matched to consecutive observed segments.

    One side has exactly one element. ``design_forward`` / ``observed_forward``
    say, per element, whether it is written (``from`` → ``to``) in the
    direction the chain is walked.
    """

    design: tuple[Segment, ...]
    observed: tuple[ObservedEdge, ...]
    design_forward: tuple[bool, ...]
    observed_forward: tuple[bool, ...]
    truncated: bool
    length: float
    diameter: float
    color: float

    @property
    def cost(self) -> float:
        """The block's share of f(X) (Eq. 4 of [Topo23]_ with features).

        Returns
        -------
        float
            ``length + diameter + color``, in metres of cost.
        """
        return self.length + self.diameter + self.color


def _sum_lengths(segments: Sequence[Segment]) -> float | None:
    total = 0.0
    for s in segments:
        if s.length is None:
            return None
        total += s.length
    return total


def _mean_diameter(pairs: Sequence[tuple[float | None, float]]) -> float | None:
    known = [(d, w) for d, w in pairs if d is not None]
    if not known:
        return None
    weight = sum(w for _, w in known)
    if weight <= 0:
        return sum(d for d, _ in known) / len(known)
    return sum(d * w for d, w in known) / weight


def block_cost(
    design: Sequence[Segment],
    observed: Sequence[ObservedEdge],
    *,
    truncated: bool,
    scale: float,
    weights: CostWeights,
) -> tuple[float, float, float]:
    """Length, diameter and colour cost of one block: its terms of Eq. 4 of [Topo23]_.

    Parameters
    ----------
    design : sequence of Segment
        The design side of the block (one segment, or several consecutive ones).
    observed : sequence of ObservedEdge
        The observed side (one segment, or several consecutive ones); lengths and
        diameters in graph units.
    truncated : bool
        The observation leaves the view: its length is a lower bound, so it costs
        only where it is longer than the design.
    scale : float
        Graph units per metre (1 for a metric graph, px per metre for pixels).
    weights : CostWeights
        The weights Q.

    Returns
    -------
    tuple of float
        ``(length, diameter, color)`` costs, each already weighted, in metres of cost.
    """
    observed_length = sum(o.length for o in observed) / scale
    design_length = _sum_lengths(design)
    if design_length is None:
        length = 0.0
    elif truncated:
        length = max(0.0, observed_length - design_length)
    else:
        length = abs(observed_length - design_length)

    diameter = 0.0
    if weights.diameter:
        d_design = _mean_diameter([(s.diameter, s.length or 1.0) for s in design])
        d_observed = _mean_diameter(
            [(None if o.diameter is None else o.diameter / scale, o.length) for o in observed]
        )
        if d_design is not None and d_observed is not None:
            diameter = weights.diameter * abs(d_design - d_observed)

    color = 0.0
    if weights.color:
        seen = {o.color.strip().lower() for o in observed if o.color}
        for s in design:
            if s.color and seen and s.color.strip().lower() not in seen:
                color += weights.color
    return weights.length * length, diameter, color


def lengths_only(
    design: Sequence[Segment], observed: Sequence[ObservedEdge], weights: CostWeights
) -> bool:
    """Whether every block among these segments costs ``weights.length · |ΣD − ΣO|`` alone.

    True when every design length is known and neither a diameter nor a colour term can
    apply to any pairing (its weight is zero, or one side never knows it); then the cost
    is one-dimensional and sorting or prefix sums find optima (see :mod:`graphs.optimal`).

    Parameters
    ----------
    design : sequence of Segment
        The design segments that may be paired.
    observed : sequence of ObservedEdge
        The observed segments that may be paired.
    weights : CostWeights
        The weights Q.

    Returns
    -------
    bool
        Whether the cost of any block is its length term only.
    """
    if any(s.length is None for s in design):
        return False
    diameters = any(s.diameter is not None for s in design) and any(
        o.diameter is not None for o in observed
    )
    colours = any(s.color for s in design) and any(o.color for o in observed)
    return not (weights.diameter and diameters) and not (weights.color and colours)


def align_chain(
    design: Sequence[tuple[Segment, bool]],
    observed: Sequence[tuple[ObservedEdge, bool]],
    *,
    truncated_end: bool,
    scale: float,
    weights: CostWeights,
) -> tuple[float, tuple[Block, ...]]:
    """Best monotone split of a design path and an observed chain into blocks.

    Both sequences are walked in the same direction; each element comes with
    whether it is written forward along that walk. A block is one design
    segment with k ≥ 1 observed segments, or m ≥ 1 design segments with one
    observed segment. A dynamic programme over prefixes, O(m·n·(m + n)); above
    :data:`graphs._long_chains.EXACT_CELLS` prefix pairs with length-only costs, the
    banded programme of :mod:`graphs._long_chains`, O((m + n)·band·block).

    Parameters
    ----------
    design : sequence of (Segment, bool)
        The m design segments of the path, each with "written forward along the walk".
    observed : sequence of (ObservedEdge, bool)
        The n observed segments of the chain, likewise.
    truncated_end : bool
        The last observed segment leaves the view, so the last block costs only
        when the observation is longer.
    scale : float
        Graph units per metre (see :func:`block_cost`).
    weights : CostWeights
        The weights Q.

    Returns
    -------
    cost : float
        The minimum total cost (``inf`` if either side is empty).
    blocks : tuple of Block
        The blocks of that split, in walk order.
    """
    m, n = len(design), len(observed)
    if m == 0 or n == 0:
        return math.inf, ()
    if m == 1 and n == 1:
        block = _make_block(design, observed, truncated_end, scale, weights)
        return block.cost, (block,)
    if fits_band(m, n) and lengths_only([d for d, _ in design], [o for o, _ in observed], weights):
        return _align_long(design, observed, truncated_end, scale, weights)
    # best[i][j]: cost of aligning design[:i] with observed[:j]; back[i][j]: (pi, pj).
    inf = math.inf
    best = [[inf] * (n + 1) for _ in range(m + 1)]
    back: list[list[tuple[int, int] | None]] = [[None] * (n + 1) for _ in range(m + 1)]
    best[0][0] = 0.0
    for i in range(m + 1):
        for j in range(n + 1):
            here = best[i][j]
            if here == inf or (i == m and j == n):
                continue
            if i < m:  # one design segment with k observed segments
                for k in range(1, n - j + 1):
                    trunc = truncated_end and j + k == n
                    c = _cost(design[i : i + 1], observed[j : j + k], trunc, scale, weights)
                    if here + c < best[i + 1][j + k]:
                        best[i + 1][j + k] = here + c
                        back[i + 1][j + k] = (i, j)
            if j < n:  # several design segments with one observed segment
                for k in range(2, m - i + 1):
                    trunc = truncated_end and j + 1 == n
                    c = _cost(design[i : i + k], observed[j : j + 1], trunc, scale, weights)
                    if here + c < best[i + k][j + 1]:
                        best[i + k][j + 1] = here + c
                        back[i + k][j + 1] = (i, j)
    if best[m][n] == inf:
        return inf, ()
    blocks = []
    i, j = m, n
    while (i, j) != (0, 0):
        prev = back[i][j]
        assert prev is not None
        pi, pj = prev
        blocks.append(
            _make_block(design[pi:i], observed[pj:j], truncated_end and j == n, scale, weights)
        )
        i, j = pi, pj
    blocks.reverse()
    return best[m][n], tuple(blocks)


def _align_long(
    design: Sequence[tuple[Segment, bool]],
    observed: Sequence[tuple[ObservedEdge, bool]],
    truncated_end: bool,
    scale: float,
    weights: CostWeights,
) -> tuple[float, tuple[Block, ...]]:
    """Long chains with length-only costs: the banded programme of :mod:`graphs._long_chains`."""
    spans = banded_alignment(
        np.array([d.length for d, _ in design], dtype=float),
        np.array([o.length for o, _ in observed], dtype=float) / scale,
        truncated_end=truncated_end,
        weight=weights.length,
    )
    if not spans:
        return math.inf, ()
    n = len(observed)
    blocks = tuple(
        _make_block(
            design[i0:i1], observed[j0:j1], truncated_end and j1 == n, scale, weights, lengths=True
        )
        for i0, i1, j0, j1 in spans
    )
    return sum(b.cost for b in blocks), blocks


def _cost(
    design: Sequence[tuple[Segment, bool]],
    observed: Sequence[tuple[ObservedEdge, bool]],
    truncated: bool,
    scale: float,
    weights: CostWeights,
) -> float:
    return sum(
        block_cost(
            [d for d, _ in design],
            [o for o, _ in observed],
            truncated=truncated,
            scale=scale,
            weights=weights,
        )
    )


def _make_block(
    design: Sequence[tuple[Segment, bool]],
    observed: Sequence[tuple[ObservedEdge, bool]],
    truncated: bool,
    scale: float,
    weights: CostWeights,
    *,
    lengths: bool = False,
) -> Block:
    """One block and its costs; ``lengths``: :func:`lengths_only` holds, so skip the rest."""
    if lengths and len(design) == 1 and len(observed) == 1:  # most blocks of a long chain
        (d, d_forward), (o, o_forward) = design[0], observed[0]
        diff = o.length / scale - (d.length or 0.0)  # as block_cost computes it
        length = weights.length * (max(0.0, diff) if truncated else abs(diff))
        return Block((d,), (o,), (d_forward,), (o_forward,), truncated, length, 0.0, 0.0)
    length, diameter, color = block_cost(
        [d for d, _ in design],
        [o for o, _ in observed],
        truncated=truncated,
        scale=scale,
        weights=weights,
    )
    return Block(
        design=tuple(d for d, _ in design),
        observed=tuple(o for o, _ in observed),
        design_forward=tuple(f for _, f in design),
        observed_forward=tuple(f for _, f in observed),
        truncated=truncated,
        length=length,
        diameter=diameter,
        color=color,
    )


def weighted_median(values: Sequence[float], weights: Sequence[float]) -> float:
    """The value at which the cumulative weight first reaches half the total.

    Parameters
    ----------
    values : sequence of float
        The values, in any order.
    weights : sequence of float
        One non-negative weight per value.

    Returns
    -------
    float
        The weighted (lower) median.
    """
    order = np.argsort(values)
    v = np.asarray(values, dtype=float)[order]
    w = np.asarray(weights, dtype=float)[order]
    cumulative = np.cumsum(w)
    return float(v[np.searchsorted(cumulative, 0.5 * cumulative[-1])])


def fit_scale(blocks: Sequence[Block], *, scale: float) -> float:
    """Refit px per metre from matched blocks: weighted median of ratios.

    Each block with a known design length and an untruncated observation gives
    the ratio observed px / design m, weighted by the design length (long
    segments are measured more reliably). ``scale`` is returned unchanged when
    no block qualifies.

    Parameters
    ----------
    blocks : sequence of Block
        Matched blocks whose observed lengths are in pixels (costs at scale 1).
    scale : float
        The current px per metre, returned when no block qualifies.

    Returns
    -------
    float
        The refitted px per metre.
    """
    ratios, weights = [], []
    for b in blocks:
        design_length = _sum_lengths(b.design)
        if b.truncated or not design_length:
            continue
        ratios.append(sum(o.length for o in b.observed) / design_length)
        weights.append(design_length)
    if not ratios:
        return scale
    return weighted_median(ratios, weights)
