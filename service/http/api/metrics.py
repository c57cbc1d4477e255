"""Prometheus metrics: the caller's tenant's, or the whole service's for an admin key."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST

from service.http.deps import TenantDep

router = APIRouter(tags=["health"])


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
    summary="Requests, latencies, job states and queue length (the caller's tenant's; an admin "
    "key's: the whole service's, with match durations)",
)
def metrics(request: Request, tenant: TenantDep) -> Response:
    admin = getattr(request.state, "admin", False)
    body = request.app.state.metrics.render(None if admin else tenant)
    return Response(body, media_type=CONTENT_TYPE_LATEST)
