"""A match result as a page: each segment's assignment and how sure it is; the alternatives.

How sure an assignment is, from what the report holds ([Topo23] costs f(X)): the cost per
feature (``residuals``), the margin to the first alternative, the size of the solution space,
and per segment the cheapest ranked alternative that assigns it differently (its extra cost).
A segment the first alternative already exchanges is marked *doubtful*. What an alternative
exchanges is the difference of its assignment and the best one, unless the report says.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from service.http.ui.html import esc, number, table

__all__ = ["exchanges", "match_html"]

_ITEM_KEYS = {"segment", "observed", "reversed"}
_ALTERNATIVE_KEYS = {"assignment", "cost"}


def _observed(item: Mapping[str, Any]) -> str:
    seen = item.get("observed")
    return " + ".join(seen) if isinstance(seen, list) else str(seen)


def _pairs(assignment: Sequence[Mapping[str, Any]]) -> dict[str, tuple[str, bool]]:
    return {a["segment"]: (_observed(a), bool(a.get("reversed"))) for a in assignment}


def exchanges(
    best: Sequence[Mapping[str, Any]], other: Sequence[Mapping[str, Any]]
) -> list[tuple[str, str, str]]:
    """``(segment, best's observed, the other's observed)`` where the two assignments differ
    (a flip shows as ``reversed``); segments in one only show ``—`` for the other."""
    mine, theirs = _pairs(best), _pairs(other)
    out = []
    for segment in sorted(mine.keys() | theirs.keys()):
        a, b = mine.get(segment), theirs.get(segment)
        if a != b:
            out.append((segment, _shown(a), _shown(b)))
    return out


def _shown(pair: tuple[str, bool] | None) -> str:
    if pair is None:
        return "—"
    return f"{pair[0]} (reversed)" if pair[1] else pair[0]


def _extra(item: Mapping[str, Any], known: set[str]) -> str:
    """Fields the report has beyond the known ones (e.g. per-segment costs), as text."""
    return "; ".join(f"{esc(k)}: {number(v)}" for k, v in item.items() if k not in known)


def _count(text: Any) -> str:
    text = str(text)
    return esc(text if len(text) <= 24 else f"{text[:8]}…({len(text)} digits)")


def match_html(content: Mapping[str, Any]) -> str:
    """The summary, the assignment table and the alternatives of a match report."""
    best = content.get("assignment") or []
    cost = float(content.get("cost") or 0.0)
    alternatives = content.get("alternatives") or []
    changed = [exchanges(best, alt.get("assignment") or []) for alt in alternatives]
    closest: dict[str, tuple[int, float]] = {}
    for rank, (alt, diff) in enumerate(zip(alternatives, changed, strict=True), 1):
        for segment, _, _ in diff:
            closest.setdefault(segment, (rank, float(alt.get("cost", 0.0)) - cost))
    facts = table(
        ["Cost f(X)", "Margin", "Solutions", "Partial view", "Not seen", "Scale (px/m)"],
        [
            [
                number(cost, 4),
                number(content.get("margin"), 4),
                _count(content.get("solution_count")),
                "yes" if content.get("partial") else "no",
                esc(", ".join(content.get("unmatched_segments") or []) or "—"),
                number(content.get("scale"), 1),
            ]
        ],
    )
    residuals = content.get("residuals") or {}
    parts = [facts]
    if residuals:
        parts.append(
            "<h3>Cost per feature</h3>"
            + table(list(residuals), [[number(v, 4) for v in residuals.values()]])
        )
    warnings = content.get("warnings") or []
    if warnings:
        parts.append(
            '<ul class="warnings">' + "".join(f"<li>{esc(w)}</li>" for w in warnings) + "</ul>"
        )
    rows = []
    for item in best:
        segment = item["segment"]
        rank, extra = closest.get(segment, (0, 0.0))
        sure = (
            f"alternative {rank} exchanges it at +{extra:.4f}"
            if rank
            else "no ranked alternative changes it"
        )
        flag = ' class="doubtful"' if rank == 1 else ""
        rows.append(
            [
                f'<span data-segment="{esc(segment)}"{flag}>{esc(segment)}</span>',
                esc(_observed(item)),
                "yes" if item.get("reversed") else "no",
                esc(sure),
                _extra(item, _ITEM_KEYS) or "",
            ]
        )
    parts.append(
        "<h2>Assignment</h2><p>Design segment → observed segment. <em>Doubtful</em>: the first "
        "alternative already assigns it differently.</p>"
        + table(
            ["Design segment", "Observed", "Reversed", "How sure", "Report"], rows, css="assign"
        )
    )
    parts.append(_alternatives_html(alternatives, changed, cost))
    return "".join(parts)


def _alternatives_html(
    alternatives: Sequence[Mapping[str, Any]],
    changed: Sequence[list[tuple[str, str, str]]],
    cost: float,
) -> str:
    if not alternatives:
        return "<h2>Alternatives</h2><p>None ranked (a unique solution, or k=0).</p>"
    rows = []
    for rank, (alt, diff) in enumerate(zip(alternatives, changed, strict=True), 1):
        swapped = ", ".join(f"{s}: {a} → {b}" for s, a, b in diff) or "the same assignment"
        rows.append(
            [
                str(rank),
                number(alt.get("cost"), 4),
                number(float(alt.get("cost", 0.0)) - cost, 4),
                f'<span class="exchanges">{esc(swapped)}</span>',
                _extra(alt, _ALTERNATIVE_KEYS),
            ]
        )
    return "<h2>Alternatives</h2>" + table(
        ["#", "Cost", "Extra cost", "Exchanges (segment: best → this)", "Report"],
        rows,
        css="alternatives",
    )
