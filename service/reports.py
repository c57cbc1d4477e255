"""Build the wire reports of a design (shared by the CLI and the HTTP API)."""

from __future__ import annotations

from graphs.formats import ImportResult
from graphs.topology import build_topology, summarize
from graphs.uniqueness import Tolerances, format_count, uniqueness
from schemas.uniqueness import TopologySummaryReport, UniquenessReport

__all__ = ["summary_report", "uniqueness_report"]


def summary_report(imported: ImportResult) -> TopologySummaryReport:
    s = summarize(imported.topology, imported.warnings)
    return TopologySummaryReport(
        name=s.name,
        format=imported.format,
        nodes=s.nodes,
        segments=s.segments,
        leaves=s.leaves,
        branches=s.branches,
        inliners=s.inliners,
        total_length_m=s.total_length_m,
        cycles=s.cycles,
        warnings=list(s.warnings),
    )


def uniqueness_report(
    imported: ImportResult, *, tolerances: Tolerances | None = None
) -> UniquenessReport:
    """ζ, automorphisms and orbits; ``zeta_feature``/``ambiguous`` when tolerances are set."""
    u = uniqueness(build_topology(imported.topology), tolerances=tolerances)
    return UniquenessReport(
        zeta=u.zeta,
        automorphisms=format_count(u.automorphisms),
        orbits=[list(o) for o in u.orbits],
        zeta_feature=u.zeta_feature,
        ambiguous=None if u.ambiguous is None else [list(g) for g in u.ambiguous],
    )
