"""The options of :func:`~perception.instances.segment_instances`, one frozen dataclass per method.

Each method takes exactly the knobs its steps read, with the defaults the benchmarks were
measured with (``docs/BENCHMARKS.md``): :class:`FaithfulOptions` for ``method="faithful"``
(the pipeline of [CVF-DLO]_ §III-A, §III-C as published, lengths in pixels) and
:class:`LoomOptions` for ``method="loom"`` (lengths in cable widths,
:func:`~perception.instances.prepare.cable_width`, so that one set of values serves every
data set). A value is checked when the options are made, so a typo fails at the call site and
not deep inside a step.

References
----------
.. [CVF-DLO] C. Yu, J. Wang, P. Feng, D. Yu and J. Zhang, "CVF-DLO: Cross-Visual-Field
   Branched Deformable Linear Objects Route Estimation", preprint (our copy:
   ``shared/seeds/000_960795ffa2cb823f.txt``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

from graphs.routes import DEFAULT_LIMIT, DEFAULT_MAX_STEPS, Rule, Unpaired
from perception.dlo.crossing import CROSSING_RATIO, CROSSING_REACH, CROSSING_TURN
from perception.dlo.features import Reducer
from perception.dlo.pairing import Leftover

__all__ = [
    "CROSSING_MERGE",
    "CROSSING_RATIO",
    "CROSSING_REACH",
    "CROSSING_TURN",
    "LOOM_OPTIONS",
    "FaithfulOptions",
    "LoomOptions",
    "Method",
    "RouteCost",
]

#: Unbranched images: intersections closer than this many cable widths are one crossing.
#: Thinning turns a shallow crossing into two bifurcations joined by a short path, about
#: width / tan(angle / 2) apart; with no branch points in such an image, two nearby
#: intersections can only be one crossing, and pairing its four ends together resolves it
#: ([CVF-DLO]_'s fixed KS = max(W, H) // 200 only joins ones a few pixels apart).
CROSSING_MERGE: Final[float] = 2.5


#: ``method=`` of :func:`~perception.instances.segment_instances`.
Method = Literal["faithful", "loom"]
#: How ``method="loom"`` prices an unbranched image's routes for the selection.
RouteCost = Literal["cr", "pairs"]

_LEFTOVERS: Final = ("unpaired", "attach")
_REDUCERS: Final = ("median", "mean")
_UNPAIRED: Final = ("dead", "free", "error")
_RULES: Final = ("per_endpoint", "exclusive")
_ROUTE_COSTS: Final = ("cr", "pairs")


@dataclass(frozen=True, slots=True)
class FaithfulOptions:
    """Options of ``method="faithful"``: [CVF-DLO]_ §III-A, §III-C as published.

    Raises
    ------
    ValueError
        A choice outside its set or a negative length, naming the field.
    """

    #: Run :func:`~perception.image.masks.clean_mask` (its defaults) on the mask first.
    clean: bool = True
    #: ``KS`` of :func:`~perception.dlo.skeleton.skeletonize_mask`, px; ``None``: the paper's
    #: ``max(W, H) // 200``, or ``crossing_merge`` × the cable width in unbranched images.
    merge_dist: int | None = None
    #: Unbranched images only: intersections closer than this many cable widths are one
    #: crossing (:data:`CROSSING_MERGE`); ``0`` keeps the paper's ``KS``.
    crossing_merge: float = CROSSING_MERGE
    #: ``branched="auto"``: the sharpest turn (degrees) through a junction judged a crossing
    #: (:data:`CROSSING_TURN`).
    crossing_turn: float = CROSSING_TURN
    #: ``branched="auto"``: junctions this many widths apart are judged as one
    #: (:data:`CROSSING_REACH`).
    crossing_reach: float = CROSSING_REACH
    #: ``branched="auto"``: the most a cable's width may change through a crossing
    #: (:data:`CROSSING_RATIO`).
    crossing_ratio: float = CROSSING_RATIO
    #: Spurs shorter than this many pixels are dropped
    #: (:func:`~perception.dlo.skeleton.skeletonize_mask`); ``0`` keeps every path.
    min_spur_length: int = 0
    #: Path pixels from the end that give its colour
    #: (:func:`~perception.dlo.features.end_features`); ``None``: the direction window's.
    color_samples: int | None = None
    #: How an end's colour samples are summarised (:func:`~perception.dlo.features.end_features`).
    reducer: Reducer = "median"
    #: What happens to an end left over (:func:`~perception.dlo.pairing.pair_ends`); ``None``:
    #: ``"attach"`` when branched (a route can go from a bifurcation's trunk into either
    #: branch), else ``"unpaired"``.
    leftover: Leftover | None = None
    #: How the route search treats an end in no pair (:func:`~graphs.routes.iter_routes`).
    unpaired: Unpaired = "dead"
    #: Most routes the search may find before falling back to the greedy subset.
    limit: int = DEFAULT_LIMIT
    #: Most search steps before falling back to the greedy subset.
    max_steps: int = DEFAULT_MAX_STEPS
    #: Eq. 11 selection rule of unbranched images (:func:`~graphs.routes.select_routes`).
    rule: Rule = "per_endpoint"
    #: A path on no route (e.g. a cable that ends at a crossing, whose end the search treats
    #: as dead) becomes a route of its own.
    orphans: bool = True

    def __post_init__(self) -> None:
        _check_choice(self, "reducer", _REDUCERS)
        _check_choice(self, "unpaired", _UNPAIRED)
        _check_choice(self, "rule", _RULES)
        if self.leftover is not None:
            _check_choice(self, "leftover", _LEFTOVERS)
        _check_not_negative(
            self, "crossing_merge", "crossing_turn", "crossing_reach", "min_spur_length"
        )
        _check_ratio(self, "crossing_ratio")
        if self.merge_dist is not None:
            _check_not_negative(self, "merge_dist")


@dataclass(frozen=True, slots=True)
class LoomOptions:
    """Options of ``method="loom"``: lengths in cable widths, shared by every data set.

    See :mod:`perception.instances.cleanup`, :mod:`perception.instances.end_matching`,
    :mod:`perception.instances.route_masks` and :mod:`perception.instances.fork_lanes` for
    the steps they tune.

    Raises
    ------
    ValueError
        A choice outside its set or a negative length, naming the field.
    """

    #: Run :func:`~perception.image.masks.clean_mask` (its defaults) on the mask first.
    clean: bool = True
    #: Junctions closer than this many widths are one crossing (:data:`CROSSING_MERGE`):
    #: every such pair with ``branched=False``, those judged a crossing with ``"auto"``.
    crossing_merge: float = CROSSING_MERGE
    #: ``branched="auto"``: the sharpest turn (degrees) a cable may make through a junction
    #: judged a crossing (:data:`CROSSING_TURN`).
    crossing_turn: float = CROSSING_TURN
    #: ``branched="auto"``: junctions this many widths apart are judged as one
    #: (:data:`CROSSING_REACH`).
    crossing_reach: float = CROSSING_REACH
    #: ``branched="auto"``: the most a cable's width may change through a crossing
    #: (:data:`CROSSING_RATIO`).
    crossing_ratio: float = CROSSING_RATIO
    #: Spurs shorter than this many widths are dropped.
    spur_length: float = 1.0
    #: Branched: the per-endpoint choice by C_R (Eq. 11), plus the routes between the same
    #: two ends, instead of every candidate.
    select_branched: bool = False
    #: Branched: drop the swaps between cables running together (0: keep all).
    swap_ratio: float = 0.6
    #: An end this much wider than the narrowest end is a bundle, not one cable.
    single_width: float = 1.5
    #: Branched: near a fork each route keeps its own side of the trunk.
    fork_lanes: bool = True
    #: Free ends facing each other this many widths apart are joined (0: never).
    max_gap: float = 8.0
    #: Unbranched: a crossing goes to the cable on top where the colours differ by more than
    #: this (CIE Lab, OpenCV's 8-bit scale); ``None``: split by nearness only.
    top_contrast: float | None = 20.0
    #: A free end this many widths from a junction's disc, facing it, joins it.
    junction_gap: float = 2.0
    #: Degrees: how far each path may turn from the chord across a gap.
    gap_turn: float = 30.0
    #: A route shorter than this many widths that does not reach the image border is a speck
    #: of the mask, not a cable (a cable is long for its width): dropped (0: keep every route).
    min_route_length: float = 3.0
    #: Arc length, in widths, of the end-direction window (at least ``window`` px).
    direction_length: float = 1.5
    #: Degrees: the sharpest turn an End Pair may make.
    max_turn: float = 90.0
    #: Cost of leaving an end out of every pair.
    unmatched_cost: float = 0.6
    #: Weight of C_H (Eq. 4) in a pair's cost.
    hue_weight: float = 1.0
    #: ``"attach"``: an end left over also pairs with its best partner; ``"unpaired"``: not.
    leftover: Leftover = "attach"
    #: Most routes the search may find before falling back to the greedy subset.
    limit: int = DEFAULT_LIMIT
    #: Most search steps before falling back to the greedy subset.
    max_steps: int = DEFAULT_MAX_STEPS
    #: Eq. 11 selection rule (unbranched images, :func:`~graphs.routes.select_routes`).
    rule: Rule = "per_endpoint"
    #: Unbranched: ``"cr"`` (Eq. 11) or ``"pairs"`` (the sum of the End Pairs' costs).
    route_cost: RouteCost = "cr"

    def __post_init__(self) -> None:
        _check_ratio(self, "crossing_ratio")
        _check_choice(self, "leftover", _LEFTOVERS)
        _check_choice(self, "rule", _RULES)
        _check_choice(self, "route_cost", _ROUTE_COSTS)
        _check_not_negative(
            self,
            "crossing_merge",
            "crossing_turn",
            "crossing_reach",
            "spur_length",
            "swap_ratio",
            "single_width",
            "max_gap",
            "junction_gap",
            "gap_turn",
            "min_route_length",
            "direction_length",
            "max_turn",
            "unmatched_cost",
            "hue_weight",
        )


def _check_choice(options: object, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(options, name)
    if value not in choices:
        raise ValueError(f"{type(options).__name__}.{name} must be one of {choices}, got {value!r}")


def _check_ratio(options: object, name: str) -> None:
    value = getattr(options, name)
    if not value >= 1:
        raise ValueError(f"{type(options).__name__}.{name} must be ≥ 1, got {value!r}")


def _check_not_negative(options: object, *names: str) -> None:
    for name in names:
        value = getattr(options, name)
        if value < 0:
            raise ValueError(f"{type(options).__name__}.{name} must be ≥ 0, got {value!r}")


#: The defaults of ``method="loom"``, the method :func:`~perception.instances.segment_instances`
#: runs unless told otherwise.
LOOM_OPTIONS: Final = LoomOptions()
