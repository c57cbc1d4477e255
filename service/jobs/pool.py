"""Job workers: claim from the store under a lease, run the work in a child, store the result.

Each worker thread claims one job at a time (one atomic claim: see
:func:`service.store.storage.claim_job`, so two workers, or replicas sharing a database,
never run a job twice at once), renews its lease while the job runs, and completes the
job only if it still holds the lease. The work itself runs in a child process of the
:mod:`~service.jobs.sandbox`, under ``LOOM_JOB_TIMEOUT_S`` and ``LOOM_JOB_MEMORY_MB``: a
child that crashes or overruns fails its job at once (``kind`` ``crashed``, ``timeout``
or ``memory`` in the stored problem) and the worker goes on. A job whose worker died
(lease expired) is claimed again, once; then it is aborted with the reason. Workers poll
at least once per lease period, so an expired lease is picked up within one.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import sessionmaker

from graphs.collector import collector_paused
from schemas.errors import InvalidTopology, LoomError
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.jobs.kinds.match import run_match
from service.jobs.kinds.sample_match import run_sample_match
from service.jobs.kinds.scene import run_scene
from service.jobs.request_ids import current_request_id
from service.jobs.requests import MatchRequest, SampleMatchRequest, SceneRequest
from service.jobs.sandbox import JobLimitError, Sandbox, shared_sandbox
from service.store import storage
from service.store.db import EncodedJSON, Job, utcnow

__all__ = ["WORKS", "Work", "WorkerPool", "problem_of", "run_encoded"]

log = logging.getLogger("loom.jobs")

#: What a job kind's work gets and gives: (design document or {}, stored request,
#: input files by name) → (result content, overlay PNG or None).
Work = Callable[
    [dict[str, Any], dict[str, Any], dict[str, bytes]], tuple[dict[str, Any], bytes | None]
]

#: Job kind → the function that does it. A kind absent here (``instances``) runs only
#: inside its request (see :mod:`service.jobs.inline`); a worker that finds one fails it
#: clearly.
WORKS: dict[str, Work] = {
    MatchRequest.KIND: run_match,
    SampleMatchRequest.KIND: run_sample_match,
    SceneRequest.KIND: run_scene,
}


def run_encoded(
    work: Work,
    document: str | dict[str, Any],
    request: dict[str, Any],
    files: dict[str, bytes],
) -> tuple[EncodedJSON, dict[str, Any], bytes | None]:
    """``work`` as a job's child runs it: the design decoded here and the result encoded here.

    Decoding a 100,000-segment design or encoding a 20,000-leaf match report is one call of
    a few hundred milliseconds that holds the interpreter; in the service process nothing
    (``/healthz`` included) would answer meanwhile. ``document`` is the stored JSON text
    (``""`` or ``{}``: no design), checked against the schema before the work sees it.
    Returns the content as JSON text, its ``timings_ms`` (for the metrics) and the overlay.
    """
    if isinstance(document, str):
        document = json.loads(document) if document else {}
    if document:
        validate_as(HarnessTopology, document, InvalidTopology)
    content, overlay = work(document, request, files)
    return EncodedJSON(json.dumps(content)), content.get("timings_ms") or {}, overlay


def problem_of(exc: Exception, *, request_id: str | None = None) -> dict[str, Any]:
    """The problem+json body a failed job keeps: what the client may see, never a
    traceback or a server path; ``request_id`` (the request that made the job, or
    the current one) ties it to the service's logs."""
    request_id = request_id or current_request_id()
    if isinstance(exc, LoomError):
        problem: dict[str, Any] = {
            "type": "about:blank",
            "title": exc.title,
            "status": exc.status,
            "detail": str(exc),
            "errors": [{"pointer": f, "message": m} for f, m in exc.problems],
        }
        if isinstance(exc, JobLimitError):
            problem["kind"] = exc.kind
    else:
        problem = {
            "type": "about:blank",
            "title": "Internal error",
            "status": 500,
            "detail": "the work failed on an internal error; the service's log has the "
            "details under this request id" + ("" if request_id else " (none: see the job id)"),
        }
    if request_id is not None:
        problem["request_id"] = request_id
    return problem


