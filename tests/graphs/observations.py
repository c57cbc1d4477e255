"""Helpers for matching tests (observations come from :func:`graphs.examples.observe`)."""

from __future__ import annotations

from graphs.examples import Observation, observe
from graphs.optimal import Match

__all__ = ["Observation", "assigned", "observe"]


def assigned(result_match: Match) -> dict[str, list[str]]:
    return {a.segment: list(a.observed) for a in result_match.assignment}
