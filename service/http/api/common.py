"""Pieces the routers share: error responses for OpenAPI, body reading, conversions.

Kept in one place so every route documents the same problem responses, refuses the same
media types the same way, and turns stored rows into the same public models.
"""

from __future__ import annotations

from typing import Any

from fastapi import Request

from schemas.errors import LoomError
from schemas.problems import ProblemDetail
from schemas.service import STATE_CODES, JobPublic, ResultPublic
from service.store.db import Job, Result

__all__ = [
    "ERRORS",
    "LABEL_MAX",
    "MAX_INT",
    "UnsupportedMediaType",
    "check_label_lengths",
    "job_public",
    "media_type",
    "read_body",
    "result_public",
]

#: Largest integer a query parameter may carry (a 32-bit signed column on every backend).
MAX_INT = 2**31 - 1
#: Longest ``part_id`` / ``measurement_id`` (their columns' width).
LABEL_MAX = 200


def _problem(description: str) -> dict[str, Any]:
    return {
        "description": description,
        "model": ProblemDetail,
        "content": {"application/problem+json": {}},
    }


#: The problem responses every endpoint may give, for the OpenAPI document.
ERRORS: dict[int | str, dict[str, Any]] = {
    400: _problem("Malformed request (broken JSON or XML syntax)"),
    404: _problem("No such design, version, job or result"),
    409: _problem("Conflict with what is stored"),
    413: _problem("Request body above LOOM_MAX_UPLOAD_MB"),
    415: _problem("Unsupported media type or format"),
    422: _problem("Invalid input; `errors` names each field"),
}


class UnsupportedMediaType(LoomError):
    """A body of a media type this endpoint does not take."""

    status = 415
    title = "Unsupported media type"


def media_type(request: Request) -> str:
    """The request's media type, lower case, without parameters (``""`` without one)."""
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


async def read_body(request: Request, *, accepted: tuple[str, ...]) -> bytes:
    """The raw body, if its media type is one of ``accepted``."""
    media = media_type(request)
    if media not in accepted:
        raise UnsupportedMediaType(
            f"content type {media or 'none'!r} is not accepted here; use one of "
            f"{', '.join(accepted)}",
            field="content-type",
            location="header",
        )
    return await request.body()


def check_label_lengths(text: dict[str, str], error: type[LoomError]) -> None:
    """Refuse a ``part_id`` or ``measurement_id`` form field over :data:`LABEL_MAX`."""
    for key in ("part_id", "measurement_id"):
        if len(text.get(key, "")) > LABEL_MAX:
            raise error(f"{key} is longer than {LABEL_MAX} characters", field=key, location="form")


def job_public(job: Job) -> JobPublic:
    """The public view of a job row."""
    return JobPublic(
        id=job.id,
        kind=job.kind,
        state=job.state,
        state_code=STATE_CODES[job.state],
        result_id=job.result_id,
        topology_id=job.topology_id,
        topology_version=job.topology_version,
        part_id=job.part_id,
        measurement_id=job.measurement_id,
        attempts=job.attempts,
        error=job.error,
        created_at=job.created_at,
        started_at=job.started_at,
        finished_at=job.finished_at,
    )


def result_public(result: Result) -> ResultPublic:
    """The public view of a result row (with its overlay's URL, where it has one)."""
    return ResultPublic(
        id=result.id,
        job_id=result.job_id,
        kind=result.kind,
        state=result.state,
        state_code=STATE_CODES[result.state],
        topology_id=result.topology_id,
        topology_version=result.topology_version,
        part_id=result.part_id,
        measurement_id=result.measurement_id,
        station_id=result.station_id,
        station_version=result.station_version,
        started_at=result.started_at,
        finished_at=result.finished_at,
        processing_ms=(result.finished_at - result.started_at).total_seconds() * 1e3,
        content=result.content,
        overlay_url=f"/v1/results/{result.id}/overlay.png" if result.overlay_png else None,
    )
