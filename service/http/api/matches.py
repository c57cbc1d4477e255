"""Match requests: which observed segment is which design segment (sync or as a job)."""

from __future__ import annotations

import time
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.datastructures import UploadFile

from graphs.json_input import decode_json
from graphs.observed import build_observed
from graphs.topology import build_topology
from schemas.errors import InvalidGraph, MalformedGraph
from schemas.graph import ObservedGraphSpec
from schemas.service import STATE_CODES, JobState, ResultPublic
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service.http.api.common import ERRORS, MAX_INT, read_body, result_public
from service.http.deps import PoolDep, SessionDep, SettingsDep, TenantDep
from service.jobs.inline import run_inline
from service.jobs.kinds.match import match_size, run_match
from service.jobs.kinds.sample_match import PARTS, MissingPart, run_sample_match
from service.store import storage
from service.store.db import Job, Result

__all__ = ["router"]

router = APIRouter(tags=["matches"], responses=ERRORS)


class JobAccepted(BaseModel):
    """202: the job is committed; poll ``Location`` (``/v1/jobs/{job_id}``)."""

    job_id: str
    state: JobState
    state_code: int
    location: str


_SAMPLE_FORM = {
    "type": "object",
    "description": "A stereo sample (with `disparity`) or one RGB image; see docs/STEREO.md",
    "properties": {
        "image": {"type": "string", "format": "binary"},
        "disparity": {
            "type": "string",
            "format": "binary",
            "description": "float32 TIFF (0/NaN invalid) or 16-bit PNG (calibration's scale)",
        },
        "calibration": {
            "type": "string",
            "description": "JSON {width, height, fx, fy, cx, cy, baseline_m}; or station_id",
        },
        "background": {"type": "string", "format": "binary"},
        "mask": {"type": "string", "format": "binary"},
        "mask_source": {"type": "string", "enum": ["given", "background", "color"]},
        "part_id": {"type": "string", "maxLength": 200},
        "measurement_id": {"type": "string", "maxLength": 200},
    },
    "required": ["image"],
}
_GRAPH_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": ObservedGraphSpec.model_json_schema(by_alias=True)},
            "multipart/form-data": {"schema": _SAMPLE_FORM},
        },
    }
}
_FORM_TEXT = ("calibration", "mask_source", "part_id", "measurement_id")


async def _sample_form(request: Request) -> tuple[dict[str, bytes], dict[str, str]]:
    """Files and text fields of a sample upload (text fields may come as files too)."""
    form = await request.form()
    files: dict[str, bytes] = {}
    text: dict[str, str] = {}
    for key, value in form.multi_items():
        if key not in (*PARTS, *_FORM_TEXT):
            raise MissingPart(
                f"unknown form field {key!r}; expected some of {', '.join((*PARTS, *_FORM_TEXT))}",
                field=key,
                location="form",
            )
        raw = await value.read() if isinstance(value, UploadFile) else value.encode()
        if key in PARTS:
            files[key] = raw
        else:
            text[key] = raw.decode("utf-8", errors="replace")
    if "calibration" in text:
        files["calibration"] = text.pop("calibration").encode()
    for key in ("part_id", "measurement_id"):
        if len(text.get(key, "")) > 200:
            raise MissingPart(f"{key} is longer than 200 characters", field=key, location="form")
    return files, text


def _wants_async(prefer: str | None) -> bool:
    return prefer is not None and any(
        p.strip().lower() == "respond-async" for p in prefer.split(",")
    )


@router.post(
    "/topologies/{topology_id}/matches",
    response_model=ResultPublic,
    summary="Match an observed graph against a design (200, or 202 with a job)",
    responses={202: {"model": JobAccepted, "description": "Accepted as a job"}},
    openapi_extra=_GRAPH_BODY,
)
async def create_match(
    topology_id: str,
    request: Request,
    response: Response,
    session: SessionDep,
    settings: SettingsDep,
    pool: PoolDep,
    tenant: TenantDep,
    part_id: Annotated[str | None, Query(max_length=200)] = None,
    measurement_id: Annotated[str | None, Query(max_length=200)] = None,
    k: Annotated[int, Query(ge=0, le=50, description="alternatives to rank")] = 3,
    view: Literal["auto", "full", "partial"] = "auto",
    max_hidden: Annotated[int, Query(ge=0, le=10)] = 2,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
    station_id: Annotated[
        str | None, Query(max_length=36, description="the camera station (recorded)")
    ] = None,
    prefer: Annotated[str | None, Header()] = None,
) -> Any:
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media == "multipart/form-data":
        files, text = await _sample_form(request)
        query = {"k": k, "view": view, "max_hidden": max_hidden, "version": version}
        ids = {
            "part_id": text.get("part_id", part_id),
            "measurement_id": text.get("measurement_id", measurement_id),
            "station_id": station_id,
        }
        status, outcome = await run_in_threadpool(
            _sample_match,
            session=session,
            settings=settings,
            pool=pool,
            tenant=tenant,
            topology_id=topology_id,
            files=files,
            mask_source=text.get("mask_source"),
            query=query,
            ids=ids,
            wants_async=_wants_async(prefer),
            metrics=request.app.state.metrics,
        )
        return _answer(status, outcome, response)
    body = await read_body(request, accepted=("application/json", "multipart/form-data"))
    metrics = request.app.state.metrics

    def work() -> tuple[int, Any]:
        data = decode_json(body, error=MalformedGraph)
        spec = validate_as(ObservedGraphSpec, data, InvalidGraph)
        build_observed(spec)  # structural errors now, not in a job
        _, row = storage.get_version(
            session=session, tenant=tenant, topology_id=topology_id, version=version
        )
        build_topology(HarnessTopology.model_validate(row.document))  # a cycle: 422 now
        station_version = None
        if station_id is not None:
            _, station_row = storage.get_station_version(
                session=session, tenant=tenant, station_id=station_id
            )
            station_version = station_row.version
        job_request = {
            "graph": spec.model_dump(by_alias=True, exclude_none=True),
            "k": k,
            "view": view,
            "max_hidden": max_hidden,
        }
        common = {
            "session": session,
            "tenant": tenant,
            "kind": "match",
            "request": job_request,
            "topology_id": topology_id,
            "topology_version": row.version,
            "part_id": part_id,
            "measurement_id": measurement_id,
            "station_id": station_id,
            "station_version": station_version,
        }
        size = match_size(row.document, job_request["graph"])
        if _wants_async(prefer) or size > settings.async_threshold:
            job = storage.create_job(**common)
            pool.notify()
            return 202, job
        return _run_now(common, row.document, settings.request_timeout_s, metrics)

    status, outcome = await run_in_threadpool(work)
    return _answer(status, outcome, response)


