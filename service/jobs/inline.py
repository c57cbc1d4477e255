"""Run small work inside its request, as a job the request itself holds the lease of.

Every request leaves a job and a result behind (traceability) exactly as a queued
job would; should the request's process die, the lease runs out and a worker
takes the job over (when its kind can be re-run from the stored request).
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session

from schemas.errors import LoomError
from service.jobs.pool import problem_of
from service.store import storage
from service.store.db import Job, JobSpec, Result, utcnow

__all__ = ["run_inline"]


def run_inline(
    *,
    session: Session,
    spec: JobSpec,
    lease_s: float,
    work: Callable[[Job], tuple[dict[str, Any], bytes | None]],
) -> Result | Job:
    """Create the job ``spec`` leased to this request, run ``work(job)`` → (content, overlay PNG).

    Returns the stored result, or the job when the lease ran out and a worker has it
    now (the caller answers 202). A Loom error marks the job failed and propagates.
    """
    owner = f"request:{uuid.uuid4().hex}"
    job = storage.create_job(session=session, spec=spec, owner=owner, lease_s=lease_s)
    started = utcnow()
    try:
        content, overlay = work(job)
    except LoomError as exc:
        storage.finish_job(
            session=session, job_id=job.id, owner=owner, state="failed", error=problem_of(exc)
        )
        raise
    result = storage.store_completed(
        session=session,
        job=job,
        owner=owner,
        content=content,
        started_at=started,
        finished_at=utcnow(),
        overlay_png=overlay,
    )
    return job if result is None else result
