"""Turn pydantic validation failures into Loom errors that name the field."""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from schemas.errors import LoomError

__all__ = ["format_location", "validate_as"]

M = TypeVar("M", bound=BaseModel)


def format_location(loc: tuple[int | str, ...]) -> str:
    """``("segments", 2, "length")`` → ``"segments[2].length"``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _message(error: Any, model: type[BaseModel]) -> str:
    if error["type"] == "extra_forbidden":
        return f"unknown field {error['loc'][-1]!r}"
    if error["type"] == "missing":
        return "field required"
    return str(error["msg"])


def validate_as(model: type[M], data: Any, error: type[LoomError]) -> M:
    """Validate ``data`` as ``model``; raise ``error`` naming every bad field.

    The first problem becomes the exception's ``field``; all of them are kept in
    ``exc.problems`` as ``(field, message)`` pairs for the service's body.
    """
    if not isinstance(data, dict):
        raise error(f"expected a JSON object, got {type(data).__name__}", field="$")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = [(format_location(e["loc"]), _message(e, model)) for e in exc.errors()]
        first_field, first_message = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise error(first_message + more, field=first_field, problems=problems) from None
