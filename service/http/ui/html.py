"""The viewer's page shell and the few HTML helpers every page uses (escaped by default).

Pages are built as strings with :func:`html.escape` on every value that comes from a design, a
result or the request: no template engine, nothing loaded from another host.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["STATIC", "esc", "number", "page", "table"]

STATIC = "/ui/static"


def esc(value: Any) -> str:
    """``value`` as text safe in HTML content and in quoted attributes."""
    return html.escape("" if value is None else str(value), quote=True)


def number(value: Any, digits: int = 3, unit: str = "") -> str:
    """A number for people: ``digits`` significant decimals, ``—`` for none."""
    if value is None:
        return "—"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return esc(value)
    if not math.isfinite(value):
        return esc(value)
    text = f"{value:.{digits}f}" if isinstance(value, float) else str(value)
    return esc(f"{text} {unit}".strip())


def table(headers: Sequence[str], rows: Iterable[Sequence[str]], *, css: str = "") -> str:
    """A table; ``rows`` hold HTML already escaped (cells are not escaped again)."""
    head = "".join(f"<th>{esc(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    klass = f' class="{esc(css)}"' if css else ""
    return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def page(title: str, body: str, *, root: str = "", scripts: Sequence[str] = ()) -> str:
    """A whole page: the shared stylesheet, a header linking the lists, ``body`` (HTML)."""
    tags = "".join(f'<script src="{esc(root)}{STATIC}/{esc(s)}" defer></script>' for s in scripts)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)} · Loom</title>"
        f'<link rel="stylesheet" href="{esc(root)}{STATIC}/ui.css">{tags}</head><body>'
        f'<header><a class="brand" href="{esc(root)}/ui/">Loom</a>'
        f'<nav><a href="{esc(root)}/ui/">Designs</a> <a href="{esc(root)}/ui/results">Results</a>'
        f"</nav></header><main><h1>{esc(title)}</h1>{body}</main></body></html>"
    )