def _answer(status: int, outcome: Any, response: Response) -> Any:
    if status == 202:
        location = f"/v1/jobs/{outcome.id}"
        accepted = JobAccepted(
            job_id=outcome.id,
            state=JobState.PROCESSING,
            state_code=STATE_CODES["processing"],
            location=location,
        )
        return JSONResponse(
            accepted.model_dump(mode="json"), status_code=202, headers={"Location": location}
        )
    response.headers["Location"] = f"/v1/results/{outcome.id}"
    return result_public(outcome)


def _sample_match(
    *,
    session: Any,
    settings: Any,
    pool: Any,
    tenant: str,
    topology_id: str,
    files: dict[str, bytes],
    mask_source: str | None,
    query: dict[str, Any],
    ids: dict[str, str | None],
    wants_async: bool,
    metrics: Any,
) -> tuple[int, Any]:
    """A stereo sample or an image: checked now, run now (small) or as a job (202)."""
    _, row = storage.get_version(
        session=session, tenant=tenant, topology_id=topology_id, version=query["version"]
    )
    build_topology(HarnessTopology.model_validate(row.document))  # a cycle: 422 now
    job_request: dict[str, Any] = {
        "k": query["k"],
        "view": query["view"],
        "max_hidden": query["max_hidden"],
        "mask_source": mask_source,
    }
    station_version = None
    if ids["station_id"] is not None:
        _, station = storage.get_station_version(
            session=session, tenant=tenant, station_id=ids["station_id"]
        )
        station_version = station.version
        job_request["calibration"] = station.calibration
        job_request["mask_source"] = mask_source or station.mask_source
        if station.background_png is not None and "background" not in files:
            files = {**files, "background": station.background_png}
    if job_request["mask_source"] not in (None, "given", "background", "color"):
        raise MissingPart(
            f"mask_source must be given, background or color, got {job_request['mask_source']!r}",
            field="mask_source",
            location="form",
        )
    common = {
        "session": session,
        "tenant": tenant,
        "kind": "sample_match",
        "request": job_request,
        "topology_id": topology_id,
        "topology_version": row.version,
        "part_id": ids["part_id"],
        "measurement_id": ids["measurement_id"],
        "station_id": ids["station_id"],
        "station_version": station_version,
        "files": files,
    }
    if wants_async:
        job = storage.create_job(**common)
        pool.notify()
        return 202, job

    def work(job: Job) -> tuple[dict[str, Any], bytes | None]:
        clock = time.perf_counter()
        content, overlay = run_sample_match(row.document, job.request, files)
        metrics.observe_work("sample_match", time.perf_counter() - clock, content)
        return content, overlay

    fields = {k: v for k, v in common.items() if k != "session"}
    outcome = run_inline(
        session=session, job_fields=fields, lease_s=settings.request_timeout_s, work=work
    )
    return (200, outcome) if isinstance(outcome, Result) else (202, outcome)


def _run_now(
    common: dict[str, Any], document: dict[str, Any], timeout_s: float, metrics: Any
) -> tuple[int, Any]:
    """Run a small match in the request (see :mod:`service.jobs.inline`); 202 if it outlived
    its lease of ``LOOM_REQUEST_TIMEOUT_S`` and a worker has it now."""

    def work(job: Job) -> tuple[dict[str, Any], None]:
        with metrics.match_seconds.time():
            return run_match(document, job.request)

    fields = {k: v for k, v in common.items() if k != "session"}
    outcome = run_inline(session=common["session"], job_fields=fields, lease_s=timeout_s, work=work)
    return (200, outcome) if isinstance(outcome, Result) else (202, outcome)