class _NotRerunnable(LoomError):
    """A job whose input only its request had."""

    status = 410
    title = "Job cannot be re-run"


class WorkerPool:
    """``n`` worker threads sharing one store; woken on submit, polling otherwise."""

    def __init__(
        self,
        sessions: sessionmaker,
        *,
        workers: int,
        lease_s: float,
        documents: Callable[[Job], str | dict[str, Any]],
        poll_s: float = 0.5,
        observe: Callable[[str, float, dict[str, Any]], None] | None = None,
        sandbox: Sandbox | None = None,
    ) -> None:
        self.sessions = sessions
        self.lease_s = lease_s
        self.documents = documents
        self.poll_s = min(poll_s, lease_s)  # an expired lease is seen within one period
        self.sandbox = sandbox or shared_sandbox()
        self.observe = observe
        self.owner_prefix = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._loop, args=(i,), name=f"loom-worker-{i}", daemon=True)
            for i in range(workers)
        ]

    def start(self) -> None:
        """Start the workers, and a child process for their first job (in the background:
        the first child starts the sandbox's fork server, which takes seconds)."""
        threading.Thread(target=self.sandbox.warm, name="loom-sandbox-warm", daemon=True).start()
        for thread in self._threads:
            thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self._wake.set()
        for thread in self._threads:
            thread.join(timeout)

    def notify(self) -> None:
        """A job was committed: wake a worker now rather than at the next poll."""
        self._wake.set()

    def _loop(self, index: int) -> None:
        owner = f"{self.owner_prefix}:{index}"
        while not self._stop.is_set():
            try:
                ran = self._run_one(owner)
            except Exception:  # the store is unreachable: wait and retry, never die
                log.exception("worker %s could not claim a job", owner)
                ran = False
            if not ran:
                self._wake.wait(self.poll_s)
                self._wake.clear()

    def _run_one(self, owner: str) -> bool:
        with self.sessions() as session:
            job = storage.claim_job(session=session, owner=owner, lease_s=self.lease_s)
        if job is None:
            return False
        stop_renewing = threading.Event()
        renewer = threading.Thread(
            target=self._renew, args=(job.id, owner, stop_renewing), daemon=True
        )
        renewer.start()
        try:
            started = utcnow()
            clock = time.perf_counter()
            work = WORKS.get(job.kind)
            if work is None:  # a request's own job (its images were not kept): cannot re-run
                raise _NotRerunnable(
                    f"the request that ran this {job.kind} job stopped before it finished, and "
                    "its input was not kept; send it again"
                )
            with self.sessions() as session:
                files = storage.job_files(session=session, job_id=job.id)
            with collector_paused():  # a large result is millions of objects: see graphs.collector
                document = self.documents(job)
                content, timings, overlay = self.sandbox.run(
                    run_encoded, work, document, job.request, files
                )
            if self.observe is not None:
                self.observe(job.kind, time.perf_counter() - clock, {"timings_ms": timings})
            with self.sessions() as session, collector_paused():
                storage.store_completed(
                    session=session,
                    job=job,
                    owner=owner,
                    content=content,
                    started_at=job.started_at or started,
                    finished_at=utcnow(),
                    overlay_png=overlay,
                )
        except Exception as exc:
            if not isinstance(exc, LoomError):
                log.exception("job %s failed", job.id)
            with self.sessions() as session:
                storage.finish_job(
                    session=session,
                    job_id=job.id,
                    owner=owner,
                    state="failed",
                    error=problem_of(exc, request_id=job.request_id),
                )
        finally:
            stop_renewing.set()
            renewer.join()
        return True

    def _renew(self, job_id: str, owner: str, stop: threading.Event) -> None:
        while not stop.wait(self.lease_s / 3):
            try:
                with self.sessions() as session:
                    if not storage.renew_lease(
                        session=session, job_id=job_id, owner=owner, lease_s=self.lease_s
                    ):
                        return
            except Exception:
                log.exception("could not renew the lease of job %s", job_id)
