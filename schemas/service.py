"""Wire models of the REST service: designs, jobs and results (OPC 40100 flavoured)."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum
from typing import Any

from pydantic import BaseModel, Field

from schemas.uniqueness import TopologySummaryReport

__all__ = [
    "STATE_CODES",
    "JobPublic",
    "JobState",
    "ResultPublic",
    "ResultsPublic",
    "TopologiesPublic",
    "TopologyCreated",
    "TopologyListItem",
    "TopologyPublic",
]


class JobState(StrEnum):
    """OPC 40100 Machine Vision result states."""

    PROCESSING = "processing"
    COMPLETED = "completed"
    ABORTED = "aborted"
    FAILED = "failed"


#: OPC 40100 integer codes of the states.
STATE_CODES: dict[str, int] = {"processing": 2, "completed": 1, "aborted": 3, "failed": 4}


class TopologyCreated(BaseModel):
    """A design (or a new version of one) was stored."""

    id: str
    version: int
    created_at: datetime
    summary: TopologySummaryReport
    warnings: list[str]


class TopologyPublic(TopologyCreated):
    """One version of a stored design, with its document (Loom JSON, metres)."""

    latest_version: int
    topology: dict[str, Any]


class TopologyListItem(BaseModel):
    """A design in a list: its latest version's name, part number and summary."""

    id: str
    name: str
    part_number: str | None = None
    latest_version: int
    created_at: datetime
    summary: TopologySummaryReport


class TopologiesPublic(BaseModel):
    """A page of designs; ``count`` is the total."""

    count: int
    items: list[TopologyListItem]


class JobPublic(BaseModel):
    """A job: ``state`` and its OPC 40100 ``state_code``; ``result_id`` once done."""

    id: str
    kind: str
    state: JobState
    state_code: int = Field(description="OPC 40100: 1 completed, 2 processing, 3 aborted, 4 failed")
    result_id: str | None
    topology_id: str | None
    topology_version: int | None
    part_id: str | None
    measurement_id: str | None
    attempts: int
    error: dict[str, Any] | None = Field(description="problem+json of a failed or aborted job")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class ResultPublic(BaseModel):
    """A result kept for traceability, and its content (e.g. a match)."""

    id: str
    job_id: str
    kind: str
    state: JobState
    state_code: int
    topology_id: str | None
    topology_version: int | None
    part_id: str | None
    measurement_id: str | None
    station_id: str | None = None
    station_version: int | None = None
    started_at: datetime
    finished_at: datetime
    processing_ms: float
    content: dict[str, Any]
    overlay_url: str | None = None


class ResultsPublic(BaseModel):
    """A page of results; ``count`` is the total."""

    count: int
    items: list[ResultPublic]
