"""What ``loom topology show`` / ``uniqueness`` print and the service returns.

ζ (``zeta``) is the topological uniqueness of Eq. 3 of [Topo23]_, computed by
:func:`graphs.uniqueness.uniqueness`; ``zeta_feature`` is Loom's feature-aware
extension.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from pydantic import BaseModel, Field

__all__ = ["TopologySummaryReport", "UniquenessReport"]


class TopologySummaryReport(BaseModel):
    """Counts of a design; ``nodes`` includes inliners, lengths in metres."""

    name: str
    part_number: str | None = Field(default=None, description="The harness's part number")
    format: str | None = Field(default=None, description="json, kbl, vec or trackdlo")
    nodes: int
    segments: int
    leaves: int = Field(description="Nodes of degree 1")
    branches: int = Field(description="Nodes of degree >= 3")
    inliners: int = Field(description="Nodes of degree 2")
    total_length_m: float | None = Field(description="null when a length is unknown")
    cycles: int
    warnings: list[str]


class UniquenessReport(BaseModel):
    """Topological (and, with tolerances, feature-aware) uniqueness of a design."""

    zeta: float = Field(ge=0, le=1, description="Share of segments topology identifies (Eq. 3)")
    automorphisms: str = Field(description="Exact automorphism count, decimal string")
    orbits: list[list[str]] = Field(description="Segments topology cannot tell apart")
    zeta_feature: float | None = Field(default=None, ge=0, le=1)
    ambiguous: list[list[str]] | None = Field(
        default=None, description="Groups that features within tolerance cannot tell apart"
    )
    warnings: list[str] = Field(
        default_factory=list,
        description="Why the answer may not hold: lengths implausible for the design's units "
        "(e.g. typed in millimetres, labelled metres)",
    )
