"""Build the wire reports of a design (shared by the CLI and the HTTP API)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from graphs.confidence import NoiseModel, SegmentConfidence
from graphs.cost import CostWeights, block_cost
from graphs.formats import ImportResult
from graphs.observed import ObservedGraph
from graphs.optimal import MatchResult, SegmentMatch, exchanged_segments
from graphs.plausibility import is_plausibility_warning
from graphs.topology import Topology, build_topology, summarize
from graphs.uniqueness import (
    Tolerances,
    UniquenessStructure,
    format_count,
    uniqueness,
    uniqueness_structure,
)
from schemas.match import AlternativeReport, AssignmentItem, MatchReport, SolutionReport
from schemas.uniqueness import TopologySummaryReport, UniquenessReport

__all__ = [
    "UniquenessBasis",
    "describe_exchanges",
    "match_report",
    "noise_model",
    "solution_cost",
    "summary_report",
    "uniqueness_basis",
    "uniqueness_report",
]


def summary_report(imported: ImportResult) -> TopologySummaryReport:
    s = summarize(imported.topology, imported.warnings)
    return TopologySummaryReport(
        name=s.name,
        part_number=imported.topology.part_number,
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


@dataclass(frozen=True, slots=True)
class UniquenessBasis:
    """What every uniqueness report of one design shares, whatever the tolerance."""

    topology: Topology
    structure: UniquenessStructure
    automorphisms: str  # the count in decimal (0.4 s for 100,000! digits: once per design)


def uniqueness_basis(imported: ImportResult) -> UniquenessBasis:
    """The tree, ζ, orbits and the formatted count of a design (cache it per version)."""
    topology = build_topology(imported.topology)
    structure = uniqueness_structure(topology)
    return UniquenessBasis(topology, structure, format_count(structure.result.automorphisms))


def uniqueness_report(
    imported: ImportResult,
    *,
    tolerances: Tolerances | None = None,
    basis: UniquenessBasis | None = None,
) -> UniquenessReport:
    """ζ, automorphisms and orbits; ``zeta_feature``/``ambiguous`` when tolerances are set.

    ``warnings`` are the import's plausibility warnings (kept with a stored design), so the
    CLI, the service and its child processes, all building the report here, agree.
    """
    basis = basis or uniqueness_basis(imported)
    u = uniqueness(basis.topology, tolerances=tolerances, structure=basis.structure)
    return UniquenessReport(
        zeta=u.zeta,
        automorphisms=basis.automorphisms,
        orbits=[list(o) for o in u.orbits],
        zeta_feature=u.zeta_feature,
        ambiguous=None if u.ambiguous is None else [list(g) for g in u.ambiguous],
        warnings=[w for w in imported.warnings if is_plausibility_warning(w)],
    )


def _assignment(
    items: Sequence[SegmentMatch], confidence: Sequence[SegmentConfidence] = ()
) -> list[AssignmentItem]:
    known = {c.segment: c for c in confidence}
    out = []
    for a in items:
        c = known.get(a.segment)
        out.append(
            AssignmentItem(
                segment=a.segment,
                observed=a.observed[0] if len(a.observed) == 1 else list(a.observed),
                reversed=a.reversed,
                sure=None if c is None else c.sure,
                margin=None if c is None else c.margin,
                exchanges_with=None if c is None else list(c.exchanges_with),
            )
        )
    return out


def noise_model(length_tolerance_rel: float) -> NoiseModel:
    """The matcher's noise model with the service's ``LOOM_LENGTH_TOLERANCE_REL``."""
    return NoiseModel(length_tolerance_rel=length_tolerance_rel)


def solution_cost(
    topology: Topology,
    graph: ObservedGraph,
    pairs: Sequence[tuple[str, str, bool]],
    *,
    scale: float,
    weights: CostWeights,
) -> float:
    """Feature cost of a one-to-one correspondence of Algorithms 1–2."""
    return sum(
        sum(
            block_cost(
                [topology.segment(d)],
                [graph.edge(o)],
                truncated=False,
                scale=scale,
                weights=weights,
            )
        )
        for d, o, _ in pairs
    )


def match_report(
    result: MatchResult,
    *,
    solutions: Sequence[tuple[Sequence[tuple[str, str, bool]], float]] | None = None,
) -> MatchReport:
    """The wire form of a match; ``solutions`` (pairs, cost) when enumerated."""
    return MatchReport(
        assignment=_assignment(result.best.assignment, result.confidence),
        cost=result.best.cost,
        verdict=result.verdict,
        residuals=dict(result.best.residuals),
        alternatives=[
            AlternativeReport(
                assignment=_assignment(m.assignment),
                cost=m.cost,
                exchanges=list(exchanged_segments(result.best, m)),
            )
            for m in result.alternatives
        ],
        solution_count=format_count(result.solution_count),
        margin=result.margin,
        partial=result.partial,
        unmatched_segments=list(result.unmatched_segments),
        scale=result.scale,
        timings_ms=dict(result.timings_ms),
        warnings=list(result.warnings),
        solutions=None
        if solutions is None
        else [
            SolutionReport(
                assignment=[AssignmentItem(segment=d, observed=o, reversed=r) for d, o, r in pairs],
                cost=cost,
            )
            for pairs, cost in solutions
        ],
    )


def describe_exchanges(report: MatchReport, alternative: AlternativeReport) -> str:
    """What an alternative exchanges, for people: ``s4 ↔ s7`` for a swap, else a list.

    A swap is two segments, each taking the other's observed segment(s) in the best.
    """
    moved = alternative.exchanges
    if not moved:
        return "nothing"
    if len(moved) == 2:
        best = {a.segment: a.observed for a in report.assignment}
        theirs = {a.segment: a.observed for a in alternative.assignment}
        first, second = moved
        if (
            first in best
            and second in best
            and theirs.get(first) == best[second]
            and theirs.get(second) == best[first]
        ):
            return f"{first} ↔ {second}"
    return ", ".join(moved)
