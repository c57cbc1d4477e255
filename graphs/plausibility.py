"""Lengths that are implausible for a design's units: the warning a mislabelled design needs.

A design typed in millimetres but labelled ``"units": "m"`` is a valid document: every length is
finite and positive, so nothing refuses it, and its uniqueness is quietly wrong (a 2 km harness
whose lengths all differ by metres is "unique" at any tolerance). No real harness is built like
that, so three signs are reported, each as its own warning:

* a segment longer than :data:`MAX_SEGMENT_M` (50 m);
* a harness whose known lengths total more than :data:`MAX_TOTAL_M` (500 m);
* a design in metres whose every known length is a whole number of at least
  :data:`MIN_WHOLE_M` (10): millimetres without the decimal point.

The checks read the design as written (its ``units``), before the import converts it to metres;
a warning never refuses a design. Every message starts with :data:`PREFIX`, so the warnings
stored with a design can be told apart again (:func:`is_plausibility_warning`): the uniqueness
report carries them, for the CLI, the service and its child processes alike.

Examples
--------
>>> from schemas.topology import HarnessTopology
>>> spec = HarnessTopology.model_validate({
...     "name": "typed-in-mm", "units": "m",
...     "nodes": [{"id": "a"}, {"id": "b"}, {"id": "c"}],
...     "segments": [{"id": "s0", "from": "a", "to": "b", "length": 350},
...                  {"id": "s1", "from": "b", "to": "c", "length": 20}]})
>>> first, whole = plausibility_warnings(spec)
>>> print(first)
implausible length: segment 's0' is longer than 50 m (350 m); typed in millimetres? (units: m)
>>> whole.startswith("implausible length: every length is a whole number of at least 10")
True
"""

from __future__ import annotations

import math
from typing import Final

from schemas.topology import LENGTH_UNITS, HarnessTopology

__all__ = [
    "MAX_SEGMENT_M",
    "MAX_TOTAL_M",
    "MIN_WHOLE_M",
    "PREFIX",
    "is_plausibility_warning",
    "plausibility_warnings",
]

#: Longest plausible segment, in metres.
MAX_SEGMENT_M: Final = 50.0
#: Longest plausible harness (the sum of its known segment lengths), in metres.
MAX_TOTAL_M: Final = 500.0
#: A design in metres whose every length is a whole number at least this large looks typed in mm.
MIN_WHOLE_M: Final = 10
#: How every plausibility warning begins.
PREFIX: Final = "implausible length: "

_SHOWN = 5
_HINT = "typed in millimetres?"


def plausibility_warnings(spec: HarnessTopology) -> list[str]:
    """Warnings for lengths implausible for the design's units (none for a plausible design).

    Parameters
    ----------
    spec : HarnessTopology
        The design as written, in its own ``units`` (unknown lengths are skipped).

    Returns
    -------
    list of str
        One message per sign found (see the module notes), each starting with :data:`PREFIX`
        and naming the segments concerned.
    """
    scale = LENGTH_UNITS[spec.units]
    known = [(s.id, s.length) for s in spec.segments if s.length is not None]
    if not known:
        return []
    in_metres = spec.units == "m"
    hint = f"; {_HINT} (units: m)" if in_metres else ""
    warnings: list[str] = []
    long = sorted(
        ((ident, value * scale) for ident, value in known if value * scale > MAX_SEGMENT_M),
        key=lambda item: -item[1],
    )
    if len(long) == 1:
        ident, metres = long[0]
        warnings.append(
            f"{PREFIX}segment {ident!r} is longer than {MAX_SEGMENT_M:g} m ({_metres(metres)})"
            f"{hint}"
        )
    elif long:
        shown = ", ".join(f"{ident!r} ({_metres(metres)})" for ident, metres in long[:_SHOWN])
        more = f" and {len(long) - _SHOWN} more" if len(long) > _SHOWN else ""
        warnings.append(
            f"{PREFIX}{len(long)} segments are longer than {MAX_SEGMENT_M:g} m: {shown}{more}{hint}"
        )
    try:
        total = math.fsum(value * scale for _, value in known)
    except OverflowError:  # refused by the import's own check, which names the length
        total = math.nan
    if total > MAX_TOTAL_M:
        warnings.append(
            f"{PREFIX}the harness totals {_metres(total)} (over {MAX_TOTAL_M:g} m){hint}"
        )
    if in_metres and all(value >= MIN_WHOLE_M and float(value).is_integer() for _, value in known):
        ident, value = known[0]
        warnings.append(
            f"{PREFIX}every length is a whole number of at least {MIN_WHOLE_M} with units: m "
            f"({ident!r} = {value:g}); {_HINT}"
        )
    return warnings


def is_plausibility_warning(warning: str) -> bool:
    """Whether a stored import warning is one of :func:`plausibility_warnings`'."""
    return warning.startswith(PREFIX)


def _metres(value: float) -> str:
    return f"{value:,.0f} m" if math.isfinite(value) else "more than any float"
