"""Run small work inside its request, as a job the request itself holds the lease of.

Every request leaves a job and a result behind (traceability) exactly as a queued
job would; should the request's process die, the lease runs out and a worker
takes the job over (when its kind can be re-run from the stored request). The work
itself runs in a child process like a worker's (``work`` calls
:func:`service.jobs.sandbox.in_child`), so a crash or an overrun fails the request
with a Loom error, and the job with the same problem; the job records the request's id.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from sqlalchemy.orm import Session

from schemas.errors import LoomError
from service.jobs.pool import problem_of
from service.jobs.request_ids import current_request_id
from service.store import storage
from service.store.db import Job, JobSpec, Result, utcnow

__all__ = ["run_inline"]

log = logging.getLogger("loom.jobs")


def run_inline(
    *,
    session: Session,
    spec: JobSpec,
    lease_s: float,
    work: Callable[[Job], tuple[dict[str, Any], bytes | None]],
) -> Result | Job:
    """Create the job ``spec`` leased to this request, run ``work(job)`` → (content, overlay PNG).

    Returns the stored result, or the job when the lease ran out and a worker has it
    now (the caller answers 202). An error marks the job failed (with the problem a
    client may see: no traceback) and propagates.
    """
    owner = f"request:{uuid.uuid4().hex}"
    if spec.request_id is None:
        spec = replace(spec, request_id=current_request_id())
    job = storage.create_job(session=session, spec=spec, owner=owner, lease_s=lease_s)
    started = utcnow()
    try:
        content, overlay = work(job)
    except Exception as exc:
        if not isinstance(exc, LoomError):
            log.exception("job %s failed", job.id, extra={"request_id": job.request_id})
        error = problem_of(exc, request_id=job.request_id)
        storage.finish_job(session=session, job_id=job.id, owner=owner, state="failed", error=error)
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
