"""Crossings in the skeleton: where a harness lies across itself, which cables pass straight on.

A harness is a tree, but one lying on a table crosses itself: the mask shows an X, and its
skeleton a loop. [Topo23]_ §II-C's minimum spanning tree cuts every loop once, wherever the
weights happen to put the cut; the cut ends become false leaves and the X one or two false
branch points, so the observed graph has another topology than the design. Here each junction
on a cycle of the skeleton is asked whether cables pass straight through it, as
[CVF-DLO]_ §III-A pairs the ends at an intersection:

1. **Candidates** are the branch nodes on a cycle (:meth:`PathTree.cycle_segments`), alone or
   two of them joined by a path up to ``reach`` cable widths long (thinning splits a crossing
   at angle θ into two branch points about width / tan(θ / 2) apart). A real branch point of a
   harness is on a cycle only where some crossing closes one through it; it has three ends, or
   ends that do not pair straight, and stays a node.
2. **The test** is the instance pipeline's crossing test
   (:func:`perception.dlo.crossing.straight_through`): an even number (4–8) of ends with
   a pairing in which no cable turns by more than ``max_turn`` degrees or changes its width by
   more than ``max_ratio``. Directions and widths are read on each arm just outside the
   junction (from its blob's radius to two widths beyond), where thinning no longer bends the
   skeleton towards the other cable.
3. **The pairs** are [CVF-DLO]_'s End Pairs (:func:`perception.dlo.pairing.greedy_pairs` on
   ``C_D + C_C`` of :func:`perception.dlo.pairing.cost_matrix`; the mask has no colour, so
   ``C_H`` is 0), each of which must pass the test on its own.
4. **The rewiring**: each arm is cut back to where the cable has left the other's band (half
   the other's width over the sine of the crossing angle, plus half its own, at least the
   blob's radius), and the two arms of a pair are joined by a straight run of pixels through
   the crossing. The junction is no node any more: both cables pass through it, and a length
   measured along either runs straight across, as the cable does.
5. **Order**: the straightest crossing first; after each the cycles are found again, so a
   junction that a resolved crossing took off its cycle is no candidate any more. A rewiring
   that would split the harness in two (two cables that only meet at the junction cannot both
   be the one harness) is not made.

A **T** (a leaf's tip lying on another cable) has three ends, two of them passing straight; with
the depth only, where the tip stands above the cable under it, its tip is cut back into a leaf
end and the cable runs on through (:func:`resolve_crossings`). A cycle that no junction the
depth bears out opens is opened by whichever stands highest of the X's the depth does not bear
out and the T's whose tip stands at least half as high as a T must: every cycle is something
lying across something, and an arbitrary cut of it would make two false leaves and a false
branch point.

Whatever cycle is left — a pinhole, a small ring, a junction whose ends do not pair into
straight pass-throughs — is cut open afterwards as before (:meth:`PathTree.cut_cycles`), and its
cut ends are loose ends. Each resolved crossing is reported (:class:`Crossing`) with the stretch
of every cable across it, which :class:`perception.stereo.depth.TreeDepth` uses to tell which
cable lies on top (the nearer) and to bridge the depth of the others there from both sides: the
one below is not seen at the crossing, and the disparity there is the upper cable's.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from perception.dlo.crossing import straight_through
from perception.dlo.features import EndFeature
from perception.dlo.pairing import cost_matrix, greedy_pairs
from perception.dlo.skeleton import PathEnd
from perception.stereo.pathtree import PathTree

__all__ = [
    "LEFT_T_SHARE",
    "LIFT_SHARE",
    "Confirm",
    "Crossing",
    "CrossingPass",
    "JunctionReadings",
    "meeting_point",
    "resolve_crossings",
]

#: ``confirm(centre, runs, widths) -> float | None`` of :func:`resolve_crossings`.
#: The depth's say on a junction (its centre, its arms' runs, their widths): how far its centre
#: stands above its arms, as a share of the thinnest arm's diameter; ``None`` where it cannot
#: tell. For a T the centre is a path, (K, 2): the tip's climb.
Confirm = Callable[[NDArray[np.float64], Sequence[NDArray[np.intp]], Sequence[float]], float | None]

#: A junction as the paths it joins and their ends there (:attr:`_Plan.key`).
_Key = tuple[frozenset[int], frozenset[int]]

#: A crossing's centre stands at least this share of one cable diameter nearer than its arms
#: for the depth to bear it out. One cable lying on another is lifted by the lower one's
#: diameter there (Loom's synthesizer measured 0.9–1.5 px at 250–350 px of disparity, where a
#: diameter is 1.5–2.2 px; a harness's own branch point, on a skeleton loop only because a
#: crossing elsewhere closes one, −0.5 to +0.1 px).
LIFT_SHARE = 0.2
#: A cycle still in the skeleton once every junction the depth bears out is resolved is cut
#: open, and each cut makes two false leaves and a false branch point. There a T whose tip
#: stands at least this share above its own cable (half what bears a T out) explains the cycle
#: better than a cut: the harness is a tree, so something lies across something on that cycle.
#: On Loom's synthesizer a T's tip stood 0.18–0.83 of a diameter high, a harness's own branch
#: point judged as a T 0.00–0.23 (the higher ones beside an X that, resolved, took them off
#: their cycle).
LEFT_T_SHARE = 0.1

#: The shallowest crossing angle the cut-back distance allows for (a shallower one is cut
#: back as far as this one: 4 widths at most beyond the blob).
_MIN_SIN = math.sin(math.radians(7.0))
#: Pixels a cable's width read on one side of a crossing may exceed the width ratio by: the
#: widths are twice a median distance to the background, whose edges are quantised (a thin
#: cable four pixels wide read as 4.0 on one side and 6.4 on the other is one cable).
WIDTH_SLACK_PX = 1.0
#: An end of the pairing cost's colour: the mask has none, so every end is alike.
_NO_COLOUR = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class CrossingPass:
    """One cable's way across a crossing.

    Attributes
    ----------
    pixels : (N, 2) ndarray of intp
        The straight run joining its two arms, ``(row, col)`` from one arm's cut pixel to the
        other's: the stretch where a cable above hides this one.
    sides : ((K, 2) ndarray of intp, (M, 2) ndarray of intp)
        Up to a cable width of each arm just beyond its cut, ordered away from the crossing:
        where this cable is seen on either side.
    """

    pixels: NDArray[np.intp]
    sides: tuple[NDArray[np.intp], NDArray[np.intp]]


@dataclass(frozen=True, slots=True)
class Crossing:
    """A junction of the skeleton resolved into cables that pass through it.

    Attributes
    ----------
    centre : (int, int)
        Where the cables' lines meet, ``(row, col)``.
    passes : tuple of CrossingPass
        The cables through it (two for an X).
    turn_deg : float
        The sharpest turn any of them makes through it (0 = all straight on).
    tips : tuple of (K, 2) ndarray of intp
        Cables that end on top of the others here (a T: a leaf's tip lying on a cable), each
        as up to two cable widths of its path from where it was cut (its climb down from the
        cable), ordered away from the crossing; every pass lies below them.
    """

    centre: tuple[int, int]
    passes: tuple[CrossingPass, ...]
    turn_deg: float
    tips: tuple[NDArray[np.intp], ...] = ()


@dataclass(frozen=True, slots=True)
class JunctionReadings:
    """Junctions on the skeleton's cycles to read otherwise than the image ranks them.

    Where the depth bears out two junctions of one cycle, or none, the image cannot tell which
    is the crossing; the design can (a wrong reading leaves a graph that does not embed in
    it: :func:`perception.stereo.match.match_sample`). Junctions are named by their centres
    ``(row, col)``, :attr:`Crossing.centre`, which a rerun on the same mask finds again.

    Attributes
    ----------
    avoid : frozenset of (int, int)
        Never resolved: the harness's own branch points.
    first : frozenset of (int, int)
        Tried before every other junction, whatever the depth says of them (a T as well):
        crossings, wherever the mask's test passes.
    """

    avoid: frozenset[tuple[int, int]] = frozenset()
    first: frozenset[tuple[int, int]] = frozenset()


def resolve_crossings(
    work: PathTree,
    dist: NDArray[np.float32],
    width: float,
    *,
    reach: float,
    max_turn: float,
    max_ratio: float,
    confirm: Confirm | None = None,
    readings: JunctionReadings | None = None,
) -> tuple[PathTree, list[Crossing], tuple[tuple[int, int], ...]]:
    """Rewire every junction on a cycle whose ends pass straight through (module notes).

    Parameters
    ----------
    work : PathTree
        The skeleton's paths with their cycles (not modified).
    dist : (H, W) ndarray of float32
        Distance to the background (the mask's distance transform), px.
    width : float
        The cable width, px.
    reach : float
        Two branch nodes joined by a path up to this many widths long are judged as one
        junction.
    max_turn, max_ratio : float
        As in :func:`perception.dlo.crossing.straight_through`.
    confirm : callable, optional
        ``confirm(centre, runs, widths)``: what else is known (the depth: one cable lies on
        the other) of the crossing, given its centre ``(row, col)``, the pixel runs of its
        arms just outside it and their widths (px): the centre's lift above the arms as a
        share of a diameter, which bears the crossing out from :data:`LIFT_SHARE` on;
        ``None`` where it cannot tell. The junctions it bears out, or cannot judge, are
        resolved first (straightest first among them), then the others: a harness's own
        branch point on a cycle that a crossing closes passes the mask's test as well as the
        crossing does, and once the crossing is resolved it is on no cycle any more. The
        depth does not veto an X: a thin cable under a thick one lifts it by less than the
        depth's noise. It does decide a T (an odd number of ends, one of which stops on top
        of the cables passing through): only one it bears out is resolved, since by the mask
        alone a T is a branch point whose trunk runs straight on. For the cycles left after
        those, the X's it does not bear out and the T's whose tip stands
        :data:`LEFT_T_SHARE` high, the higher first. ``None`` (the default, a mask alone):
        the straightest first, and no T.
    readings : JunctionReadings, optional
        Junctions to leave as nodes, or to try first (the design's say, on a rerun).

    Returns
    -------
    work : PathTree
        A copy with the crossings rewired (cycles that are no crossing still in it), or
        ``work`` itself where there is none.
    crossings : list of Crossing
        In the order they were resolved.
    junctions : tuple of (int, int)
        The centre of every junction that passed the mask's test on a cycle, resolved or
        not, in the order first met: what a rerun's ``readings`` can name.
    """
    crossings: list[Crossing] = []
    refused: set[_Key] = set()
    seen: dict[tuple[int, int], None] = {}  # an ordered set
    first = readings.first if readings is not None else frozenset()
    aside = first | readings.avoid if readings is not None else frozenset()  # not in the ranking
    while True:
        on_cycle = work.cycle_segments()
        if not on_cycle:
            break
        tips = confirm is not None
        plans = [
            plan
            for group, inner in _candidates(work, on_cycle, reach * width)
            if (plan := _plan(work, group, inner, dist, width, max_turn, max_ratio, tips))
            is not None
            and plan.key not in refused
        ]
        seen.update((p.crossing.centre, None) for p in plans)
        forced = [p for p in plans if p.crossing.centre in first]
        plans = [p for p in plans if p.crossing.centre not in aside]
        if confirm is None:
            plans.sort(key=lambda p: p.turn)
        else:
            lift = {p.key: _lift(p, confirm) for p in plans}
            plans = _in_order(plans, lift)
        for plan in forced + plans:
            rewired = _apply(work, plan)
            if rewired is not None:
                work = rewired
                crossings.append(plan.crossing)
                break
            refused.add(plan.key)
        else:
            break
    return work, crossings, tuple(seen)


def _in_order(plans: list[_Plan], lift: dict[_Key, float | None]) -> list[_Plan]:
    """The plans worth trying, in the order they are tried.

    First the junctions the depth bears out, or cannot judge, straightest first and every X
    before any T: a branch point of the harness on the cycle an X closes is no T once the X
    is resolved (its arms near a cable lifted over another). A T only where the depth bears
    it out: by the mask alone it is a branch point whose trunk runs straight on. Then, for
    the cycles left, the X's the depth does not bear out (a thin cable under a thick one
    lifts it by less than the depth's noise) and the T's whose tip stands
    :data:`LEFT_T_SHARE` high, the higher first: a harness's own node on the cycle a T closes
    passes the mask's test as an X, and stands no higher than the table.
    """

    def group(p: _Plan) -> int | None:  # 0 first, 1 for the cycles left, None never
        v = lift[p.key]
        if v is None:
            return None if p.tips else 0
        if v >= LIFT_SHARE:
            return 0
        return 1 if not p.tips or v >= LEFT_T_SHARE else None

    groups = {p.key: group(p) for p in plans}
    first = sorted((p for p in plans if groups[p.key] == 0), key=lambda p: (bool(p.tips), p.turn))
    left = sorted(
        (p for p in plans if groups[p.key] == 1), key=lambda p: (-(lift[p.key] or 0.0), p.turn)
    )
    return first + left


# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Plan:
    """How one junction is rewired: its ends paired, each cut ``cut[i]`` pixels from the
    junction; ``turn`` is the worst ``C_D`` of the pairs (smaller is straighter)."""

    group: tuple[int, ...]
    inner: frozenset[int]
    ends: tuple[tuple[int, int], ...]
    pairs: tuple[tuple[int, int], ...]
    cut: tuple[int, ...]
    turn: float
    crossing: Crossing
    runs: tuple[NDArray[np.intp], ...]  # each arm's pixels just outside the junction
    widths: tuple[float, ...]  # and its width (px)
    tips: tuple[int, ...] = ()  # the ends (indices into ``ends``) that stop on top here
    #: a tip's own cable past its climb (3–6 widths beyond the cut): its height on the table
    beyond: NDArray[np.intp] | None = None

    @property
    def key(self) -> _Key:
        return frozenset(self.group), frozenset(k for k, _ in self.ends)


def _incident(work: PathTree) -> dict[int, list[tuple[int, int]]]:
    """Node → its segment ends ``(key, side)`` (a self-loop gives two)."""
    out: dict[int, list[tuple[int, int]]] = {n: [] for n in work.nodes}
    for key, (a, b, _) in work.segs.items():
        out[a].append((key, 0))
        out[b].append((key, 1))
    return out


def _candidates(
    work: PathTree, on_cycle: set[int], reach_px: float
) -> list[tuple[tuple[int, ...], frozenset[int]]]:
    """Junctions to judge: each branch node on a cycle, and each pair of branch nodes (one on
    a cycle) joined by a path up to ``reach_px`` long; with the short paths inside each
    (joining its members, or a small ring on one), which are no ends of it."""
    incident = _incident(work)
    branch = {n for n, ends in incident.items() if len(ends) >= 3}
    cyclic = {n for n in branch if any(k in on_cycle for k, _ in incident[n])}
    short = {k: len(p) <= reach_px for k, (_, _, p) in work.segs.items()}

    def inner_of(members: set[int]) -> frozenset[int]:
        return frozenset(
            k for k, (a, b, _) in work.segs.items() if a in members and b in members and short[k]
        )

    out: list[tuple[tuple[int, ...], frozenset[int]]] = [
        ((n,), inner_of({n})) for n in sorted(cyclic)
    ]
    pairs = sorted(
        {
            (min(a, b), max(a, b))
            for k, (a, b, _) in work.segs.items()
            if a != b and short[k] and a in branch and b in branch and (a in cyclic or b in cyclic)
        }
    )
    out.extend(((a, b), inner_of({a, b})) for a, b in pairs)
    return out


@dataclass(frozen=True)
class _Arm:
    """One end of a junction: its path outwards, and the run just outside the junction."""

    out: NDArray[np.intp]
    far: NDArray[np.intp]
    direction: NDArray[np.float64]
    width: float


def _plan(
    work: PathTree,
    group: tuple[int, ...],
    inner: frozenset[int],
    dist: NDArray[np.float32],
    width: float,
    max_turn: float,
    max_ratio: float,
    tips: bool = False,
) -> _Plan | None:
    """The rewiring of one junction, or ``None`` where its ends do not pass straight.

    With ``tips``, a junction of three ends is planned too: two pass straight through, and
    the third stops there (a T; only the depth can tell it from a branch point, see
    :func:`resolve_crossings`). A group of more ends is never a T: an X beside a branch point
    leaves out one of its own arms as well as the branch.
    """
    members = set(group)
    ends = tuple(
        (k, side)
        for k, (a, b, _) in sorted(work.segs.items())
        if k not in inner
        for side, node in ((0, a), (1, b))
        if node in members
    )
    odd = len(ends) % 2 == 1
    if len(ends) > 8 or (odd and (not tips or len(ends) != 3)) or (not odd and len(ends) < 4):
        return None
    core = [np.asarray([work.nodes[m] for m in group], dtype=np.float64)]
    core += [work.segs[k][2].astype(np.float64) for k in inner]
    points = np.concatenate(core)
    centre0 = points.mean(axis=0)
    spread = float(np.linalg.norm(points - centre0, axis=1).max())
    blob = max(float(dist[work.nodes[m]]) for m in group)
    r0 = max(width, blob, spread + 0.5 * width)
    arms = []
    for k, side in ends:
        p = work.segs[k][2]
        arm = _arm(p if side == 0 else p[::-1], centre0, r0, width, dist)
        if arm is None:
            return None
        arms.append(arm)
    keys = [PathEnd(i, 0, (int(a.far[0][0]), int(a.far[0][1])), 0) for i, a in enumerate(arms)]
    directions = {
        e: (float(a.direction[0]), float(a.direction[1])) for e, a in zip(keys, arms, strict=True)
    }
    widths = {e: a.width for e, a in zip(keys, arms, strict=True)}

    def straight(chosen: list[PathEnd]) -> bool:
        return straight_through(
            chosen, directions, max_turn, widths, max_ratio, slack_px=WIDTH_SLACK_PX
        )

    options = [
        found
        for tip in (range(len(ends)) if odd else (None,))
        if (found := _pairing(keys, arms, directions, tip, straight)) is not None
    ]
    if not options:
        return None
    pairs, _, tip = min(options, key=lambda found: found[1])  # the straightest
    if any(ends[i][0] == ends[j][0] for i, j in pairs):
        return None  # both ends of one path: a ring, not a cable through
    centre = meeting_point([np.concatenate([arms[i].far, arms[j].far]) for i, j in pairs])
    if centre is None or np.linalg.norm(centre - centre0) > r0:
        centre = centre0
    axes = [_axis(arms[i].direction, -arms[j].direction) for i, j in pairs]
    cut = [0] * len(ends)
    passes = []
    for n, (i, j) in enumerate(pairs):
        band = 0.0
        for m, (x, y) in enumerate(pairs):
            if m != n:
                sin = max(abs(_cross(axes[n], axes[m])), _MIN_SIN)
                other = 0.5 * (arms[x].width + arms[y].width)
                band = max(band, 0.5 * other / sin)
        r_cut = max(r0, min(band, r0 + 4 * width) + 0.25 * (arms[i].width + arms[j].width))
        for e in (i, j):
            d = np.linalg.norm(arms[e].out - centre, axis=1)
            beyond = np.flatnonzero(d >= r_cut)
            if beyond.size == 0:
                return None
            cut[e] = int(beyond[0])
        line = _line(arms[i].out[cut[i]], arms[j].out[cut[j]])
        sides = tuple(arms[e].out[cut[e] + 1 : cut[e] + 1 + max(2, round(width))] for e in (i, j))
        passes.append(CrossingPass(line, (sides[0], sides[1])))
    tip_runs = []
    further: NDArray[np.intp] | None = None  # the tip's own cable past its climb
    if tip is not None:  # cut back to where it has left the band of every cable below
        band = max(
            0.5
            * 0.5
            * (arms[x].width + arms[y].width)
            / max(abs(_cross(arms[tip].direction, axes[m])), _MIN_SIN)
            for m, (x, y) in enumerate(pairs)
        )
        r_cut = max(r0, min(band, r0 + 4 * width) + 0.5 * arms[tip].width)
        d = np.linalg.norm(arms[tip].out - centre, axis=1)
        beyond = np.flatnonzero(d >= r_cut)
        if beyond.size == 0:
            return None
        cut[tip] = int(beyond[0])
        tip_runs.append(arms[tip].out[cut[tip] : cut[tip] + max(2, round(2 * width))])
        further = arms[tip].out[cut[tip] + round(3 * width) : cut[tip] + round(6 * width)]
    for k in {k for k, _ in ends}:  # a path with both ends here: the cuts may not meet
        both = [cut[e] for e, (key, _) in enumerate(ends) if key == k]
        if sum(both) > len(work.segs[k][2]) - 2 - (len(both) - 1):
            return None
    if any(cut[e] > len(arms[e].out) - 2 for e in range(len(ends))):
        return None
    turn = max(1.0 + float(np.dot(arms[i].direction, arms[j].direction)) for i, j in pairs) / 2
    crossing = Crossing(
        (round(float(centre[0])), round(float(centre[1]))),
        tuple(passes),
        round(math.degrees(math.acos(1.0 - 2.0 * min(max(turn, 0.0), 1.0))), 1),
        tuple(tip_runs),
    )
    return _Plan(
        group,
        inner,
        ends,
        pairs,
        tuple(cut),
        turn,
        crossing,
        tuple(a.far for a in arms),
        tuple(a.width for a in arms),
        () if tip is None else (tip,),
        further,
    )


def _lift(plan: _Plan, confirm: Confirm) -> float | None:
    """The depth's say on ``plan``: for an X, its centre's lift above its arms; for a T, the
    lift of the tip's climb from where it leaves the band of the cable under it
    (``Crossing.tips``) above the same cable further on (``_Plan.beyond``); each as a share of
    the diameter of the cable under it.

    Why the tip's own cable and not the cable under it: a cable lying onto another climbs
    over a few centimetres, so its climb is nearer than its own run on the table, while a
    branch of the harness lies on the table from its node on; the cable under it may be
    thicker or thinner than the tip's, which would shift the comparison by the difference of
    their diameters. The climb is read along its length (the disparity often drops out where
    the tip's silhouette meets the cable)."""
    if not plan.tips:
        return confirm(np.asarray(plan.crossing.centre, dtype=np.float64), plan.runs, plan.widths)
    (tip,) = plan.tips
    (run,) = plan.crossing.tips
    if plan.beyond is None or len(plan.beyond) < 3:
        return None  # too short a cable to tell its climb from its run
    under = [e for e in range(len(plan.runs)) if e != tip]
    return confirm(run.astype(np.float64), [plan.beyond], [plan.widths[e] for e in under])


def _pairing(
    keys: list[PathEnd],
    arms: list[_Arm],
    directions: dict[PathEnd, tuple[float, float]],
    tip: int | None,
    straight: Callable[[list[PathEnd]], bool],
) -> tuple[tuple[tuple[int, int], ...], float, int | None] | None:
    """The End Pairs of the ends but ``tip`` if each passes straight: (pairs, worst turn, tip)."""
    rest = [i for i in range(len(keys)) if i != tip]
    if not straight([keys[i] for i in rest]):
        return None
    features = [
        EndFeature(keys[i], keys[i].pixel, directions[keys[i]], _NO_COLOUR, _NO_COLOUR)
        for i in rest
    ]
    terms = cost_matrix(features)
    chosen, alone = greedy_pairs(terms[1] + terms[2])
    pairs = tuple((rest[i], rest[j]) for i, j, _ in chosen)
    if alone or not all(straight([keys[i], keys[j]]) for i, j in pairs):
        return None
    turn = max(1.0 + float(np.dot(arms[i].direction, arms[j].direction)) for i, j in pairs) / 2
    return pairs, turn, tip


def _arm(
    out: NDArray[np.intp],
    centre: NDArray[np.float64],
    r0: float,
    width: float,
    dist: NDArray[np.float32],
) -> _Arm | None:
    """The path ``out`` (ordered away from the junction) read just outside it: the first run
    from ``r0`` to ``r0 + 2·width`` from ``centre``, its direction (the fitted line's, pointing
    outwards) and its width (twice the median distance to the background)."""
    d = np.linalg.norm(out - centre, axis=1)
    beyond = np.flatnonzero(d >= r0)
    if beyond.size == 0:
        return None
    i0 = int(beyond[0])
    past = np.flatnonzero(d[i0:] > r0 + 2.0 * width)
    far = out[i0 : i0 + (int(past[0]) if past.size else len(out) - i0)]
    if len(far) < 3:
        return None
    pts = far.astype(np.float64)
    mean = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mean)
    u = vt[0]
    if float(np.dot(u, mean - centre)) < 0:
        u = -u
    half = np.sort(dist[far[:, 0], far[:, 1]])
    return _Arm(out, far, u, float(2.0 * half[len(half) // 2]))


def _axis(u: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The unit mean of two unit directions (a pass's line through the crossing)."""
    m = u + v
    n = float(np.linalg.norm(m))
    return m / n if n > 0 else u


def _cross(u: NDArray[np.float64], v: NDArray[np.float64]) -> float:
    """The 2-D cross product: the sine of the angle from ``u`` to ``v`` (unit vectors)."""
    return float(u[0] * v[1] - u[1] * v[0])


def meeting_point(runs: Sequence[NDArray[np.generic]]) -> NDArray[np.float64] | None:
    """Least-squares meeting point of the lines fitted to ``runs`` of pixels; ``None`` where
    there are none or they are (nearly) parallel.

    Where cables' centrelines meet: thinning puts a junction's node somewhere in the blob, a
    crossing's or a branch point's alike (:mod:`perception.stereo.graph` moves branch points
    to it, the crossings here centre their passes on it).
    """
    if not runs:
        return None
    a = np.zeros((2, 2))
    b = np.zeros(2)
    for run in runs:
        pts = run.astype(np.float64)
        mean = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - mean)
        proj = np.eye(2) - np.outer(vt[0], vt[0])
        a += proj
        b += proj @ mean
    if np.linalg.cond(a) > 1e3:
        return None
    return np.asarray(np.linalg.solve(a, b), dtype=np.float64)


def _line(p: NDArray[np.intp], q: NDArray[np.intp]) -> NDArray[np.intp]:
    """The 8-connected pixels of the straight line from ``p`` to ``q``, both included."""
    steps = int(max(abs(int(q[0]) - int(p[0])), abs(int(q[1]) - int(p[1]))))
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    line = np.rint(p[None, :] * (1.0 - t) + q[None, :] * t).astype(np.intp)
    line.setflags(write=False)
    return line


def _apply(work: PathTree, plan: _Plan) -> PathTree | None:
    """``work`` with the junction of ``plan`` rewired; ``None`` where that would split the
    harness into pieces."""
    new = work.copy()
    before = work.components()
    stub = [new.trim_end(k, side, plan.cut[e]) for e, (k, side) in enumerate(plan.ends)]
    for k in plan.inner:
        new.remove_segment(k)
    for m in plan.group:
        new.remove_node(m)
    for (i, j), through in zip(plan.pairs, plan.crossing.passes, strict=True):
        new.add_segment(stub[i], stub[j], through.pixels)
    for node in stub:
        if node in new.nodes:
            new.join_at(node)
    if new.components() != before:
        return None
    return new
