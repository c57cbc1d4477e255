"""What the job routes do once HTTP is parsed: check the request now, then run it or queue it.

The routes of :mod:`service.http.api` read the body and answer; the work between — refusing
what would only fail later in a job (a bad graph, a design with a cycle, routes that do not
validate: 4xx now, naming the field), building the :class:`~service.store.db.JobSpec`, and
choosing how it runs — is here, so it reads without FastAPI and runs the same from a test.
Small work runs inside its request as a job the request holds the lease of
(:mod:`service.jobs.inline`), so a result is kept either way; large work, or what the client
asked to get asynchronously (``Prefer: respond-async``), is committed for the workers
(:mod:`service.jobs.pool`) and answered 202. Every function here blocks on the store: the
routes call them in a worker thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

from prometheus_client import Histogram
from sqlalchemy.orm import Session

from graphs.json_input import decode_json
from graphs.observed import build_observed
from graphs.topology import build_topology
from schemas.errors import InvalidGraph, MalformedGraph
from schemas.graph import ObservedGraphSpec
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.jobs.inline import run_inline
from service.jobs.kinds.instances import run_instances
from service.jobs.kinds.masks import MODEL_PART
from service.jobs.kinds.match import check_segments, match_size, run_match
from service.jobs.kinds.sample_match import IMAGE_PARTS, MissingPart, run_sample_match
from service.jobs.kinds.scene import SceneInputError, designed_routes
from service.jobs.kinds.uploads import check_sizes, image_limit
from service.jobs.pool import WorkerPool
from service.jobs.request_ids import current_request_id
from service.jobs.requests import (
    SAMPLE_MASK_SOURCES,
    SEGMENT_BRANCHED,
    Branched,
    InstancesRequest,
    MatchOptions,
    MatchRequest,
    SampleMatchRequest,
    SceneRequest,
)
from service.jobs.sandbox import in_child
from service.settings import Settings
from service.store import storage
from service.store.db import Job, JobSpec, Result, StationVersion, TopologyVersion

__all__ = [
    "INSTANCES_LEASE_S",
    "Caller",
    "Labels",
    "MatchSubmission",
    "Runner",
    "WorkMetrics",
    "submit_instances",
    "submit_match",
    "submit_sample_match",
    "submit_scene",
]

#: How long an instances request holds its own job: it cannot be re-run by a worker, so
#: the lease runs out only if the request stalled.
INSTANCES_LEASE_S = 3600


class WorkMetrics(Protocol):
    """What inline work reports to (:class:`service.http.middleware.observability.Metrics`)."""

    match_seconds: Histogram

    def observe_work(self, kind: str, seconds: float, content: dict[str, Any]) -> None:
        """Record one finished piece of work of ``kind``."""


@dataclass(frozen=True, slots=True)
class Caller:
    """Who asks: the store session of the request and the caller's tenant."""

    session: Session
    tenant: str


@dataclass(frozen=True, slots=True)
class Runner:
    """How a match runs: inline or queued (``settings``), and what it reports to."""

    pool: WorkerPool  # woken when a job is queued
    settings: Settings  # ``async_threshold``, ``request_timeout_s`` (the inline lease)
    metrics: WorkMetrics


@dataclass(frozen=True, slots=True)
class Labels:
    """What the caller names the work by; recorded on the job and its result."""

    part_id: str | None = None
    measurement_id: str | None = None
    station_id: str | None = None  # the camera station (its version is recorded too)


@dataclass(frozen=True, slots=True)
class MatchSubmission:
    """A match asked for: against which design version, named how, with which options."""

    topology_id: str
    version: int | None  # None: the latest
    labels: Labels
    options: MatchOptions
    wants_async: bool  # ``Prefer: respond-async``: queue it whatever its size


