"""Bounds on the free text and free-form values of a document: names, ids, labels, features.

A harness design or an observed graph is stored, indexed and sent back on every read, so what
it may hold is bounded here, once, for every format that reaches the contract:

==================== =============================================================
``Name``             1–:data:`MAX_NAME` (256) characters, no control character
``Identifier``       1–:data:`MAX_ID` (128) characters, no control character
``Label``            at most :data:`MAX_LABEL` (1,024) characters (free text)
``Features``         a JSON object at most :data:`MAX_FEATURES_DEPTH` (16) levels deep
                     (the object itself is level 1), holding at most
                     :data:`MAX_FEATURES_ENTRIES` (10,000) keys and list items and at most
                     :data:`MAX_FEATURES_CHARS` (65,536) characters of keys and strings
==================== =============================================================

A control character is one of Unicode category Cc (U+0000–U+001F, U+007F–U+009F): NUL
cannot be stored in a PostgreSQL text column, and the others make names that print as
something else (pydantic itself refuses lone surrogates in any string). The depth bound is
what keeps a stored document readable: pydantic and the JSON encoder give up on nesting far
short of what the body limit allows.
"""

from __future__ import annotations

from typing import Annotated, Any, Final

from pydantic import AfterValidator, Field, StringConstraints
from pydantic_core import PydanticCustomError

__all__ = [
    "MAX_FEATURES_CHARS",
    "MAX_FEATURES_DEPTH",
    "MAX_FEATURES_ENTRIES",
    "MAX_ID",
    "MAX_LABEL",
    "MAX_NAME",
    "NO_CONTROL_PATTERN",
    "Features",
    "Identifier",
    "Label",
    "Name",
    "check_features",
    "text_problem",
]

#: Longest name of a design, observed graph or station, in characters.
MAX_NAME: Final = 256
#: Longest node or segment id, in characters.
MAX_ID: Final = 128
#: Longest free-text label (a node's label, a connector, a colour), in characters.
MAX_LABEL: Final = 1024
#: Deepest nesting of a ``features`` object (the object itself is level 1).
MAX_FEATURES_DEPTH: Final = 16
#: Most keys and list items, counted over every level, of one ``features`` object.
MAX_FEATURES_ENTRIES: Final = 10_000
#: Most characters of keys and string values, counted over every level, of one ``features``.
MAX_FEATURES_CHARS: Final = 65_536

#: The control-character rule for OpenAPI clients (ECMA-262 syntax).
NO_CONTROL_PATTERN: Final = r"^[^\u0000-\u001f\u007f-\u009f]*$"


def text_problem(value: str, *, max_length: int) -> str | None:
    """What is wrong with a name or id, or ``None`` when nothing is.

    Parameters
    ----------
    value : str
        The text as sent.
    max_length : int
        Most characters allowed.

    Returns
    -------
    str or None
        A message naming the first offending character (by code point and position), or the
        length against the limit.
    """
    if len(value) > max_length:
        return f"is {len(value):,} characters long; at most {max_length} are allowed"
    for position, char in enumerate(value):
        point = ord(char)
        if point < 0x20 or 0x7F <= point <= 0x9F:
            return (
                f"contains the control character U+{point:04X} at position {position}; "
                "names and ids must be printable"
            )
    return None


def _printable(max_length: int) -> AfterValidator:
    def check(value: str) -> str:
        problem = text_problem(value, max_length=max_length)
        if problem is not None:
            raise PydanticCustomError("bounded_text", problem)
        return value

    return AfterValidator(check)


def check_features(value: dict[str, Any]) -> dict[str, Any]:
    """Refuse a ``features`` object beyond the bounds of the module notes.

    Walks the value without recursion, so a document nested thousands of levels deep is
    measured as cheaply as a flat one.

    Parameters
    ----------
    value : dict
        The decoded ``features`` object.

    Returns
    -------
    dict
        ``value`` unchanged.

    Raises
    ------
    pydantic_core.PydanticCustomError
        Naming the bound that is exceeded (pydantic reports it as a field error).
    """
    entries = chars = 0
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth > MAX_FEATURES_DEPTH:
                raise _features_error(f"nest deeper than {MAX_FEATURES_DEPTH} levels")
            entries += len(item)
            if isinstance(item, dict):
                chars += sum(len(str(key)) for key in item)
                stack.extend((child, depth + 1) for child in item.values())
            else:
                stack.extend((child, depth + 1) for child in item)
            if entries > MAX_FEATURES_ENTRIES:
                raise _features_error(
                    f"hold more than {MAX_FEATURES_ENTRIES:,} keys and list items"
                )
        elif isinstance(item, str):
            chars += len(item)
        if chars > MAX_FEATURES_CHARS:
            raise _features_error(
                f"hold more than {MAX_FEATURES_CHARS:,} characters of keys and strings"
            )
    return value


def _features_error(what: str) -> PydanticCustomError:
    return PydanticCustomError("bounded_features", f"features {what}")


Name = Annotated[
    str,
    StringConstraints(min_length=1),
    _printable(MAX_NAME),
    Field(json_schema_extra={"maxLength": MAX_NAME, "pattern": NO_CONTROL_PATTERN}),
]
Identifier = Annotated[
    str,
    StringConstraints(min_length=1),
    _printable(MAX_ID),
    Field(json_schema_extra={"maxLength": MAX_ID, "pattern": NO_CONTROL_PATTERN}),
]
Label = Annotated[str, StringConstraints(max_length=MAX_LABEL)]
Features = Annotated[
    dict[str, Any],
    AfterValidator(check_features),
    Field(
        description=f"Free-form JSON, at most {MAX_FEATURES_DEPTH} levels deep, "
        f"{MAX_FEATURES_ENTRIES:,} entries and {MAX_FEATURES_CHARS:,} characters"
    ),
]
