"""Match requests: which observed segment is which design segment (sync or as a job)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from graphs.json_input import decode_json
from graphs.observed import build_observed
from graphs.topology import build_topology
from schemas.errors import InvalidGraph, MalformedGraph
from schemas.graph import ObservedGraphSpec
from schemas.service import STATE_CODES, JobState, ResultPublic
from schemas.topology import HarnessTopology
from schemas.validation import validate_as
from service import storage
from service.api.common import ERRORS, MAX_INT, read_body, result_public
from service.db import Job, Result
from service.deps import PoolDep, SessionDep, SettingsDep, TenantDep
from service.inline import run_inline
from service.work import match_size, run_match

__all__ = ["router"]

router = APIRouter(tags=["matches"], responses=ERRORS)


class JobAccepted(BaseModel):
    """202: the job is committed; poll ``Location`` (``/v1/jobs/{job_id}``)."""

    job_id: str
    state: JobState
    state_code: int
    location: str


_GRAPH_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": ObservedGraphSpec.model_json_schema(by_alias=True)}
        },
    }
}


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
    body = await read_body(request, accepted=("application/json",))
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


def _run_now(
    common: dict[str, Any], document: dict[str, Any], timeout_s: float, metrics: Any
) -> tuple[int, Any]:
    """Run a small match in the request (see :mod:`service.inline`); 202 if it outlived
    its lease of ``LOOM_REQUEST_TIMEOUT_S`` and a worker has it now."""

    def work(job: Job) -> tuple[dict[str, Any], None]:
        with metrics.match_seconds.time():
            return run_match(document, job.request)

    fields = {k: v for k, v in common.items() if k != "session"}
    outcome = run_inline(session=common["session"], job_fields=fields, lease_s=timeout_s, work=work)
    return (200, outcome) if isinstance(outcome, Result) else (202, outcome)