def submit_match(
    caller: Caller, runner: Runner, asked: MatchSubmission, *, body: bytes
) -> Result | Job:
    """An observed graph (JSON ``body``) against a design: the result, or the queued job.

    Queued when the caller asked for it or the work (design + observed segments) is above
    ``LOOM_ASYNC_THRESHOLD``; else run now, and the job if it outlived its lease.
    """
    spec = validate_as(ObservedGraphSpec, decode_json(body, error=MalformedGraph), InvalidGraph)
    check_segments(runner.settings.max_segments, observed=len(spec.segments))
    build_observed(spec)  # structural errors now, not in a job
    row = _design(caller, asked)
    check_segments(runner.settings.max_segments, design=len(row.document.get("segments", [])))
    station = _station(caller, asked.labels.station_id)
    graph = spec.model_dump(by_alias=True, exclude_none=True)
    request = MatchRequest(graph=graph, options=asked.options)
    job_spec = _job_spec(caller, asked, row, station, request.KIND, request.to_json())
    size = match_size(row.document, request.graph)
    if asked.wants_async or size > runner.settings.async_threshold:
        return _queue(caller, runner.pool, job_spec)

    def work(job: Job) -> tuple[dict[str, Any], bytes | None]:
        with runner.metrics.match_seconds.time():
            return in_child(run_match, row.document, job.request)

    return _run_now(caller, runner, job_spec, work)


def submit_sample_match(
    caller: Caller,
    runner: Runner,
    asked: MatchSubmission,
    *,
    files: dict[str, bytes],
    mask_source: str | None,
) -> Result | Job:
    """A stereo sample or an image (``files``) against a design: the result, or the job.

    A named station gives its calibration, its mask source (unless one is sent) and its
    background (unless one is sent). Queued only when the caller asked for it.
    """
    row = _design(caller, asked)
    check_segments(runner.settings.max_segments, design=len(row.document.get("segments", [])))
    if mask_source is None and MODEL_PART in files and "mask" not in files:
        mask_source = "model"  # a segmenter sent is meant to be used, whatever the station's
    request = SampleMatchRequest(options=asked.options, mask_source=mask_source)
    station = _station(caller, asked.labels.station_id)
    if station is not None:
        request = replace(
            request,
            calibration=station.calibration,
            mask_source=mask_source or station.mask_source,
        )
        if station.background_png is not None and "background" not in files:
            files = {**files, "background": station.background_png}
    check_sizes(files, IMAGE_PARTS, max_pixels=runner.settings.max_pixels)  # before a job
    if request.mask_source not in (None, *SAMPLE_MASK_SOURCES):
        raise MissingPart(
            f"mask_source must be one of {', '.join(SAMPLE_MASK_SOURCES)}, "
            f"got {request.mask_source!r}",
            field="mask_source",
            location="form",
        )
    job_spec = _job_spec(caller, asked, row, station, request.KIND, request.to_json(), files)
    if asked.wants_async:
        return _queue(caller, runner.pool, job_spec)

    def work(job: Job) -> tuple[dict[str, Any], bytes | None]:
        clock = time.perf_counter()
        content, overlay = in_child(run_sample_match, row.document, job.request, files)
        runner.metrics.observe_work(request.KIND, time.perf_counter() - clock, content)
        return content, overlay

    return _run_now(caller, runner, job_spec, work)


