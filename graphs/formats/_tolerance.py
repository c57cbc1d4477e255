"""Manufacturing tolerances of segment lengths, as KBL and VEC state them.

Both formats give a tolerance as two limits, lower and upper, that are *deviations* from the
nominal value (VEC 2.1 ``Tolerance``: "modifiers to the actual value", e.g. 100 mm with
``LowerBoundary`` −5 and ``UpperBoundary`` +5; KBL ``Tolerance`` has the same two parts). Loom
keeps one number per segment, ``length_tolerance`` (metres, absolute, symmetric): the larger of
the two limits' magnitudes, so the built length is taken to lie within ``length ±
length_tolerance``. That widens an asymmetric tolerance (−0 / +10 mm becomes ± 10 mm), which is
what a test of "could this difference be manufacturing?" needs: it must not call a harness
wrong for a deviation the drawing allows.

A design may also state *default* tolerances by length range (KBL 2.4+
``Default_dimension_specification``, VEC ``DefaultDimensionSpecification``: "applied if no
explicit tolerance value has been defined", e.g. ± 10 mm for 500–1500 mm). A segment without
an explicit tolerance takes the first default whose range holds its length.

A tolerance at least as large as the segment's length cannot be a deviation (the limits were
probably written as absolute lengths): it is ignored with a warning.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["DefaultTolerance", "apply_tolerances", "symmetric"]


@dataclass(frozen=True, slots=True)
class DefaultTolerance:
    """A default tolerance for lengths within ``[low_m, high_m]`` (metres)."""

    low_m: float
    high_m: float
    tolerance_m: float


def symmetric(lower: float | None, upper: float | None) -> float | None:
    """The symmetric tolerance of two deviation limits: the larger magnitude.

    Parameters
    ----------
    lower, upper : float or None
        The limits (either may be missing), metres.

    Returns
    -------
    float or None
        ``max(|lower|, |upper|)`` of those given; ``None`` when neither is.

    Examples
    --------
    >>> symmetric(-0.002, 0.003)
    0.003
    >>> symmetric(None, None) is None
    True
    """
    given = [abs(x) for x in (lower, upper) if x is not None]
    return max(given) if given else None


def apply_tolerances(
    segments: Sequence[dict[str, Any]],
    explicit: Mapping[str, float],
    defaults: Sequence[DefaultTolerance],
    *,
    fmt: str,
    warnings: list[str],
) -> None:
    """Set ``length_tolerance`` (metres) on the segment documents that have one.

    Parameters
    ----------
    segments : sequence of dict
        The Loom JSON segments being built (``id``, ``length`` in metres or ``None``); changed
        in place.
    explicit : mapping of str to float
        Segment id → its own tolerance (metres).
    defaults : sequence of DefaultTolerance
        Ranged defaults, in file order, for segments without an explicit tolerance.
    fmt : str
        ``"KBL"`` or ``"VEC"``, for the warnings.
    warnings : list of str
        Appended to.
    """
    for seg in segments:
        length = seg.get("length")
        tolerance = explicit.get(seg["id"])
        if tolerance is None and length is not None:
            tolerance = next(
                (d.tolerance_m for d in defaults if d.low_m <= length <= d.high_m), None
            )
        if tolerance is None:
            continue
        if length is not None and tolerance >= length:
            warnings.append(
                f"{fmt} segment {seg['id']!r}: length tolerance ± {1e3 * tolerance:g} mm is not "
                f"less than its length ({1e3 * length:g} mm), so it cannot be a deviation; ignored"
            )
            continue
        seg["length_tolerance"] = tolerance
