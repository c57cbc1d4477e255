"""``POST /v1/instances``: one image (+ mask) → DLO instances, kept as a result with an overlay.

The route reads the multipart form and answers; the segmentation is the ``instances`` job
kind (:mod:`service.jobs.kinds.instances`), run inside this request by
:func:`service.jobs.submit.submit_instances`.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from starlette.datastructures import UploadFile

from schemas.errors import LoomError
from schemas.service import ResultPublic
from service.http.api.common import (
    ERRORS,
    LABEL_MAX,
    UnsupportedMediaType,
    media_type,
    result_public,
)
from service.http.deps import SessionDep, SettingsDep, TenantDep
from service.http.offload import off_loop
from service.jobs.kinds.uploads import check_sizes
from service.jobs.submit import Caller, Labels, submit_instances
from service.store.db import Result

__all__ = ["router"]

router = APIRouter(tags=["instances"], responses=ERRORS)

_FILES = ("image", "mask", "background")

_IMAGES = "image/png, image/jpeg, image/tiff"
_FORM = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {
                        "image": {"type": "string", "format": "binary"},
                        "mask": {"type": "string", "format": "binary"},
                        "mask_source": {"type": "string", "enum": ["given", "color", "background"]},
                        "background": {"type": "string", "format": "binary"},
                    },
                    "required": ["image"],
                },
                "encoding": {f: {"contentType": _IMAGES} for f in ("image", "background")},
            }
        },
    }
}


async def _files(request: Request) -> tuple[dict[str, bytes], str | None]:
    """The form's files (``image``, ``mask``, ``background``) and its ``mask_source``."""
    media = media_type(request)
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"content type {media or 'none'!r} is not accepted; send multipart/form-data with "
            "the file 'image' (and 'mask' or 'background')",
            field="content-type",
            location="header",
        )
    form = await request.form()
    files: dict[str, bytes] = {}
    for key in _FILES:
        value = form.get(key)
        if isinstance(value, UploadFile):
            files[key] = await value.read()
    source = form.get("mask_source")
    return files, source if isinstance(source, str) else None


@router.post(
    "/instances",
    response_model=ResultPublic,
    summary="One image (+ mask) → DLO instance routes; the result has an overlay_url",
    openapi_extra=_FORM,
)
async def create_instances(
    request: Request,
    response: Response,
    session: SessionDep,
    tenant: TenantDep,
    settings: SettingsDep,
    part_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    measurement_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    branched: bool = True,
) -> Any:
    files, mask_source = await _files(request)
    # the declared sizes, before a job is made or anything decoded (413 naming the part)
    check_sizes(files, _FILES, max_pixels=settings.max_pixels)
    result = await off_loop(
        submit_instances,
        Caller(session, tenant),
        labels=Labels(part_id, measurement_id),
        branched=branched,
        files=files,
        mask_source=mask_source,
    )
    if not isinstance(result, Result):  # held for an hour: only if this request stalled
        raise LoomError(f"the request outlived its lease; see /v1/jobs/{result.id}", field="id")
    response.headers["Location"] = f"/v1/results/{result.id}"
    return result_public(result)
