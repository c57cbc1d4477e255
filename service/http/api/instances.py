"""One image (+ mask) → DLO instances (CVF-DLO), kept as a result with a PNG overlay."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from schemas.errors import LoomError
from schemas.service import ResultPublic
from service.http.api.common import ERRORS, UnsupportedMediaType, result_public
from service.http.deps import SessionDep, TenantDep
from service.jobs.inline import run_inline
from service.store.db import Result

__all__ = ["router"]

router = APIRouter(tags=["instances"], responses=ERRORS)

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
                }
            }
        },
    }
}


class MissingInput(LoomError):
    """A form field the chosen mask source needs is absent."""

    status = 422
    title = "Missing input"


async def _files(request: Request) -> dict[str, Any]:
    media = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"content type {media or 'none'!r} is not accepted; send multipart/form-data with "
            "the file 'image' (and 'mask' or 'background')",
            field="content-type",
            location="header",
        )
    form = await request.form()
    out: dict[str, Any] = {}
    for key in ("image", "mask", "background"):
        value = form.get(key)
        if isinstance(value, UploadFile):
            out[key] = await value.read()
    source = form.get("mask_source")
    out["mask_source"] = source if isinstance(source, str) else None
    return out


def _segment(files: dict[str, Any], branched: bool) -> tuple[dict[str, Any], bytes]:
    from perception.image.io import InvalidImage

    try:
        return _segment_form(files, branched)
    except InvalidImage as exc:
        exc.location = "form"  # the fields named are form fields, not body paths
        raise


def _segment_form(files: dict[str, Any], branched: bool) -> tuple[dict[str, Any], bytes]:
    import cv2

    from perception.image.io import read_image
    from perception.image.masks import background_mask, color_mask, given_mask
    from perception.instances.pipeline import segment_instances

    if "image" not in files:
        raise MissingInput(
            "send the photo in the form field 'image'", field="image", location="form"
        )
    image = read_image(files["image"], field="image")
    source = files["mask_source"] or ("given" if "mask" in files else "color")
    if source == "given":
        if "mask" not in files:
            raise MissingInput(
                "mask_source 'given' needs the form field 'mask'", field="mask", location="form"
            )
        mask = given_mask(files["mask"], shape=image.shape[:2], allow_empty=True, field="mask")
    elif source == "background":
        if "background" not in files:
            raise MissingInput(
                "mask_source 'background' needs the form field 'background'",
                field="background",
                location="form",
            )
        background = read_image(files["background"], field="background")
        mask = background_mask(image, background, allow_empty=True)
    elif source == "color":
        mask = color_mask(image, allow_empty=True)
    else:
        raise MissingInput(f"unknown mask_source {source!r}", field="mask_source", location="form")
    found = segment_instances(image, mask, branched=branched)
    content = {
        "mask_source": source,
        "reason": found.reason,
        "routes": [
            {
                "pixels": np.asarray(r.pixels).tolist(),
                "area_px": int(np.count_nonzero(r.mask)),
                "closed": r.closed,
                "intersections": list(r.intersections),
                "cost": r.cost,
            }
            for r in found.routes
        ],
        "graph": found.graph.model_dump(by_alias=True, exclude_none=True),
    }
    overlay = (image * 0.4).astype(np.uint8)
    rng = np.random.default_rng(0)
    for r in found.routes:
        colour = rng.integers(60, 256, size=3)
        overlay[r.mask] = (0.4 * overlay[r.mask] + 0.6 * colour).astype(np.uint8)
    ok, png = cv2.imencode(".png", overlay)
    assert ok
    return content, png.tobytes()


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
    part_id: Annotated[str | None, Query(max_length=200)] = None,
    measurement_id: Annotated[str | None, Query(max_length=200)] = None,
    branched: bool = True,
) -> Any:
    files = await _files(request)

    def work() -> Any:
        return run_inline(
            session=session,
            job_fields={
                "tenant": tenant,
                "kind": "instances",
                "request": {"branched": branched},
                "topology_id": None,
                "topology_version": None,
                "part_id": part_id,
                "measurement_id": measurement_id,
            },
            lease_s=3600,
            work=lambda job: _segment(files, branched),
        )

    result = await run_in_threadpool(work)
    if not isinstance(result, Result):  # held for an hour: only if this request stalled
        raise LoomError(f"the request outlived its lease; see /v1/jobs/{result.id}", field="id")
    response.headers["Location"] = f"/v1/results/{result.id}"
    return result_public(result)
