"""Cross-view merging of path3Ds: one cable stretch seen by several views becomes one path3D.

[CVF-DLO]_ §III-B, Eq. 10 and Fig. 4b. Path3Ds of two views whose viewing directions differ by
less than the horizontal field of view are compared: both curves are discretised every
``step`` (5 mm), a KD-tree of one gives each point of the other its nearest neighbour, pairs
closer than ``ε`` = 15 mm are adjacent (Eq. 10), and the two are one cable stretch when the
adjacent pairs form one continuous run at least ``min_overlap`` long (:func:`find_overlap`).

Beyond [CVF-DLO]_, the run must also be *end-consistent*: at each end of the run one of the two
curves ends (within ``end_tol``), as two views' coverage of one stretch must; two branches that
leave a bifurcation side by side are close for a few centimetres and then part, and are not
merged.

Overlapping path3Ds are merged progressively (:func:`merge_path3ds`; the longest first, then
each one overlapping what is merged so far, as in Fig. 4b): a reference polyline grows by the
parts of each newcomer beyond its ends, every member's points are placed on it by their arc
length ``s`` (:func:`~perception.scene.path3d.locate`) and the union is refitted (Eq. 9). Each
member's path ends are carried, with their ``s``, so that the End Pairs of every view can be
moved onto the merged path3Ds (:mod:`perception.scene.carry`).

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from perception.scene.path3d import EPSILON, STEP, CarriedEnd, Path3D, fit_bspline, locate, resample

__all__ = [
    "END_TOL",
    "MIN_OVERLAP",
    "MIN_OVERLAP_SHARE",
    "Overlap",
    "find_overlap",
    "merge_path3ds",
]

#: An adjacent run must be this long (m), or cover this share of the shorter curve.
MIN_OVERLAP: Final = 0.05
MIN_OVERLAP_SHARE: Final = 0.6
#: A run "reaches" a curve's end when it stops this close to it (m).
END_TOL: Final = 0.04


@dataclass(frozen=True, slots=True)
class Overlap:
    """An end-consistent run of adjacent points of two discretised curves ([CVF-DLO]_ Eq. 10).

    ``a_run`` and ``b_run`` are index ranges (inclusive) into the two sample arrays;
    ``reversed`` says the second curve runs against the first.
    """

    a_run: tuple[int, int]
    b_run: tuple[int, int]
    length: float
    reversed: bool


def find_overlap(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    *,
    eps: float = EPSILON,
    min_overlap: float = MIN_OVERLAP,
    min_share: float = MIN_OVERLAP_SHARE,
    end_tol: float = END_TOL,
    step: float = STEP,
) -> Overlap | None:
    """The end-consistent adjacent run of two discretised curves ([CVF-DLO]_ Eq. 10).

    Parameters
    ----------
    a, b : (K, 3), (L, 3) ndarray
        Curves sampled every ``step``.
    eps : float
        Adjacency distance ε (m).
    min_overlap, min_share : float
        The run must be at least ``min(min_overlap, min_share × shorter length)`` long.
    end_tol : float
        How close to a curve's end a run must stop to count as reaching it (m).
    step : float
        The spacing of both curves' samples (m).

    Returns
    -------
    Overlap or None
        The longest run of adjacent points, ``None`` where there is none long enough or it
        is not end-consistent (see the module notes).

    Examples
    --------
    Two views of one straight stretch, one of them seeing its first 20 cm:

    >>> import numpy as np
    >>> line = np.linspace([0, 0, 1], [0.5, 0, 1], 101)
    >>> find_overlap(line, line[:41] + [0, 0.005, 0]).b_run
    (0, 40)
    >>> find_overlap(line, line + [0, 0.03, 0]) is None  # 30 mm apart: not adjacent
    True
    """
    from scipy.spatial import cKDTree

    if len(a) < 2 or len(b) < 2:
        return None
    d, j = cKDTree(b).query(a, distance_upper_bound=eps)
    close = np.isfinite(d)
    if not close.any():
        return None
    i0, i1 = _longest_run(close)
    len_a, len_b = (len(a) - 1) * step, (len(b) - 1) * step
    run = (i1 - i0) * step
    if run < min(min_overlap, min_share * min(len_a, len_b)):
        return None
    j0, j1 = int(j[i0]), int(j[i1])
    rev = j1 < j0
    tol = round(end_tol / step)
    # at each end of the run, one of the two curves must end
    a_start, a_stop = i0 <= tol, i1 >= len(a) - 1 - tol
    b_lo, b_hi = min(j0, j1) <= tol, max(j0, j1) >= len(b) - 1 - tol
    b_at_a_start = b_hi if rev else b_lo
    b_at_a_stop = b_lo if rev else b_hi
    if not (a_start or b_at_a_start) or not (a_stop or b_at_a_stop):
        return None
    return Overlap((i0, i1), (j0, j1), run, rev)


def merge_path3ds(
    paths: Sequence[Path3D],
    *,
    directions: Mapping[str, NDArray[np.float64]],
    fov: float,
    eps: float = EPSILON,
    min_overlap: float = MIN_OVERLAP,
    end_tol: float = END_TOL,
    step: float = STEP,
) -> tuple[list[Path3D], list[tuple[str, str]]]:
    """Merge the path3Ds of overlapping views ([CVF-DLO]_ §III-B, Fig. 4b).

    Parameters
    ----------
    paths : sequence of Path3D
        Single-view path3Ds (:func:`view_path3ds`).
    directions : mapping of view → (3,) ndarray
        Unit viewing direction of each view.
    fov : float
        Horizontal field of view (radians): only views closer in direction are compared.
    eps : float
        Adjacency distance ε of Eq. 10 (m).
    min_overlap : float
        The adjacent run must be at least this long (m; see :func:`find_overlap`).
    end_tol : float
        How close to a curve's end a run must stop to reach it (m).
    step : float
        Sampling step of the curves and the merged fits (m).

    Returns
    -------
    merged : list of Path3D
        Ids ``s{k}``, in order of their first member; single path3Ds keep their members.
    overlaps : list of (str, str)
        The pairs of path3D ids found adjacent.
    """
    n = len(paths)
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    cos_fov = math.cos(fov)
    edges: dict[int, list[int]] = {i: [] for i in range(n)}
    pairs: list[tuple[str, str]] = []
    for i in range(n):
        for j in range(i + 1, n):
            vi, vj = paths[i].views[0], paths[j].views[0]
            if vi == vj or float(np.dot(directions[vi], directions[vj])) < cos_fov:
                continue
            if not _boxes_meet(paths[i].curve.samples, paths[j].curve.samples, eps):
                continue
            ov = find_overlap(
                paths[i].curve.samples,
                paths[j].curve.samples,
                eps=eps,
                min_overlap=min_overlap,
                end_tol=end_tol,
                step=step,
            )
            if ov is None:
                continue
            edges[i].append(j)
            edges[j].append(i)
            pairs.append((paths[i].id, paths[j].id))
            parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    merged: list[Path3D] = []
    for members in sorted(groups.values(), key=min):
        group = [paths[i] for i in members]
        merged += _merge_group(group, edges, members, eps, min_overlap, end_tol, step)
    return [_renamed(p, f"s{k}") for k, p in enumerate(merged)], pairs


def _longest_run(flags: NDArray[np.bool_]) -> tuple[int, int]:
    """``(first, last)`` index of the longest run of True."""
    padded = np.r_[False, flags, False].astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    starts, stops = change[::2], change[1::2] - 1
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def _boxes_meet(a: NDArray[np.float64], b: NDArray[np.float64], eps: float) -> bool:
    return bool(np.all(a.min(0) - eps <= b.max(0)) and np.all(b.min(0) - eps <= a.max(0)))


def _merge_group(
    group: list[Path3D],
    edges: Mapping[int, list[int]],
    ids: list[int],
    eps: float,
    min_overlap: float,
    end_tol: float,
    step: float,
) -> list[Path3D]:
    """Progressively merge one group of overlapping path3Ds; leftovers stay as they are."""
    if len(group) == 1:
        return group
    by_id = dict(zip(ids, group, strict=True))
    order = sorted(ids, key=lambda i: -by_id[i].curve.length)
    first = order[0]
    ref = by_id[first].curve.samples
    done = [first]
    todo = order[1:]
    progress = True
    while todo and progress:
        progress = False
        for i in list(todo):
            if not any(j in done for j in edges[i]):
                continue
            b = by_id[i].curve.samples
            ov = find_overlap(ref, b, eps=eps, min_overlap=min_overlap, end_tol=end_tol, step=step)
            if ov is None:
                continue
            ref = _extend(ref, b, ov, end_tol, step)
            done.append(i)
            todo.remove(i)
            progress = True
    out = [_combine([by_id[i] for i in done], ref, eps, step)]
    if todo:  # members that fit no longer once the rest was merged: merge among themselves
        out += _merge_group([by_id[i] for i in todo], edges, todo, eps, min_overlap, end_tol, step)
    return out


def _extend(
    ref: NDArray[np.float64],
    b: NDArray[np.float64],
    ov: Overlap,
    end_tol: float,
    step: float,
) -> NDArray[np.float64]:
    """The reference grown by the parts of ``b`` beyond its ends."""
    if ov.reversed:
        b = b[::-1]
        j0, j1 = len(b) - 1 - ov.b_run[0], len(b) - 1 - ov.b_run[1]
    else:
        j0, j1 = ov.b_run
    i0, i1 = ov.a_run
    tol = round(end_tol / step)
    grow_head = i0 <= tol and j0 > 0
    grow_tail = i1 >= len(ref) - 1 - tol and j1 < len(b) - 1
    head = b[:j0] if grow_head else b[:0]
    tail = b[j1 + 1 :] if grow_tail else b[:0]
    core = ref[(i0 if grow_head else 0) : (i1 + 1 if grow_tail else len(ref))]
    return resample(np.vstack([head, core, tail]), step)


def _combine(members: list[Path3D], ref: NDArray[np.float64], eps: float, step: float) -> Path3D:
    """All members' points placed on the reference by arc length, refitted as one curve."""
    if len(members) == 1:
        return members[0]
    pts = np.vstack([m.points for m in members])
    s, d = locate(ref, pts)
    keep = d <= 2.0 * eps
    order = np.argsort(s[keep], kind="stable")
    pts_k, s_k = pts[keep][order], s[keep][order]
    carried = []
    for m in members:
        for c in m.carried:
            (sc,), _ = locate(ref, np.asarray(c.point))
            inner = m.points[len(m.points) // 2]
            (si,), _ = locate(ref, inner)
            carried.append(CarriedEnd(c.key, float(sc), 1 if si >= sc else -1, c.point))
    curve = fit_bspline(pts_k, parameter=s_k, step=step)
    views = tuple(dict.fromkeys(v for m in members for v in m.views))
    names = tuple(n for m in members for n in m.members)
    fine = anchor = None
    if any(m.refined is not None for m in members):
        fine = np.vstack([m.points if m.refined is None else m.refined for m in members])
        anchor = np.concatenate(
            [np.zeros(len(m.points), bool) if m.anchored is None else m.anchored for m in members]
        )
        fine, anchor = fine[keep][order], anchor[keep][order]
    return Path3D("", views, pts_k, s_k, ref, curve, tuple(carried), names, fine, anchor)


def _renamed(p: Path3D, name: str) -> Path3D:
    return Path3D(
        name,
        p.views,
        p.points,
        p.s,
        p.reference,
        p.curve,
        p.carried,
        p.members,
        p.refined,
        p.anchored,
    )
