"""``POST /v1/instances``: one image (+ mask) → DLO instances, kept as a result with an overlay.

The route reads the multipart form and answers; the segmentation is the ``instances`` job
kind (:mod:`service.jobs.kinds.instances`), run inside this request by
:func:`service.jobs.submit.submit_instances`.
"""

from __future__ import annotations

from typing import Annotated, Any, cast

from fastapi import APIRouter, Query, Request, Response
from pydantic import PlainValidator, WithJsonSchema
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
from service.jobs.kinds.masks import MODEL_PART
from service.jobs.kinds.uploads import check_sizes
from service.jobs.requests import BRANCHED, Branched
from service.jobs.submit import Caller, Labels, submit_instances
from service.store.db import Result

__all__ = ["router"]

router = APIRouter(tags=["instances"], responses=ERRORS)

#: The image parts, measured from their headers before anything is decoded.
_IMAGES_SENT = ("image", "mask", "background")
#: Every file part: the images and ``model``, an ONNX cable segmenter (``mask_source=model``).
_FILES = (*_IMAGES_SENT, MODEL_PART)
_MASK_SOURCES = ["given", "color", "background", "model"]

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
                        "mask_source": {"type": "string", "enum": _MASK_SOURCES},
                        "background": {"type": "string", "format": "binary"},
                        "model": {
                            "type": "string",
                            "format": "binary",
                            "description": "an ONNX cable segmenter for mask_source=model "
                            "(default: the one Loom ships)",
                        },
                    },
                    "required": ["image"],
                },
                "encoding": {f: {"contentType": _IMAGES} for f in ("image", "background")},
            }
        },
    }
}


_TRUE = frozenset({"true", "1", "on", "t", "y"})  # what the boolean parameter took before
_FALSE = frozenset({"false", "0", "off", "f", "n"})


def _branched(value: object) -> Branched:
    """``branched`` as asked; a boolean (the parameter's type before ``auto``) as yes / no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    text = str(value).strip().lower()
    if text in BRANCHED:
        return cast(Branched, text)
    if text in _TRUE | _FALSE:
        return "yes" if text in _TRUE else "no"
    raise ValueError(f"expected auto, yes or no (or true / false), got {value!r}")


#: The ``branched`` query parameter: one message and the parameter's own name when it is bad.
_BranchedQuery = Annotated[
    Branched,
    PlainValidator(_branched),
    WithJsonSchema({"anyOf": [{"type": "string", "enum": list(BRANCHED)}, {"type": "boolean"}]}),
]


async def _files(request: Request) -> tuple[dict[str, bytes], str | None]:
    """The form's files (``image``, ``mask``, ``background``, ``model``) and its
    ``mask_source``."""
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
    branched: Annotated[
        _BranchedQuery,
        Query(
            description="auto: decided at each junction (crossing or bifurcation); yes / no: "
            "the whole image is / is not a branched harness (true / false are read as yes / no)"
        ),
    ] = "auto",
) -> Any:
    files, mask_source = await _files(request)
    # the declared sizes, before a job is made or anything decoded (413 naming the part)
    check_sizes(files, _IMAGES_SENT, max_pixels=settings.max_pixels)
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
