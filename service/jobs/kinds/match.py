"""The work behind the endpoints, the same in a request thread and in a job worker."""

from __future__ import annotations

from typing import Any

from graphs.cost import CostWeights
from graphs.formats import ImportResult
from graphs.observed import build_observed
from graphs.optimal import match
from graphs.topology import build_topology
from schemas.errors import InvalidGraph, InvalidTopology
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.reports import match_report, summary_report

__all__ = ["MATCH_VIEWS", "match_size", "run_match", "summary_of"]

#: ``view`` parameter → the matcher's ``partial`` argument.
MATCH_VIEWS: dict[str, bool | None] = {"auto": None, "full": False, "partial": True}


def summary_of(imported: ImportResult) -> dict[str, Any]:
    return summary_report(imported).model_dump()


def match_size(document: dict[str, Any], graph: dict[str, Any]) -> int:
    """Work size in segments (design + observed): what ``LOOM_ASYNC_THRESHOLD`` counts."""
    return len(document.get("segments", [])) + len(graph.get("segments", []))


def run_match(
    document: dict[str, Any], request: dict[str, Any], files: dict[str, bytes] | None = None
) -> tuple[dict[str, Any], bytes | None]:
    """Match the observed graph of ``request`` against a stored design document."""
    spec = validate_as(HarnessTopology, document, InvalidTopology)
    topology = build_topology(spec)
    graph = build_observed(validate_as(ObservedGraphSpec, request["graph"], InvalidGraph))
    result = match(
        topology,
        graph,
        k=request.get("k", 3),
        partial=MATCH_VIEWS[request.get("view", "auto")],
        max_hidden=request.get("max_hidden", 2),
        weights=CostWeights(),
    )
    return match_report(result).model_dump(exclude={"solutions"}), None
