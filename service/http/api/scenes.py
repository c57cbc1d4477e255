"""``POST /v1/scenes``: many posed views → the scene route network, as a job (202).

Multipart form (see docs/SCENES.md):

* ``image`` and ``pose`` — one of each per view, in the same order (the k-th pose belongs to
  the k-th image; the view is named after the image's file name); ``pose`` is a
  HoloLens/Unity pose file (``cameraToWorldMatrix`` + ``projectionMatrix``);
* ``mask`` — optional: none, or one per view (binary cable masks); without, the colour rule;
* ``surface`` — ``ribbon`` (default with designed routes), ``cylinder`` (the LABD cabin
  stand-in), ``none`` (triangulate across views) or ``mesh`` (default when ``mesh`` files
  are sent), and ``mesh`` — laying-surface files (OBJ, PLY, STL, GLB, FBX), repeatable;
* ``routes`` — optional JSON ``[{"id", "polyline", "terminals"}, …]`` (metres), the
  designed routes; or query ``topology_id`` (+ ``version``) of a design that carries them.

Query ``principal_point=file|center``. The answer is 202 with ``Location: /v1/jobs/{id}``;
the job's result holds the network, the identification and an overlay (3-D plot).

The route reads the form into a :class:`~service.jobs.requests.SceneRequest` (which stored
file is which view's what) and :func:`service.jobs.submit.submit_scene` checks and queues it.
"""

from __future__ import annotations

import json
from pathlib import PurePath
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.datastructures import UploadFile

from schemas.service import STATE_CODES, JobState
from service.http.api.common import (
    ERRORS,
    LABEL_MAX,
    MAX_INT,
    UnsupportedMediaType,
    check_label_lengths,
    media_type,
)
from service.http.deps import PoolDep, SessionDep, TenantDep
from service.http.offload import off_loop
from service.jobs.kinds.scene import SceneInputError
from service.jobs.requests import (
    SURFACES,
    PrincipalPoint,
    SceneRequest,
    SceneSurfaceFile,
    SceneViewFiles,
)
from service.jobs.submit import Caller, Labels, submit_scene

__all__ = ["KIND", "SceneAccepted", "router"]

router = APIRouter(tags=["scenes"], responses=ERRORS)

#: The job kind (``WORKS[KIND] = service.jobs.kinds.scene.run_scene``).
KIND = SceneRequest.KIND
_FILE_PARTS = ("image", "pose", "mask", "mesh")
_TEXT_PARTS = ("surface", "routes", "part_id", "measurement_id")

_FILE = {"type": "string", "format": "binary"}
_FORM = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {
                        "image": {"type": "array", "items": _FILE, "minItems": 1},
                        "pose": {"type": "array", "items": _FILE, "minItems": 1},
                        "mask": {"type": "array", "items": {"type": "string", "format": "binary"}},
                        "mesh": {"type": "array", "items": {"type": "string", "format": "binary"}},
                        "surface": {"type": "string", "enum": list(SURFACES)},
                        "routes": {"type": "string", "description": "JSON [DesignedRoute]"},
                        "part_id": {"type": "string", "maxLength": LABEL_MAX},
                        "measurement_id": {"type": "string", "maxLength": LABEL_MAX},
                    },
                    "required": ["image", "pose"],
                }
            }
        },
    }
}


class SceneAccepted(BaseModel):
    """202: the scene job is committed; poll ``Location`` (``/v1/jobs/{job_id}``)."""

    job_id: str
    state: JobState
    state_code: int
    location: str
    views: int


@router.post(
    "/scenes",
    status_code=202,
    response_model=SceneAccepted,
    summary="Posed views (+ surfaces, + designed routes) → scene route network (a job)",
    openapi_extra=_FORM,
)
async def create_scene(
    request: Request,
    session: SessionDep,
    pool: PoolDep,
    tenant: TenantDep,
    topology_id: Annotated[str | None, Query(max_length=36)] = None,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
    principal_point: PrincipalPoint = "file",
) -> Any:
    files, text = await _form(request)
    job_request, stored = _manifest(files, text, principal_point)
    job = await off_loop(
        submit_scene,
        Caller(session, tenant),
        pool,
        topology_id=topology_id,
        version=version,
        labels=Labels(text.get("part_id"), text.get("measurement_id")),
        request=job_request,
        files=stored,
    )
    location = f"/v1/jobs/{job.id}"
    body = SceneAccepted(
        job_id=job.id,
        state=JobState.PROCESSING,
        state_code=STATE_CODES["processing"],
        location=location,
        views=len(job_request.views),
    )
    return JSONResponse(
        body.model_dump(mode="json"), status_code=202, headers={"Location": location}
    )


