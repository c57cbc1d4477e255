"""Crossing or bifurcation: what each junction of an image is, judged from the skeleton.

A cable mask gives the same kind of skeleton junction in two different scenes: two loose cables
lying across each other (a *crossing*: each cable passes straight through and continues on the
far side) and a harness whose trunk splits (a *bifurcation*: routes share the trunk, and one end
leads into several). The two need different treatment later on — at a crossing each end
continues into exactly one other and the one route of each cable end is kept
(:func:`~graphs.routes.select_routes`), at a bifurcation every route through the trunk is real —
so ``branched="auto"`` of :func:`~perception.instances.segment_instances` asks here, junction by
junction, instead of taking one flag for the whole image.

:func:`judge_junctions` calls a junction a crossing when its ends pair up into cables that go
straight through: an even number of ends, and a pairing of all of them in which no cable turns
by more than ``max_turn`` degrees (the End Pairs' turn, ``C_D`` of [CVF-DLO]_ Eq. 5, from the
same width-scaled end directions the matching uses) and none changes its width by more than
``max_ratio`` (:func:`arm_width`: a cable keeps its width through a crossing, a trunk of two
cables is wider than the branch it continues into). Everything else is a bifurcation: three
ends (a Y or a T), or ends that cannot all continue as cables (a trunk splitting in three, two
branches leaving a bundle at one point). A junction of two ends (a gap of the mask bridged) is
a crossing: one cable passes through.

Thinning splits a shallow crossing into two three-ended junctions joined by a short path (where
the two cables overlap), and each alone looks like a Y. So junctions joined by short paths are
also judged as one group, on the group's ends without those paths: within ``reach`` widths, a
group whose ends go straight through makes each of its junctions a crossing; within ``merge``
widths, it is also merged into one junction (:func:`merge_junctions`), as the skeleton's own
merge (``merge_dist`` of :func:`~perception.dlo.skeleton.skeletonize_mask`) makes every such
pair one with ``branched=False``. Two bifurcations close together on a trunk (a K) never pass:
the branch leaving the first junction points on past the second, and no straight pairing
exists; nor does a bundle from which one cable loops off and rejoins: its ends pair straight
through, as a cable crossing itself would, but from the bundle's width into the loop's.

Everything is read off the skeleton, its distance transform and the end directions the
matching computes anyway, so judging costs well under a millisecond per image.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Final, Literal, Protocol

import numpy as np

from perception.dlo.crossing import straight_through
from perception.dlo.skeleton import Intersection, PathEnd, Skeleton
from perception.instances.cleanup import rebuild_skeleton

__all__ = [
    "JUNCTION_KINDS",
    "CrossingSettings",
    "JunctionKind",
    "arm_width",
    "crossing_settings",
    "judge_junctions",
    "merge_junctions",
]

#: What a junction was taken for: two cables crossing, or a harness branching.
JunctionKind = Literal["crossing", "bifurcation"]
#: The values of :data:`JunctionKind`.
JUNCTION_KINDS: Final = ("crossing", "bifurcation")


def arm_width(skeleton: Skeleton, end: PathEnd, width: float) -> float:
    """Width (px) of the cable or bundle on ``end``'s path, just beyond the junction.

    Twice the median distance to the background over the path pixels 0.5 to 2.5 ``width``
    from the end (the middle half of a shorter path): past the junction, where the mask
    widens as the cables meet, and before the path bends far away.

    Parameters
    ----------
    skeleton : Skeleton
    end : PathEnd
        An end of an open path.
    width : float
        The image's cable width, px.

    Returns
    -------
    float
    """
    px = skeleton.paths[end.path].pixels
    if end.side == 1:
        px = px[::-1]
    a, b = round(0.5 * width), max(round(2.5 * width), round(0.5 * width) + 3)
    run = px[a:b] if len(px) > b else px[len(px) // 4 : max(len(px) // 4 + 1, 3 * len(px) // 4)]
    half = np.sort(skeleton.distance[run[:, 0], run[:, 1]])
    n = len(half)  # the median, without np.median's per-call overhead
    return float(half[n // 2] + half[(n - 1) // 2])


def judge_junctions(
    skeleton: Skeleton,
    directions: Mapping[PathEnd, tuple[float, float]],
    width: float,
    *,
    merge: float,
    reach: float,
    max_turn: float,
    max_ratio: float,
) -> tuple[Skeleton, tuple[JunctionKind, ...]]:
    """Each junction's kind, with the crossings split by thinning merged (see the module notes).

    Parameters
    ----------
    skeleton : Skeleton
        Simplified (:func:`~perception.instances.cleanup.simplify_skeleton`), gaps bridged
        or not.
    directions : mapping of PathEnd to (float, float)
        Unit direction of every end into its path.
    width : float
        The cable width, px.
    merge : float
        Junctions whose joining path, discs included, is at most this many widths long are
        judged together and, where they are one crossing, merged (``0``: never).
    reach : float
        Junctions joined by paths up to this many widths long are judged together; where they
        are one crossing, each is a crossing, but they stay apart (``0``: never).
    max_turn, max_ratio : float
        As in :func:`~perception.dlo.crossing.straight_through`.

    Returns
    -------
    skeleton : Skeleton
        ``skeleton`` itself where nothing was merged, else with each merged group one
        junction (:func:`merge_junctions`).
    kinds : tuple of JunctionKind
        The kind of each junction of the returned skeleton, in its order.
    """
    inters = skeleton.intersections
    if not inters:
        return skeleton, ()
    widths = _Widths(skeleton, width)

    def crossing_of(ends: Sequence[PathEnd]) -> bool:
        return straight_through(ends, directions, max_turn, widths, max_ratio)

    crossing = [crossing_of(x.ends) for x in inters]
    merged: list[list[int]] = []
    dropped: set[int] = set()
    for far, join in ((reach, False), (merge, True)):
        if far <= 0:
            continue
        for group, inner in _groups(skeleton, far * width):
            outer = [e for k in group for e in inters[k].ends if e.path not in inner]
            if crossing_of(outer):
                for k in group:
                    crossing[k] = True
                if join:
                    merged.append(sorted(group))
                    dropped |= inner
    if merged:
        skeleton, kept = merge_junctions(skeleton, merged, dropped)
        crossing = [crossing[k] for k in kept]
    kinds: tuple[JunctionKind, ...] = tuple("crossing" if c else "bifurcation" for c in crossing)
    return skeleton, kinds


class _Widths(dict[PathEnd, float]):
    """:func:`arm_width` of each end, measured when first asked for."""

    def __init__(self, skeleton: Skeleton, width: float) -> None:
        super().__init__()
        self.skeleton, self.width = skeleton, width

    def __missing__(self, end: PathEnd) -> float:
        value = self[end] = arm_width(self.skeleton, end, self.width)
        return value


def _groups(skeleton: Skeleton, reach: float) -> list[tuple[set[int], set[int]]]:
    """Junctions linked by short paths: each group of two or more and its inner paths.

    A path links its two junctions when its length plus both discs' radii is at most
    ``reach`` px: about the distance between the two branch points of the thinning.
    """
    inters = skeleton.intersections
    root = list(range(len(inters)))

    def find(k: int) -> int:
        while root[k] != k:
            root[k] = root[root[k]]
            k = root[k]
        return k

    inner: list[int] = []
    for p in skeleton.paths:
        if p.closed:
            continue
        a, b = p.ends[0].intersection, p.ends[1].intersection
        if a is None or b is None or a == b:
            continue
        if len(p) + inters[a].radius + inters[b].radius <= reach:
            inner.append(p.index)
            root[find(a)] = find(b)
    if not inner:
        return []
    members: dict[int, set[int]] = {}
    for k in range(len(inters)):
        members.setdefault(find(k), set()).add(k)
    paths: dict[int, set[int]] = {}
    for index in inner:
        end = skeleton.paths[index].ends[0]
        assert end.intersection is not None
        paths.setdefault(find(end.intersection), set()).add(index)
    return [(members[r], paths[r]) for r in paths]


def merge_junctions(
    skeleton: Skeleton, groups: Sequence[Sequence[int]], inner: Collection[int]
) -> tuple[Skeleton, list[int]]:
    """Each group of junctions made one, its inner paths dropped, the others cut back to its disc.

    The merged junction is what :func:`~perception.dlo.skeleton.skeletonize_mask` makes of
    intersection pixels closer than its ``merge_dist``: its centre is the rounded mean of the
    members' intersection pixels (their centres where they have none; the member pixel
    nearest to it where the mean falls off the mask), its radius the larger of the distance
    there to the background and the distance to the farthest member pixel. The inner paths
    (those joining members) are dropped, and every other path at the group loses the pixels
    at its end that lie in the new disc (keeping at least two), so that its direction is read
    beyond the overlap.

    Parameters
    ----------
    skeleton : Skeleton
    groups : sequence of sequence of int
        Disjoint groups of junction indices, each of two or more.
    inner : collection of int
        Indices of the paths to drop: each joins two junctions of one group.

    Returns
    -------
    skeleton : Skeleton
        Junctions renumbered in the order of each one's first member, paths in order.
    kept : list of int
        For each junction of the new skeleton, the old index it came from (a group's first
        member).
    """
    inters = list(skeleton.intersections)
    owner = {k: min(g) for g in groups for k in g}
    alive_inter = [owner.get(k, k) == k for k in range(len(inters))]
    new_disc = {min(g): _disc(skeleton, [inters[k] for k in g]) for g in groups}
    records: list[list] = []
    alive: list[bool] = []
    for p in skeleton.paths:
        if p.closed:
            records.append([p.pixels, True, None, None])
            alive.append(True)
            continue
        at = [
            None if e.intersection is None else owner.get(e.intersection, e.intersection)
            for e in p.ends
        ]
        pixels = p.pixels
        if p.index not in inner:
            for side, k in enumerate(at):
                if k is not None and k in new_disc:
                    pixels = _cut(pixels, side, *new_disc[k])
        records.append([pixels, False, at[0], at[1]])
        alive.append(p.index not in inner)
    for k, (centre, radius) in new_disc.items():
        members = [inters[j].pixels for j in range(len(inters)) if owner.get(j) == k]
        pixels = np.concatenate(members)
        pixels.setflags(write=False)
        inters[k] = Intersection(k, centre, radius, pixels, ())
    kept = [k for k in range(len(inters)) if alive_inter[k]]
    return rebuild_skeleton(skeleton, records, alive, inters, alive_inter), kept


def _disc(skeleton: Skeleton, members: Sequence[Intersection]) -> tuple[tuple[int, int], float]:
    """Centre and radius of the junction merged from ``members`` (see :func:`merge_junctions`)."""
    with_pixels = [x.pixels for x in members if len(x.pixels)]
    points = (
        np.concatenate(with_pixels).astype(np.float64)
        if with_pixels
        else np.array([x.center for x in members], dtype=np.float64)
    )
    mean = points.mean(axis=0)
    centre = (int(np.rint(mean[0])), int(np.rint(mean[1])))
    if not skeleton.mask[centre]:
        nearest = points[int(np.argmin(((points - mean) ** 2).sum(axis=1)))]
        centre = (int(nearest[0]), int(nearest[1]))
    far = float(np.sqrt(((points - centre) ** 2).sum(axis=1).max()))
    radius = max(float(skeleton.distance[centre]), far)
    return centre, radius


def _cut(pixels: np.ndarray, side: int, centre: tuple[int, int], radius: float) -> np.ndarray:
    """``pixels`` without the run at end ``side`` that lies within ``radius`` of ``centre``."""
    run = pixels if side == 0 else pixels[::-1]
    inside = ((run - np.asarray(centre)) ** 2).sum(axis=1) <= radius * radius + 1e-9
    k = int(np.argmin(inside)) if not inside.all() else len(run)
    k = min(k, len(run) - 2)
    if k <= 0:
        return pixels
    return pixels[k:] if side == 0 else pixels[: len(pixels) - k]


class CrossingSettings(Protocol):
    """The options of both instance methods that :func:`judge_junctions` reads."""

    @property
    def crossing_merge(self) -> float: ...
    @property
    def crossing_reach(self) -> float: ...
    @property
    def crossing_turn(self) -> float: ...
    @property
    def crossing_ratio(self) -> float: ...


def crossing_settings(options: CrossingSettings) -> dict[str, float]:
    """``merge``, ``reach``, ``max_turn`` and ``max_ratio`` of :func:`judge_junctions` from the
    options of a method (``LoomOptions``, ``FaithfulOptions``)."""
    return {
        "merge": float(options.crossing_merge),
        "reach": float(options.crossing_reach),
        "max_turn": float(options.crossing_turn),
        "max_ratio": float(options.crossing_ratio),
    }
