"""Results, kept for traceability: by id, by part or design (paged), overlays."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from schemas.errors import NotFound
from schemas.service import ResultPublic, ResultsPublic
from service.http.api.common import ERRORS, LABEL_MAX, MAX_INT, result_public
from service.http.deps import SessionDep, TenantDep
from service.store import storage

__all__ = ["router"]

router = APIRouter(prefix="/results", tags=["results"], responses=ERRORS)


@router.get("", response_model=ResultsPublic, summary="Results by part_id and/or topology_id")
def list_results(
    session: SessionDep,
    tenant: TenantDep,
    part_id: Annotated[str | None, Query(max_length=LABEL_MAX)] = None,
    topology_id: Annotated[str | None, Query(max_length=36)] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_INT)] = 0,
) -> ResultsPublic:
    count, rows = storage.list_results(
        session=session,
        tenant=tenant,
        part_id=part_id,
        topology_id=topology_id,
        limit=limit,
        offset=offset,
    )
    return ResultsPublic(count=count, items=[result_public(r) for r in rows])


@router.get("/{result_id}", response_model=ResultPublic, summary="A result and its content")
def get_result(result_id: str, session: SessionDep, tenant: TenantDep) -> ResultPublic:
    return result_public(storage.get_result(session=session, tenant=tenant, result_id=result_id))


@router.get(
    "/{result_id}/overlay.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "The overlay image"}},
    summary="The PNG overlay of a result, where one was made",
)
def get_overlay(result_id: str, session: SessionDep, tenant: TenantDep) -> Response:
    result = storage.get_result(session=session, tenant=tenant, result_id=result_id)
    if result.overlay_png is None:
        raise NotFound(f"result {result_id!r} has no overlay", field="id", location="path")
    return Response(result.overlay_png, media_type="image/png")