async def _form(request: Request) -> tuple[dict[str, list[tuple[str, bytes]]], dict[str, str]]:
    media = media_type(request)
    if media != "multipart/form-data":
        raise UnsupportedMediaType(
            f"content type {media or 'none'!r} is not accepted; send multipart/form-data with "
            "'image' and 'pose' parts, one of each per view",
            field="content-type",
            location="header",
        )
    form = await request.form()
    files: dict[str, list[tuple[str, bytes]]] = {k: [] for k in _FILE_PARTS}
    text: dict[str, str] = {}
    for key, value in form.multi_items():
        if key in _FILE_PARTS and isinstance(value, UploadFile):
            files[key].append((value.filename or f"{key}{len(files[key])}", await value.read()))
        elif key in _TEXT_PARTS:
            raw = await value.read() if isinstance(value, UploadFile) else value.encode()
            text[key] = raw.decode("utf-8", errors="replace")
        else:
            raise SceneInputError(
                f"unknown form field {key!r}; expected some of "
                f"{', '.join((*_FILE_PARTS, *_TEXT_PARTS))}",
                field=key,
                location="form",
            )
    return files, text


def _manifest(
    files: dict[str, list[tuple[str, bytes]]], text: dict[str, str], principal_point: str
) -> tuple[SceneRequest, dict[str, bytes]]:
    """The job request (which stored file is which view's what) and the files to store."""
    images, poses, masks, meshes = (files[k] for k in _FILE_PARTS)
    if not images:
        raise SceneInputError(
            "send each view's photo as an 'image' part", field="image", location="form"
        )
    if len(poses) != len(images):
        raise SceneInputError(
            f"{len(images)} images but {len(poses)} poses: send one 'pose' per 'image', in order",
            field="pose",
            location="form",
        )
    if masks and len(masks) != len(images):
        raise SceneInputError(
            f"{len(images)} images but {len(masks)} masks: send none, or one per image",
            field="mask",
            location="form",
        )
    check_label_lengths(text, SceneInputError)
    surface = text.get("surface") or ("mesh" if meshes else "ribbon")
    if surface not in SURFACES:
        raise SceneInputError(
            f"surface must be one of {', '.join(SURFACES)}, got {surface!r}",
            field="surface",
            location="form",
        )
    if surface == "mesh" and not meshes:
        raise SceneInputError("surface 'mesh' needs 'mesh' files", field="mesh", location="form")
    routes = _routes(text)
    stored: dict[str, bytes] = {}
    views = _views(images, poses, masks, stored)
    surfaces = []
    for k, (name, data) in enumerate(meshes):
        key = f"mesh{k}"
        stored[key] = data
        surfaces.append(SceneSurfaceFile(name=PurePath(name).name or f"mesh{k}.obj", file=key))
    request = SceneRequest(
        views=views,
        surfaces=tuple(surfaces),
        surface=surface,
        principal_point=principal_point,
        routes=routes,
    )
    return request, stored


def _routes(text: dict[str, str]) -> Any:
    """The ``routes`` form field, decoded (None when absent)."""
    if "routes" not in text:
        return None
    try:
        return json.loads(text["routes"])
    except json.JSONDecodeError as exc:
        raise SceneInputError(
            f"routes is not JSON: {exc.msg} at {exc.pos}", field="routes", location="form"
        ) from None


def _views(
    images: list[tuple[str, bytes]],
    poses: list[tuple[str, bytes]],
    masks: list[tuple[str, bytes]],
    stored: dict[str, bytes],
) -> tuple[SceneViewFiles, ...]:
    """Each view's files, added to ``stored``; a view is named after its image's file stem
    (``stem~2`` for the second of the same name)."""
    views = []
    seen: dict[str, int] = {}
    for k, (name, data) in enumerate(images):
        stem = PurePath(name).stem or f"view{k}"
        seen[stem] = seen.get(stem, 0) + 1
        if seen[stem] > 1:
            stem = f"{stem}~{seen[stem]}"
        image_key, pose_key = f"view{k}/image", f"view{k}/pose"
        mask_key = f"view{k}/mask" if masks else None
        stored[image_key] = data
        stored[pose_key] = poses[k][1]
        if mask_key is not None:
            stored[mask_key] = masks[k][1]
        views.append(SceneViewFiles(name=stem, image=image_key, pose=pose_key, mask=mask_key))
    return tuple(views)
