"""Turn pydantic validation failures into Loom errors that name the field.

An unknown field comes first, with the known field it is closest to: a misspelt name
(``lenght``) also makes the real one (``length``) "missing", and the typo is what to fix.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any, TypeVar, get_args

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


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The model an annotation holds (``list[M]``, ``M | None``, ``M``), if any."""
    if inspect.isclass(annotation) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _field_names(model: type[BaseModel], loc: tuple[int | str, ...]) -> list[str]:
    """The field names (as written in documents) of the object at ``loc`` inside ``model``."""
    current: type[BaseModel] | None = model
    for part in loc:
        if isinstance(part, int) or current is None:
            continue
        by_name = {(f.alias or name): f for name, f in current.model_fields.items()}
        field = by_name.get(part)
        current = None if field is None else _model_in(field.annotation)
    if current is None:
        return []
    return [f.alias or name for name, f in current.model_fields.items()]


def _message(error: Any, model: type[BaseModel]) -> str:
    if error["type"] == "extra_forbidden":
        name = error["loc"][-1]
        close = difflib.get_close_matches(
            str(name), _field_names(model, error["loc"][:-1]), n=1, cutoff=0.7
        )
        return f"unknown field {name!r}" + (f" (did you mean {close[0]!r}?)" if close else "")
    if error["type"] == "missing":
        return "field required"
    return str(error["msg"])


def validate_as(model: type[M], data: Any, error: type[LoomError]) -> M:
    """Validate ``data`` as ``model``; raise ``error`` naming every bad field.

    The first problem (unknown fields first) becomes the exception's ``field``; all are kept in
    ``exc.problems`` as ``(field, message)`` pairs for the service's body.
    """
    if not isinstance(data, dict):
        raise error(f"expected a JSON object, got {type(data).__name__}", field="$")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        problems = [(format_location(e["loc"]), _message(e, model)) for e in errors]
        first_field, first_message = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise error(first_message + more, field=first_field, problems=problems) from None
