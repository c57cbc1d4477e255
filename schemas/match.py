"""The result of matching an observed graph against a design (``MatchReport``).

``SolutionReport`` is one solution of the enumeration of [Topo23]_, Algorithms 1–2; the costs
are f(X) of its Eqs. 1 and 4 (see :mod:`graphs.cost`). The class docstrings and field
descriptions are published in the OpenAPI document, so they cite in plain words.

References
----------
.. [Topo23] "Topology Matching of Branched Deformable Linear Objects" (our copy names no
   authors or venue: ``shared/seeds/001_c22d32d606564ae4.txt``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

__all__ = ["AlternativeReport", "AssignmentItem", "MatchReport", "SolutionReport"]


class AssignmentItem(BaseModel):
    """Which observed segment(s) one design segment is."""

    segment: str = Field(description="Design segment id")
    observed: str | list[str] = Field(
        description="Observed segment id; a list (ordered from the design segment's `from` end) "
        "only where several observed segments make up this design segment"
    )
    reversed: bool = Field(
        description="The design segment's `from` maps to the observed segment's `to`"
    )
    sure: bool | None = Field(
        default=None,
        description="Best correspondence only: whether the cheapest one assigning this segment "
        "otherwise costs more than the noise model explains (docs/MATCHING.md); null where "
        "not computed (designs above 64 segments)",
    )
    margin: float | None = Field(
        default=None,
        description="Best correspondence only: extra cost of the cheapest correspondence that "
        "assigns this segment otherwise (exact); null if there is none or not computed",
    )
    exchanges_with: list[str] | None = Field(
        default=None,
        description="Best correspondence only: the design segments that correspondence assigns "
        "otherwise too",
    )


class AlternativeReport(BaseModel):
    """A ranked alternative correspondence, and what it exchanges compared with the best."""

    assignment: list[AssignmentItem]
    cost: float
    exchanges: list[str] = Field(
        default_factory=list,
        description="Design segments assigned differently from the best (another observed "
        "segment or direction, or seen in only one of the two), in the best's order",
    )


class SolutionReport(BaseModel):
    """One full correspondence of the paper's enumeration (Algorithms 1–2)."""

    assignment: list[AssignmentItem]
    cost: float


class MatchReport(BaseModel):
    """The best correspondence, its alternatives and the size of the solution space."""

    assignment: list[AssignmentItem]
    cost: float = Field(description="Feature cost f(X); metres for m/mm graphs")
    residuals: dict[str, float] = Field(
        description="Cost per feature compared: length, and diameter / color where both the "
        "design and the observed graph state them"
    )
    alternatives: list[AlternativeReport] = Field(description="Up to k, best excluded, by cost")
    solution_count: str = Field(
        description="Full correspondences (or embeddings for a partial view), decimal string"
    )
    margin: float | None = Field(description="Second-best cost minus best; null if none")
    verdict: Literal["ok", "doubtful", "mismatch"] | None = Field(
        default=None,
        description="ok: every segment sure and every length within tolerance; doubtful: some "
        "segment not sure; mismatch: some length beyond tolerance (docs/MATCHING.md); null "
        "where not computed",
    )
    partial: bool
    unmatched_segments: list[str] = Field(description="Design segments not seen")
    scale: float | None = Field(description="Fitted px per metre for px graphs, else null")
    timings_ms: dict[str, float]
    warnings: list[str] = Field(
        default_factory=list,
        description="Where the answer is not proven optimal, why (e.g. a very long chain)",
    )
    solutions: list[SolutionReport] | None = Field(
        default=None, description="Every solution of Algorithms 1-2, with --enumerate"
    )
