"""Pairing costs and the End Pairs of each intersection: [CVF-DLO]_ §III-A, Eqs. 2–8, Fig. 3.

Two path ends ``i, j`` at one intersection, with the features of
:mod:`perception.dlo.features` (location, direction ``v``, colour ``P_color``), cost

* ``C_H`` (Eqs. 2–4): half the Euclidean distance of their colours in the HSV cone,
* ``C_D`` (Eq. 5): how far ``v_j`` is from the straight continuation ``−v_i``,
* ``C_C`` (Eq. 6): how far the better of ``−v_i`` and ``v_j`` is from the chord ``v_ij``,
* ``C_P = C_H + C_D + C_C`` (Eq. 7).

At each intersection the cheapest pair is taken, its ends removed, and so on (Fig. 3): the
*End Pairs*. ``C_H,conn`` (Eq. 8) scores the colour consistency of a connection through its
midpoint, for choosing between overlapping connections and for the route selection of §III-C.

Coordinates are ``(row, col)`` everywhere; directions are ``(d_row, d_col)``. Dot products and
norms do not depend on the axis order, so every cost equals the paper's ``(x, y)`` one.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
from numpy.typing import NDArray

from graphs.routes import hsv_cost
from perception.dlo.features import (
    DEFAULT_WINDOW,
    EndFeature,
    Reducer,
    end_features,
    pixel_points,
)
from perception.dlo.skeleton import PathEnd, Skeleton

__all__ = [
    "EndPair",
    "Leftover",
    "Pairing",
    "connection_hue_cost",
    "cost_matrix",
    "curvature_cost",
    "direction_cost",
    "greedy_pairs",
    "hue_cost",
    "pair_ends",
    "pairing_cost",
]

#: What happens to an end left alone at an intersection (:func:`greedy_pairs`).
Leftover = Literal["unpaired", "attach"]

_LEFTOVERS: Final = ("unpaired", "attach")


@dataclass(frozen=True, slots=True)
class EndPair:
    """One End Pair of an intersection, with the terms of its cost.

    Attributes
    ----------
    end_a, end_b : PathEnd
        The two ends, ``end_a`` first in the intersection's order.
    cost : float
        ``C_P`` of Eq. 7.
    hue, direction, curvature : float
        ``C_H`` (Eq. 4), ``C_D`` (Eq. 5) and ``C_C`` (Eq. 6); ``cost`` is their sum.
    hue_conn : float
        ``C_H,conn`` of Eq. 8 (:func:`connection_hue_cost`).
    """

    end_a: PathEnd
    end_b: PathEnd
    cost: float
    hue: float
    direction: float
    curvature: float
    hue_conn: float


@dataclass(frozen=True, slots=True, eq=False)
class Pairing:
    """The End Pairs of one intersection (Fig. 3).

    Attributes
    ----------
    intersection : int
        Index in :attr:`Skeleton.intersections`.
    ends : tuple of PathEnd
        The intersection's ends, numbered as in :attr:`costs` (its :attr:`Intersection.ends`).
    pairs : tuple of EndPair
        In the order the greedy rule chose them, cheapest first.
    unpaired : tuple of PathEnd
        The ends left over: one where the number of ends is odd (a bifurcation's branch end),
        none where it is even, or with ``leftover="attach"``.
    costs : (n, n) ndarray of float64
        ``C_P`` of every pair of :attr:`ends` (Fig. 3's tables); ``inf`` on the diagonal.
        Read-only.
    """

    intersection: int
    ends: tuple[PathEnd, ...]
    pairs: tuple[EndPair, ...]
    unpaired: tuple[PathEnd, ...]
    costs: NDArray[np.float64]


# ---------------------------------------------------------------------------------------------
# costs of one pair (Eqs. 4–7)


def hue_cost(a: EndFeature, b: EndFeature) -> float:
    """``C_H = ‖P_color,i − P_color,j‖₂ / 2`` (Eq. 4, with ``P_color`` of Eqs. 2–3).

    ``0`` for equal colours. As printed, Eq. 2 scales the hue circle by ``sat`` alone (a
    cylinder of radius 1 and height 1, not the cone of the text, whose radius would be
    ``sat·val``), so the cost lies in ``[0, √5 / 2]``: ``1`` between opposite saturated hues
    of equal value, ``√5 / 2`` between such a hue at value 1 and another at value 0.

    Parameters
    ----------
    a, b : EndFeature
        The two ends' features (:func:`~perception.dlo.features.end_features`).

    Returns
    -------
    float
        ``C_H``.
    """
    return hsv_cost(a.hsv, b.hsv)


def direction_cost(a: EndFeature, b: EndFeature) -> float:
    """``C_D = (1 − (−v_i · v_j) / (‖v_i‖ ‖v_j‖)) / 2`` (Eq. 5), in ``[0, 1]``.

    Both ``v`` point into their paths, so a straight continuation has ``v_j = −v_i`` and
    costs 0; two ends pointing the same way (a hairpin) cost 1. An unknown direction
    (``(0, 0)``) makes the cosine 0 and the cost ½.

    Parameters
    ----------
    a, b : EndFeature
        The two ends' features (:func:`~perception.dlo.features.end_features`).

    Returns
    -------
    float
        ``C_D``.
    """
    return float(_pair_terms(a, b)[1])


def curvature_cost(a: EndFeature, b: EndFeature) -> float:
    """``C_C = (1 − max(−v_i · v_ij / (‖v_i‖ ‖v_ij‖), v_j · v_ij / (‖v_j‖ ‖v_ij‖))) / 2`` (Eq. 6).

    ``v_ij`` runs from end ``i``'s location to end ``j``'s. A connection that leaves ``i``
    against ``v_i`` (into the intersection) and arrives at ``j`` along ``v_j`` follows the
    chord: 0. The ``max`` keeps the smaller of the two angle errors (the paper's "minor
    error"). Swapping ``i`` and ``j`` swaps the two cosines, so the cost is symmetric. Ends at
    one pixel (``v_ij = 0``) make both cosines 0 and the cost ½. In ``[0, 1]``.

    Parameters
    ----------
    a, b : EndFeature
        The two ends' features (:func:`~perception.dlo.features.end_features`).

    Returns
    -------
    float
        ``C_C``.
    """
    return float(_pair_terms(a, b)[2])


def pairing_cost(a: EndFeature, b: EndFeature) -> float:
    """``C_P = C_H + C_D + C_C`` (Eq. 7), unweighted as in the paper; in ``[0, 2 + √5/2]``.

    Parameters
    ----------
    a, b : EndFeature
        The two ends' features (:func:`~perception.dlo.features.end_features`).

    Returns
    -------
    float
        ``C_P``.
    """
    return float(_pair_terms(a, b).sum())


def connection_hue_cost(
    a: EndFeature,
    b: EndFeature,
    image: NDArray[np.uint8],
) -> float:
    """``C_H,conn = C_H(P_1, P_1,2) + C_H(P_1,2, P_2)`` (Eq. 8).

    ``P_1,2`` is the midpoint of the connection: the pixel at the rounded mean of the two
    ends' locations, its colour read from ``image``. Where connections overlap (a crossing,
    whose two straight connections share the centre), the one of smallest ``C_H,conn`` is
    the cable on top and is preferred (§III-A); §III-C's route costs (Eq. 11) use the same
    colour distance.

    Parameters
    ----------
    a, b : EndFeature
    image : (H, W, 3) ndarray of uint8
        The source image, BGR, that the features came from.

    Returns
    -------
    float
        In ``[0, √5]``.

    Raises
    ------
    ValueError
        ``image`` is not ``(H, W, 3)`` uint8, or the midpoint lies outside it.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"image must be (H, W, 3) uint8 BGR, got {img.dtype} {img.shape}")
    mid = _midpoint(a.location, b.location)
    if not (0 <= mid[0] < img.shape[0] and 0 <= mid[1] < img.shape[1]):
        raise ValueError(f"midpoint {mid} of the connection lies outside the {img.shape} image")
    m = pixel_points(img, np.array([mid], dtype=np.intp))[0]
    ca, cb = np.asarray(a.color), np.asarray(b.color)
    return float((np.linalg.norm(ca - m) + np.linalg.norm(m - cb)) / 2.0)


def cost_matrix(features: Sequence[EndFeature]) -> NDArray[np.float64]:
    """The terms of Eqs. 4–6 for every pair of ``features``, vectorised.

    Parameters
    ----------
    features : sequence of n EndFeature

    Returns
    -------
    (3, n, n) ndarray of float64
        ``C_H``, ``C_D`` and ``C_C``; each symmetric, ≥ 0, ``inf`` on the diagonal (an end
        does not pair with itself). ``C_P`` (Eq. 7) is ``cost_matrix(f).sum(axis=0)``.

    Examples
    --------
    >>> from perception.dlo.skeleton import PathEnd
    >>> def f(k, loc, d):
    ...     return EndFeature(PathEnd(k, 0, loc, 0), loc, d, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0))
    >>> c = cost_matrix([f(0, (0, -5), (0.0, -1.0)), f(1, (0, 5), (0.0, 1.0))])
    >>> c[:, 0, 1].round(6) + 0.0  # a straight continuation of one colour costs nothing
    array([0., 0., 0.])
    """
    n = len(features)
    loc = np.array([f.location for f in features], dtype=np.float64).reshape(n, 2)
    vec = np.array([f.direction for f in features], dtype=np.float64).reshape(n, 2)
    col = np.array([f.color for f in features], dtype=np.float64).reshape(n, 3)
    return _cost_terms(loc, vec, col)


# ---------------------------------------------------------------------------------------------
# End Pairs (Fig. 3)


def greedy_pairs(
    costs: NDArray[np.floating] | Sequence[Sequence[float]],
    *,
    leftover: Leftover = "unpaired",
) -> tuple[list[tuple[int, int, float]], list[int]]:
    """The End Pairs of one intersection from its ``C_P`` matrix (§III-A, Fig. 3).

    Parameters
    ----------
    costs : (n, n) array_like of float
        ``C_P`` of each pair of ends, symmetric; only the upper triangle is read. ``inf``
        (or NaN) marks a pair that may not be made.
    leftover : {"unpaired", "attach"}, optional
        What happens to an end left alone (an odd number of ends, or no finite partner).
        ``"unpaired"`` (default): it stays unpaired — the branch end of a bifurcation, or a
        cable that ends at the crossing. ``"attach"``: it is also paired with its cheapest
        finite partner, which then belongs to two pairs; this reads the paper's "until all
        endpoints are included in End Pairs" literally and lets a route go from the trunk of a
        bifurcation into either branch.

    Returns
    -------
    pairs : list of (int, int, float)
        ``(i, j, cost)`` with ``i < j``, in the order they were chosen (cheapest first).
    unpaired : list of int
        Ends in no pair, ascending.

    Raises
    ------
    ValueError
        ``costs`` is not square, or an unknown ``leftover``.

    Notes
    -----
    Number the ends, cost every combination of two, take the cheapest, remove both its ends
    from the search domain, repeat while two ends remain. Ties go to the smaller ``(i, j)``.
    Sorting the ``n(n−1)/2`` pairs once and scanning them is the same rule: O(n² log n).

    Examples
    --------
    Fig. 3(A): a bifurcation of three ends; 1–3 is cheapest, 2 is left over.

    >>> greedy_pairs([[0, 1.31, 0.27], [1.31, 0, 0.48], [0.27, 0.48, 0]])
    ([(0, 2, 0.27)], [1])
    """
    c = np.asarray(costs, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"costs must be a square matrix, got shape {c.shape}")
    if leftover not in _LEFTOVERS:
        raise ValueError(f"leftover must be one of {_LEFTOVERS}, got {leftover!r}")
    return _greedy(c, leftover=leftover)


def pair_ends(
    skeleton: Skeleton,
    image: NDArray[np.uint8],
    *,
    window: int = DEFAULT_WINDOW,
    color_samples: int | None = None,
    reducer: Reducer = "median",
    leftover: Leftover = "unpaired",
    features: Mapping[PathEnd, EndFeature] | None = None,
) -> tuple[Pairing, ...]:
    """The End Pairs of every intersection of ``skeleton`` (§III-A, Eqs. 2–8, Fig. 3).

    Parameters
    ----------
    skeleton : Skeleton
    image : (H, W, 3) ndarray of uint8
        The source image, BGR, of the mask's size.
    window, color_samples, reducer
        As in :func:`end_features`.
    leftover : {"unpaired", "attach"}, optional
        As in :func:`greedy_pairs`.
    features : mapping of PathEnd to EndFeature, optional
        Features already computed with :func:`end_features` (then ``window``,
        ``color_samples`` and ``reducer`` are not used).

    Returns
    -------
    tuple of Pairing
        One per intersection, in the order of :attr:`Skeleton.intersections`.

    Raises
    ------
    ValueError
        As :func:`end_features` and :func:`greedy_pairs`, or ``features`` lacks an end of an
        intersection.

    Examples
    --------
    >>> import cv2
    >>> m = np.zeros((60, 60), np.uint8)
    >>> _ = cv2.line(m, (5, 30), (55, 30), 1, 5); _ = cv2.line(m, (30, 5), (30, 55), 1, 5)
    >>> image = np.full((60, 60, 3), 200, np.uint8)
    >>> from perception.dlo.skeleton import skeletonize_mask
    >>> (cross,) = pair_ends(skeletonize_mask(m.astype(bool)), image)
    >>> len(cross.pairs), len(cross.unpaired)
    (2, 0)
    """
    if leftover not in _LEFTOVERS:
        raise ValueError(f"leftover must be one of {_LEFTOVERS}, got {leftover!r}")
    if features is None:
        features = end_features(
            skeleton, image, window=window, color_samples=color_samples, reducer=reducer
        )
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[:2] != skeleton.shape:
        raise ValueError(
            f"image must be (H, W, 3) uint8 of the mask's size {skeleton.shape}, "
            f"got {img.dtype} {img.shape}"
        )
    out = []
    for inter in skeleton.intersections:
        missing = [e for e in inter.ends if e not in features]
        if missing:
            raise ValueError(f"features lack end {missing[0]} of intersection {inter.index}")
        feats = [features[e] for e in inter.ends]
        terms = cost_matrix(feats)
        total = terms.sum(axis=0)
        chosen, alone = _greedy(total, leftover=leftover)
        pairs = tuple(
            EndPair(
                inter.ends[i],
                inter.ends[j],
                float(cost),
                float(terms[0, i, j]),
                float(terms[1, i, j]),
                float(terms[2, i, j]),
                connection_hue_cost(feats[i], feats[j], img),
            )
            for i, j, cost in chosen
        )
        total.setflags(write=False)
        out.append(
            Pairing(inter.index, inter.ends, pairs, tuple(inter.ends[k] for k in alone), total)
        )
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# kernels: valid input assumed from here on


def _midpoint(p: tuple[int, int], q: tuple[int, int]) -> tuple[int, int]:
    return (int(np.rint((p[0] + q[0]) / 2)), int(np.rint((p[1] + q[1]) / 2)))


def _pair_terms(a: EndFeature, b: EndFeature) -> NDArray[np.float64]:
    """``(C_H, C_D, C_C)`` of one pair."""
    return cost_matrix([a, b])[:, 0, 1]


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vectors along the last axis scaled to unit length; zero vectors stay zero."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def _cost_terms(
    loc: NDArray[np.float64], vec: NDArray[np.float64], col: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``C_H``, ``C_D``, ``C_C`` (Eqs. 4–6) of all pairs.

    Strategy: with n ends, ``col[:, None] − col[None]`` is the (n, n, 3) colour difference of
    Eq. 4; the unit directions' Gram matrix gives the cosines of Eq. 5; the (n, n, 2) unit
    chords ``u[i, j] = (loc_j − loc_i) / ‖·‖`` dotted with ``v_i`` (row-wise) and ``v_j``
    (column-wise) give the two cosines of Eq. 6.
    """
    n = len(loc)
    u = _unit(vec)
    c_h = np.linalg.norm(col[:, None, :] - col[None, :, :], axis=-1) / 2.0
    c_d = (1.0 + u @ u.T) / 2.0  # (1 − (−v_i·v_j)) / 2 with unit v
    chord = _unit(loc[None, :, :] - loc[:, None, :])
    cos_i = -np.einsum("ik,ijk->ij", u, chord)
    cos_j = np.einsum("jk,ijk->ij", u, chord)
    c_c = (1.0 - np.maximum(cos_i, cos_j)) / 2.0
    terms = np.clip(np.stack([c_h, c_d, c_c]), 0.0, None)  # rounding below 0
    idx = np.arange(n)
    terms[:, idx, idx] = np.inf
    return terms


def _greedy(
    c: NDArray[np.float64], *, leftover: Leftover
) -> tuple[list[tuple[int, int, float]], list[int]]:
    n = c.shape[0]
    ii, jj = np.triu_indices(n, 1)
    cost = c[ii, jj]
    ok = np.isfinite(cost)
    ii, jj, cost = ii[ok], jj[ok], cost[ok]
    order = np.lexsort((jj, ii, cost))  # by cost, ties by (i, j)
    free = np.ones(n, dtype=bool)
    pairs: list[tuple[int, int, float]] = []
    for k in order.tolist():
        i, j = int(ii[k]), int(jj[k])
        if free[i] and free[j]:
            pairs.append((i, j, float(cost[k])))
            free[i] = free[j] = False
            if free.sum() < 2:
                break
    alone = np.flatnonzero(free).tolist()
    if leftover == "attach":
        still = []
        upper = np.triu(np.ones((n, n), dtype=bool), 1) & np.isfinite(c)
        up = np.where(upper, c, np.inf)
        sym = np.minimum(up, up.T)  # the upper triangle, mirrored
        for k in alone:
            j = int(np.argmin(sym[k]))
            if not np.isfinite(sym[k, j]):
                still.append(k)
                continue
            a, b = min(k, j), max(k, j)
            pairs.append((a, b, float(c[a, b])))
        alone = still
    return pairs, [int(k) for k in alone]