def submit_scene(
    caller: Caller,
    pool: WorkerPool,
    *,
    topology_id: str | None,
    version: int | None,
    labels: Labels,
    request: SceneRequest,
    files: dict[str, bytes],
) -> Job:
    """Queue a scene job (always a job: it is minutes of work); its designed routes, sent
    or the design's, are checked now."""
    topology_version = None
    document: dict[str, Any] = {}
    if topology_id is not None:
        _, row = storage.get_version(
            session=caller.session, tenant=caller.tenant, topology_id=topology_id, version=version
        )
        topology_version, document = row.version, row.document
    limit = image_limit(None)
    for view in request.views:  # a pixel bomb is refused now, not in the job
        for key, part in ((view.image, "image"), (view.mask, "mask")):
            if key:
                sent = {part: files.get(key, b"")}
                check_sizes(sent, (part,), max_pixels=limit, prefix=f"{view.name}.")
    stored = request.to_json()
    routes = designed_routes(document, request)  # bad routes: 422 now, not in the job
    if request.surface == "ribbon" and not routes:
        raise SceneInputError(
            "surface 'ribbon' needs designed routes: send 'routes' or a topology_id whose "
            "design carries them",
            field="surface",
            location="form",
        )
    spec = JobSpec(
        tenant=caller.tenant,
        kind=request.KIND,
        request=stored,
        topology_id=topology_id,
        topology_version=topology_version,
        part_id=labels.part_id,
        measurement_id=labels.measurement_id,
        files=files,
    )
    return _queue(caller, pool, spec)


def submit_instances(
    caller: Caller,
    *,
    labels: Labels,
    branched: Branched,
    files: dict[str, bytes],
    mask_source: str | None,
) -> Result | Job:
    """Segment one image now, as a job this request holds for :data:`INSTANCES_LEASE_S`;
    the result (or the job, only if the request stalled that long).

    ``branched`` is one of :data:`~service.jobs.requests.BRANCHED` (``auto``: the instance
    method decides at each junction).
    """
    request = InstancesRequest(branched=SEGMENT_BRANCHED[branched])
    spec = JobSpec(
        tenant=caller.tenant,
        kind=request.KIND,
        request=request.to_json(),
        part_id=labels.part_id,
        measurement_id=labels.measurement_id,
    )
    return run_inline(
        session=caller.session,
        spec=spec,
        lease_s=INSTANCES_LEASE_S,
        work=lambda job: in_child(run_instances, files, mask_source, branched=request.branched),
    )


def _design(caller: Caller, asked: MatchSubmission) -> TopologyVersion:
    """The design version matched against; a design with a cycle is refused now (422)."""
    _, row = storage.get_version(
        session=caller.session,
        tenant=caller.tenant,
        topology_id=asked.topology_id,
        version=asked.version,
    )
    build_topology(HarnessTopology.model_validate(row.document))  # a cycle: 422 now
    return row


def _station(caller: Caller, station_id: str | None) -> StationVersion | None:
    """The latest version of the named station, or None when none is named."""
    if station_id is None:
        return None
    _, row = storage.get_station_version(
        session=caller.session, tenant=caller.tenant, station_id=station_id
    )
    return row


def _job_spec(
    caller: Caller,
    asked: MatchSubmission,
    row: TopologyVersion,
    station: StationVersion | None,
    kind: str,
    request: dict[str, Any],
    files: dict[str, bytes] | None = None,
) -> JobSpec:
    """The job of a match against the design version ``row`` (and ``station``'s version)."""
    return JobSpec(
        tenant=caller.tenant,
        kind=kind,
        request=request,
        topology_id=asked.topology_id,
        topology_version=row.version,
        part_id=asked.labels.part_id,
        measurement_id=asked.labels.measurement_id,
        station_id=asked.labels.station_id,
        station_version=None if station is None else station.version,
        files=files,
    )


def _queue(caller: Caller, pool: WorkerPool, spec: JobSpec) -> Job:
    """Commit the job for the workers and wake one."""
    spec = replace(spec, request_id=current_request_id())
    job = storage.create_job(session=caller.session, spec=spec)
    pool.notify()
    return job


def _run_now(
    caller: Caller,
    runner: Runner,
    spec: JobSpec,
    work: Callable[[Job], tuple[dict[str, Any], bytes | None]],
) -> Result | Job:
    """Run ``work`` in the request (see :mod:`service.jobs.inline`); the job if it outlived
    its lease of ``LOOM_REQUEST_TIMEOUT_S`` and a worker has it now."""
    return run_inline(
        session=caller.session, spec=spec, lease_s=runner.settings.request_timeout_s, work=work
    )
