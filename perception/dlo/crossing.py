"""Cables passing straight through a junction: the crossing test both image pipelines use.

A skeleton junction is two cables crossing when its ends pair up into cables that each go on
straight and keep their width (CVF-DLO's End Pairs' turn, ``C_D`` of Eq. 5, on width-scaled end
directions). The instance pipeline judges each junction of an image with it
(:mod:`perception.instances.junctions`); the stereo skeleton tree resolves the junctions on its
skeleton loops with it (:mod:`perception.stereo.crossings`). One test and one set of limits
serve both, so a crossing means the same thing in a photo and in a stereo sample.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Final

import numpy as np

from perception.dlo.skeleton import PathEnd

__all__ = ["CROSSING_RATIO", "CROSSING_REACH", "CROSSING_TURN", "straight_through"]

#: Degrees: the sharpest turn a cable may make through a junction judged a crossing. Cables
#: crossing at one point turn by under 20° (End Pair directions over 1.5 widths), the ends of a
#: crossing that thinning split in two a little more; a branch leaving a trunk turns by far
#: more than this against any other branch.
CROSSING_TURN: Final[float] = 60.0
#: Junctions joined by paths up to this many cable widths long are judged as one. Thinning
#: splits a crossing at angle θ into two branch points about width / tan(θ / 2) apart: 6 widths
#: is a crossing at 19°.
CROSSING_REACH: Final[float] = 6.0
#: At a crossing each cable keeps its width, so the two ends of a cable through it differ in
#: width by at most this factor; a trunk two cables wide continuing into one of its branches
#: does not.
CROSSING_RATIO: Final[float] = 1.5

#: Junctions with more ends than this are bifurcations unseen (the pairings to try grow as
#: the number of perfect matchings: 105 for 8 ends).
_MAX_ENDS: Final = 8


def straight_through(
    ends: Sequence[PathEnd],
    directions: Mapping[PathEnd, tuple[float, float]],
    max_turn: float,
    widths: Mapping[PathEnd, float] | None = None,
    max_ratio: float = math.inf,
    slack_px: float = 0.0,
) -> bool:
    """Whether ``ends`` pair up into cables that each go straight through.

    Parameters
    ----------
    ends : sequence of PathEnd
        The ends of one junction (or of a group judged as one).
    directions : mapping of PathEnd to (float, float)
        Unit direction of each end into its path
        (:func:`~perception.instances.end_matching.end_directions`).
    max_turn : float
        Degrees: the sharpest turn any pair may make (0 = straight on).
    widths : mapping of PathEnd to float, optional
        The width on each end's side (:func:`~perception.instances.junctions.arm_width`);
        with ``max_ratio``, the two ends of a pair must be about as wide: a cable keeps its
        width through a crossing, while a trunk is wider than the branch it continues into.
    max_ratio : float, optional
        The most one end of a pair may be wider than the other (a factor; default: any).
    slack_px : float, optional
        Pixels the wider end may exceed that factor by (default 0): a mask's edges are
        quantised, so a thin cable's width read on two sides differs by about a pixel,
        which is a large factor for a cable four pixels wide.

    Returns
    -------
    bool
        ``True`` for an even number (2 to 8) of ends with a perfect pairing in which no pair
        turns by more than ``max_turn`` or differs in width by more than ``max_ratio``.

    Examples
    --------
    An X: the ends pointing left, right, up and down pair into two straight cables; a Y does
    not (three ends).

    >>> e = [PathEnd(k, 0, (0, 0), 0) for k in range(4)]
    >>> d = {e[0]: (0.0, -1.0), e[1]: (0.0, 1.0), e[2]: (-1.0, 0.0), e[3]: (1.0, 0.0)}
    >>> straight_through(e, d, 45.0), straight_through(e[:3], d, 45.0)
    (True, False)

    The same X where the arm on the left is twice as wide as the one it would continue into:

    >>> w = {e[0]: 20.0, e[1]: 10.0, e[2]: 10.0, e[3]: 10.0}
    >>> straight_through(e, d, 45.0, w, max_ratio=1.5)
    False
    """
    n = len(ends)
    if n < 2 or n % 2 or n > _MAX_ENDS:
        return False
    # C_D of a turn: (1 - cos) / 2, with cos = -d_a · d_b (both point away from the junction)
    limit = (1.0 - math.cos(math.radians(max_turn))) / 2.0 + 1e-12
    vec = np.array([directions[e] for e in ends], dtype=np.float64)
    ok = (1.0 + vec @ vec.T) / 2.0 <= limit
    if widths is not None and math.isfinite(max_ratio) and ok.any():
        w = np.maximum(np.array([widths[e] for e in ends], dtype=np.float64), 1e-9)
        wide, narrow = np.maximum(w[:, None], w[None, :]), np.minimum(w[:, None], w[None, :])
        ok &= wide - slack_px <= max_ratio * narrow
    return any(True for _ in _perfect(tuple(range(n)), ok))


def _perfect(free: tuple[int, ...], ok: np.ndarray) -> Iterator[None]:
    """Yield once per perfect matching of ``free`` using only the pairs ``ok`` allows."""
    if not free:
        yield None
        return
    i, rest = free[0], free[1:]
    for k, j in enumerate(rest):
        if ok[i, j]:
            yield from _perfect(rest[:k] + rest[k + 1 :], ok)
