"""Block alignment of long chains (for :func:`graphs.cost.align_chain`), in a band (numba).

The exact alignment of a design path of m segments with an observed chain of n segments is a
dynamic programme over all m·n prefix pairs with blocks of any size, O(m·n·(m + n)): fine for
the chains of a harness (tens of segments), hopeless for a 100,000-segment chain. When the cost
is lengths only (no diameter or colour term can apply), a block costs
``|ΣD − ΣO|`` and is read from prefix sums; the programme then runs over the cells within
``BAND`` of the proportional diagonal ``j ≈ i·n/m``, with blocks of at most ``MAX_BLOCK``
segments, in O((m + n)·BAND·MAX_BLOCK).

This is exact whenever the optimal alignment stays in the band with blocks that small (a noisy
copy, a few kinks or missed inliners per stretch); a chain whose optimum drifts further (many
consecutive split segments on one side only) may get a costlier alignment than the optimum.
:func:`graphs.cost.align_chain` uses it only above ``EXACT_CELLS`` cells, where the exact
programme would not finish.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numba import njit

__all__ = [
    "BAND",
    "BANDED_WARNING",
    "EXACT_CELLS",
    "MAX_BLOCK",
    "banded_alignment",
    "fits_band",
    "longest_chain",
]

#: Chains with at most this many prefix pairs (m·n) are aligned exactly.
EXACT_CELLS = 40_000
#: Half-width of the band around the proportional diagonal, in observed segments.
BAND = 16
#: Most segments on the many side of one block.
MAX_BLOCK = 8


#: What a match says when one of its chains may have been aligned in the band (not proven optimal).
BANDED_WARNING = (
    "a chain longer than the exact alignment allows was aligned within a band of "
    f"{BAND} segments: the correspondence is optimal only if the true one stays in that band"
)


def longest_chain(ends: Iterable[tuple[str, str]]) -> int:
    """The most segments in one chain (a path whose inner nodes have degree 2) of a graph.

    ``ends`` are the two end nodes of each segment. A union–find over the segments joined at
    degree-2 nodes: O(n α(n)), no recursion.
    """
    pairs = list(ends)
    degree: dict[str, int] = {}
    for a, b in pairs:
        degree[a] = degree.get(a, 0) + 1
        degree[b] = degree.get(b, 0) + 1
    parent = list(range(len(pairs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    at: dict[str, int] = {}
    for k, (a, b) in enumerate(pairs):
        for node in (a, b):
            if degree[node] == 2:
                if node in at:
                    parent[root(k)] = root(at[node])
                else:
                    at[node] = k
    sizes: dict[int, int] = {}
    for k in range(len(pairs)):
        r = root(k)
        sizes[r] = sizes.get(r, 0) + 1
    return max(sizes.values(), default=0)


def fits_band(m: int, n: int) -> bool:
    """Whether a chain of m design and n observed segments can be aligned in the band."""
    return m * n > EXACT_CELLS and max(m, n) <= (MAX_BLOCK // 2) * min(m, n)


def banded_alignment(
    design: np.ndarray, observed: np.ndarray, *, truncated_end: bool, weight: float
) -> list[tuple[int, int, int, int]]:
    """The cheapest split into blocks within the band, as ``(i0, i1, j0, j1)`` slices.

    Parameters
    ----------
    design : (m,) ndarray of float
        Design segment lengths along the walk, metres.
    observed : (n,) ndarray of float
        Observed segment lengths along the walk, metres (already divided by the scale).
    truncated_end : bool
        The last observed segment leaves the view (its block costs only when longer).
    weight : float
        The length weight of the cost.

    Returns
    -------
    list of (int, int, int, int)
        Blocks in walk order: design[i0:i1] with observed[j0:j1]; empty if no split
        fits the band.
    """
    p = np.concatenate(([0.0], np.cumsum(design, dtype=np.float64)))
    q = np.concatenate(([0.0], np.cumsum(observed, dtype=np.float64)))
    steps = _banded(p, q, truncated_end, weight, BAND, MAX_BLOCK)
    blocks: list[tuple[int, int, int, int]] = []
    i, j = len(design), len(observed)
    if steps[-1] == 0 and (i, j) != (0, 0):
        return []
    for step in steps[::-1]:
        if step == 0:
            break
        if step > 0:  # one design segment with ``step`` observed segments
            blocks.append((i - 1, i, j - step, j))
            i, j = i - 1, j - step
        else:  # ``-step`` design segments with one observed segment
            blocks.append((i + step, i, j - 1, j))
            i, j = i + step, j - 1
    blocks.reverse()
    return blocks


@njit(cache=True, nogil=True)
def _banded(
    p: np.ndarray, q: np.ndarray, truncated: bool, weight: float, band: int, max_block: int
) -> np.ndarray:
    """Banded block DP over prefix sums; returns the steps of the best path (0-padded front)."""
    m, n = p.size - 1, q.size - 1
    width = 2 * band + 1
    lo = np.empty(m + 1, np.int64)
    for i in range(m + 1):
        lo[i] = (i * n + m // 2) // m - band
    best = np.full((m + 1, width), np.inf)
    back = np.zeros((m + 1, width), np.int8)
    best[0, -lo[0]] = 0.0
    for i in range(m + 1):
        for b in range(width):
            here = best[i, b]
            if here == np.inf:
                continue
            j = lo[i] + b
            if i < m:  # 1 : k
                d = p[i + 1] - p[i]
                for k in range(1, max_block + 1):
                    jj = j + k
                    if jj > n:
                        break
                    bb = jj - lo[i + 1]
                    if bb < 0:
                        continue
                    if bb >= width:
                        break
                    diff = (q[jj] - q[j]) - d
                    c = max(0.0, diff) if truncated and jj == n else abs(diff)
                    c = here + weight * c
                    if c < best[i + 1, bb]:
                        best[i + 1, bb] = c
                        back[i + 1, bb] = k
            if j < n:  # k : 1
                o = q[j + 1] - q[j]
                for k in range(2, max_block + 1):
                    ii = i + k
                    if ii > m:
                        break
                    bb = j + 1 - lo[ii]
                    if bb < 0:
                        break
                    if bb >= width:
                        continue
                    diff = o - (p[ii] - p[i])
                    c = max(0.0, diff) if truncated and j + 1 == n else abs(diff)
                    c = here + weight * c
                    if c < best[ii, bb]:
                        best[ii, bb] = c
                        back[ii, bb] = -k
    steps = np.zeros(m + n + 1, np.int64)
    i, b = m, n - lo[m]
    if b < 0 or b >= width or best[i, b] == np.inf:
        steps[-1] = 0
        return steps
    pos = steps.size - 1
    while i > 0:
        step = back[i, b]
        steps[pos] = step
        pos -= 1
        j = lo[i] + b
        if step > 0:
            i, j = i - 1, j - step
        else:
            i, j = i + step, j - 1
        b = j - lo[i]
    return steps
