"""``POST /v1/topologies/{id}/matches``: which observed segment is which design segment.

The body is an observed graph (JSON) or what a station sends (multipart: a stereo sample or
one image). The route parses, hands the work to :mod:`service.jobs.submit` (run now, or
queued as a job) and answers: 200 with the result, or 202 with the job to poll.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Annotated, Any

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.datastructures import UploadFile

from schemas.graph import ObservedGraphSpec
from schemas.service import STATE_CODES, JobState, ResultPublic
from service.http.api.common import (
    ERRORS,
    LABEL_MAX,
    MAX_INT,
    check_label_lengths,
    media_type,
    read_body,
    result_public,
)
from service.http.deps import PoolDep, SessionDep, SettingsDep, TenantDep
from service.http.offload import off_loop
from service.jobs.kinds.sample_match import PARTS, MissingPart
from service.jobs.requests import MAX_HIDDEN, SAMPLE_MASK_SOURCES, K, MatchOptions, View
from service.jobs.submit import (
    Caller,
    Labels,
    MatchSubmission,
    Runner,
    submit_match,
    submit_sample_match,
)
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
        "mask_source": {"type": "string", "enum": list(SAMPLE_MASK_SOURCES)},
        "model": {
            "type": "string",
            "format": "binary",
            "description": "an ONNX cable segmenter for mask_source=model (default: Loom's own)",
        },
        "part_id": {"type": "string", "maxLength": LABEL_MAX},
        "measurement_id": {"type": "string", "maxLength": LABEL_MAX},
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
    check_label_lengths(text, MissingPart)
    return files, text


def _wants_async(prefer: str | None) -> bool:
    """Whether the ``Prefer`` header asks for ``respond-async`` (RFC 7240)."""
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
    part_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    measurement_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    k: Annotated[int, Query(ge=K.low, le=K.high, description="alternatives to rank")] = K.default,
    view: View = "auto",
    max_hidden: Annotated[int, Query(ge=MAX_HIDDEN.low, le=MAX_HIDDEN.high)] = MAX_HIDDEN.default,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
    station_id: Annotated[
        str | None, Query(max_length=36, description="the camera station (recorded)")
    ] = None,
    prefer: Annotated[str | None, Header()] = None,
) -> Any:
    submit: Callable[..., Result | Job]
    if media_type(request) == "multipart/form-data":
        files, text = await _sample_form(request)
        part_id = text.get("part_id", part_id)
        measurement_id = text.get("measurement_id", measurement_id)
        submit = partial(submit_sample_match, files=files, mask_source=text.get("mask_source"))
    else:
        body = await read_body(request, accepted=("application/json", "multipart/form-data"))
        submit = partial(submit_match, body=body)
    asked = MatchSubmission(
        topology_id=topology_id,
        version=version,
        labels=Labels(part_id, measurement_id, station_id),
        options=MatchOptions(k=k, view=view, max_hidden=max_hidden),
        wants_async=_wants_async(prefer),
    )
    runner = Runner(pool, settings, request.app.state.metrics)
    outcome = await off_loop(submit, Caller(session, tenant), runner, asked)
    return _answer(outcome, response)


def _answer(outcome: Result | Job, response: Response) -> Any:
    """200 with the result (``Location`` its URL), or 202 with the job to poll."""
    if isinstance(outcome, Job):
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
