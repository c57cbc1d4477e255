"""Decode uploaded JSON bytes with errors that say where the syntax broke.

Designs and observed graphs arrive as bytes in any UTF encoding; the customer
needs the line and column of a syntax error, and each caller its own exception
type (a broken design is not a broken graph).
"""

from __future__ import annotations

import json
from typing import Any

from schemas.errors import LoomError

__all__ = ["decode_json"]


def decode_json(content: bytes, *, error: type[LoomError]) -> Any:
    """``json.loads`` for UTF-8/16/32 bytes (BOM allowed), raising ``error`` at ``$``.

    Parameters
    ----------
    content : bytes
        The whole document.
    error : type of LoomError
        The exception raised for undecodable bytes, broken syntax or too deep nesting.

    Returns
    -------
    object
        The decoded JSON value.
    """
    try:
        text = content.decode(json.detect_encoding(content))
    except UnicodeDecodeError as exc:
        raise error(
            f"JSON is not valid UTF-8/16/32: {exc.reason} at byte {exc.start}", field="$"
        ) from None
    try:
        return json.loads(text.lstrip("\ufeff"))
    except json.JSONDecodeError as exc:
        raise error(
            f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", field="$"
        ) from None
    except RecursionError:
        raise error("JSON is nested too deeply", field="$") from None
