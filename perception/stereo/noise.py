"""How far off an observed segment's length may be: the stereo chain's error model.

Each observed segment of :func:`perception.stereo.graph.stereo_graph` reports ``length_std``,
the standard deviation of its length error, so the matcher's confidence
(:mod:`graphs.confidence`) knows which lengths it can trust. The model was measured on Loom's
synthetic samples (``bench/length_noise.py``: seeds 0–99 of the paper's harness and of movo,
full and partial views, 6,388 observed segments; the evaluation seeds ≥ 1000 were not used):

    σ(L) = a + b · L                       a segment with plain ends
    σ² += n_merged · s_merged²             per end at a junction contracted from several
                                           branch points
    σ² += s_truncated²                     a segment that leaves the frame (its length is a
                                           lower bound; the error is against what is in view)
    σ² += n_loose · s_truncated²           per end where the MST cut a skeleton loop (a
                                           crossing): such an end is not a cable end, and its
                                           length is a lower bound as at the border
    σ² += n_crossings · s_crossing²        per crossing the segment passes (resolved by
                                           :mod:`perception.stereo.crossings`): its way across
                                           is a straight run, and below the upper cable its
                                           depth is bridged, not seen
    σ² += n_unlocated · s_unlocated²       per end at a branch node whose junction centre was
                                           not found (the lines of its segments do not meet
                                           within the junction: branches that bend away or part
                                           at a shallow angle), so the end stays where thinning
                                           put it, often centimetres from where the cables meet

σ is fitted so that 2σ — what the matcher's rule counts as noise — covers 95 % of the errors
(quantile regression), not as their root mean square: the errors have heavy tails (a junction
misplaced by centimetres where thin branches leave it at a shallow angle), which would widen
every σ for a few gross failures that no σ describes. Measured so, segments at merged junctions
are no less accurate than others (95 % within 2σ(L) already; their tail is heavier: 1 % beyond
12 mm against 8 mm), so ``s_merged`` came out 0 and stays in the model for designs and cameras
where it does not. ``bench/length_noise.py`` measures no sample with crossings (its samples are
laid out without overlap), so ``n_loose`` reuses the border's term and ``s_crossing`` is set to
the same value: neither is measured, stated as such. The unlocated junctions are the heavy
tail's main source: on movo and the paper's harness (seeds 1000–1039, defaults) 1.5 % of the
whole segments have such an end, and two thirds of them lie beyond 2σ(L) (median |error| 6.3
mm, against 1.1 mm for the others, of which 0.5 % lie beyond 2σ). Without the term a correctly
built harness is called a ``mismatch`` when one is measured centimetres short.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perception.stereo.tree import SkeletonTree

__all__ = ["LENGTH_NOISE", "LengthNoise", "SegmentEnds", "passed_crossings", "segment_ends"]


@dataclass(frozen=True, slots=True)
class LengthNoise:
    """The constants of the error model (module docstring), metres.

    Attributes
    ----------
    base_m : float
        ``a``: the error of a short segment (ends placed to a pixel or two).
    per_m : float
        ``b``: the error per metre of segment (depth noise and smoothing along the path).
    merged_m : float
        ``s_merged``: added in quadrature per end at a merged junction.
    truncated_m : float
        ``s_truncated``: added in quadrature for a truncated segment, and per loose end.
    crossing_m : float
        ``s_crossing``: added in quadrature per crossing the segment passes.
    unlocated_m : float
        ``s_unlocated``: added in quadrature per end at a junction whose centre was not found.
    """

    base_m: float
    per_m: float
    merged_m: float
    truncated_m: float
    crossing_m: float = 0.0
    unlocated_m: float = 0.0

    def std(self, length_m: float, ends: SegmentEnds) -> float:
        """The standard deviation (m) of one observed segment's length.

        Parameters
        ----------
        length_m : float
            Its observed length.
        ends : SegmentEnds
            What its ends are (:func:`segment_ends`).

        Returns
        -------
        float
            Metres, > 0.

        Examples
        --------
        >>> noise = LengthNoise(base_m=0.001, per_m=0.002, merged_m=0.002, truncated_m=0.004)
        >>> round(noise.std(0.5, SegmentEnds()), 4)
        0.002
        >>> round(noise.std(0.5, SegmentEnds(merged=1)), 4)
        0.0028
        """
        plain = self.base_m + self.per_m * max(length_m, 0.0)
        extra = ends.merged * self.merged_m**2
        extra += (int(ends.truncated) + ends.loose) * self.truncated_m**2
        extra += ends.crossings * self.crossing_m**2
        extra += ends.unlocated * self.unlocated_m**2
        return math.sqrt(plain**2 + extra)


#: Fitted by ``nice -n 10 .venv/bin/python bench/length_noise.py`` on 2026-12-17 (seeds 0–99,
#: paper harness and movo, full and partial views; the table is in docs/STEREO.md): a = 2.12 mm,
#: b = 1.54 mm per metre, s_merged = 0, s_truncated = 3.29 mm; s_crossing is not measured and
#: takes s_truncated's value (module notes). s_unlocated = 3.96 mm was fitted on 2026-12-25 by
#: the same command with ``--hold`` (those constants kept; 84 segments with such an end among
#: 6,471: 39 % of them within 2σ without it, 95 % with it). The full refit of that day gives
#: a = 1.39 mm, b = 1.74 mm per metre, s_merged = 0.78 mm, s_truncated = 3.63 mm, s_unlocated
#: = 4.30 mm: σ of a plain segment shorter than 3.6 m is smaller than with the constants here,
#: which are kept (wider: more doubt, never less).
LENGTH_NOISE = LengthNoise(
    base_m=0.00212,
    per_m=0.00154,
    merged_m=0.0,
    truncated_m=0.00329,
    crossing_m=0.00329,
    unlocated_m=0.00396,
)


@dataclass(frozen=True, slots=True)
class SegmentEnds:
    """What the ends of one observed segment are, as far as its length's error goes.

    Attributes
    ----------
    leaf : bool
        One end is a leaf (its length includes the tip beyond where thinning stops).
    truncated : bool
        The segment leaves the frame.
    merged : int
        Its ends (0–2) at a junction contracted from several branch points.
    loose : int
        Its ends (0–2) where the MST cut a loop of the skeleton.
    crossings : int
        Crossings it passes (:attr:`SkeletonTree.crossings`; a cable that passes one twice
        counts twice).
    unlocated : int
        Its ends (0–2) at a branch node whose junction centre was not found.
    """

    leaf: bool = False
    truncated: bool = False
    merged: int = 0
    loose: int = 0
    crossings: int = 0
    unlocated: int = 0


def segment_ends(
    tree: SkeletonTree, *, located: Collection[int] | None = None
) -> list[SegmentEnds]:
    """Each segment's :class:`SegmentEnds`, in ``tree.segments`` order.

    Parameters
    ----------
    tree : SkeletonTree
        The pruned tree the observed graph is made of.
    located : collection of int, optional
        The branch nodes whose junction centre was found; the ends at any other branch node
        count as ``unlocated``. ``None``: none is counted.

    Returns
    -------
    list of SegmentEnds
    """
    deg = tree.degree()
    merged = set(tree.merged_nodes)
    loose = set(tree.loose_ends)
    found = None if located is None else set(located)
    unlocated = set() if found is None else {n for n, d in deg.items() if d >= 3 and n not in found}
    return [
        SegmentEnds(
            leaf=deg[s.a] == 1 or deg[s.b] == 1,
            truncated=s.truncated,
            merged=(s.a in merged) + (s.b in merged),
            loose=(s.a in loose) + (s.b in loose),
            crossings=passed_crossings(tree, s.pixels),
            unlocated=(s.a in unlocated) + (s.b in unlocated),
        )
        for s in tree.segments
    ]


def passed_crossings(tree: SkeletonTree, pixels: NDArray[np.intp]) -> int:
    """How many times a pixel path runs across one of the tree's crossings.

    Parameters
    ----------
    tree : SkeletonTree
    pixels : (N, 2) ndarray of intp
        A path of the tree, ``(row, col)``.

    Returns
    -------
    int
        The passes (:class:`perception.stereo.crossings.CrossingPass`) whose pixel a quarter of
        the way across the path runs through (not the middle one: where two passes cross, they
        may share it).
    """
    if not tree.crossings or not len(pixels):
        return 0
    width = tree.shape[1]
    keys = np.unique(pixels[:, 0].astype(np.int64) * width + pixels[:, 1])
    marks = np.array(
        [
            int(way.pixels[len(way.pixels) // 4][0]) * width
            + int(way.pixels[len(way.pixels) // 4][1])
            for crossing in tree.crossings
            for way in crossing.passes
        ],
        dtype=np.int64,
    )
    return int(np.isin(marks, keys).sum())
