"""What ``loom match`` prints as JSON, and how a Loom error is printed.

``solutions`` appears only when ``--enumerate`` asked for it (the residuals leave out the
features the cost never compared already: :func:`graphs.optimal.match`).
"""

from __future__ import annotations

from typing import Any, TextIO

from schemas.errors import LoomError

__all__ = ["match_json", "print_error"]

#: Most of an error's problems printed below its first line.
MAX_PROBLEM_LINES = 10


def match_json(report: Any, **extras: Any) -> dict[str, Any]:
    """The report as printed by ``--json``: ``solutions`` only when enumerated."""
    data: dict[str, Any] = report.model_dump()
    if data.get("solutions") is None:
        data.pop("solutions", None)
    return {**data, **extras}


def print_error(exc: LoomError, stream: TextIO) -> None:
    """``loom: error: …`` and, where there are several, each problem on a line of its own."""
    print(f"loom: error: {exc}", file=stream)
    others = exc.problems[1:]
    for field, message in others[:MAX_PROBLEM_LINES]:
        print(f"  {field}: {message}" if field else f"  {message}", file=stream)
    if len(others) > MAX_PROBLEM_LINES:
        print(f"  … and {len(others) - MAX_PROBLEM_LINES} more", file=stream)
