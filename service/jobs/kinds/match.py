"""The ``match`` job: an observed graph against a stored design, the same in a request
thread and in a job worker (``WORKS["match"]``)."""

from __future__ import annotations

from typing import Any

from graphs.cost import CostWeights
from graphs.formats import ImportResult
from graphs.observed import build_observed
from graphs.optimal import match
from graphs.topology import build_topology
from schemas.errors import InvalidGraph, InvalidTopology, TooLarge
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.jobs.requests import MATCH_VIEWS, MatchRequest
from service.reports import match_report, noise_model, summary_report
from service.settings import get_settings

__all__ = ["MATCH_VIEWS", "check_segments", "match_size", "run_match", "summary_of"]


def summary_of(imported: ImportResult) -> dict[str, Any]:
    """The stored summary of an imported design (counts, lengths, warnings)."""
    return summary_report(imported).model_dump()


def match_size(document: dict[str, Any], graph: dict[str, Any]) -> int:
    """Work size in segments (design + observed): what ``LOOM_ASYNC_THRESHOLD`` counts."""
    return len(document.get("segments", [])) + len(graph.get("segments", []))


def check_segments(limit: int, *, design: int | None = None, observed: int | None = None) -> None:
    """Refuse a design or observed graph above ``LOOM_MAX_SEGMENTS`` before any matching.

    Raises
    ------
    TooLarge
        413, naming the field (``topology`` or ``graph``) and both figures.
    """
    for what, field, count in (
        ("design", "topology", design),
        ("observed graph", "graph", observed),
    ):
        if count is not None and count > limit:
            raise TooLarge(
                f"the {what} has {count:,} segments; LOOM_MAX_SEGMENTS is {limit:,}",
                field=field,
            )


def run_match(
    document: dict[str, Any], request: dict[str, Any], files: dict[str, bytes] | None = None
) -> tuple[dict[str, Any], bytes | None]:
    """Match the observed graph of ``request`` (a stored :class:`MatchRequest`) against a
    stored design document; the report, and no overlay."""
    spec = validate_as(HarnessTopology, document, InvalidTopology)
    topology = build_topology(spec)
    job = MatchRequest.from_json(request)
    graph = build_observed(validate_as(ObservedGraphSpec, job.graph, InvalidGraph))
    result = match(
        topology,
        graph,
        k=job.options.k,
        partial=job.options.partial,
        max_hidden=job.options.max_hidden,
        weights=CostWeights(),
        noise=noise_model(get_settings().length_tolerance_rel),
    )
    return match_report(result).model_dump(exclude={"solutions"}), None
