"""Liveness (the process answers) and readiness (database reachable, schema current)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sqlalchemy import text

from schemas.problems import ProblemDetail
from service.http.problems import problem_response
from service.store.migrate import current_revision, head_revision
from service.version import VERSION

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str
    version: str


class Ready(BaseModel):
    status: str
    database: str
    revision: str | None


@router.get("/healthz", response_model=Health, summary="The service is alive")
async def healthz() -> Health:  # on the loop: no thread hop to wait for when threads are busy
    return Health(status="ok", version=VERSION)


@router.get(
    "/readyz",
    response_model=Ready,
    summary="The database is reachable and its schema current",
    responses={503: {"model": ProblemDetail, "content": {"application/problem+json": {}}}},
)
def readyz(request: Request) -> Ready | JSONResponse:
    engine = request.app.state.engine
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
        revision = current_revision(engine)
    except Exception as exc:
        return problem_response(
            ProblemDetail(title="Not ready", status=503, detail=f"database unreachable: {exc}")
        )
    head = head_revision()
    if revision != head:
        return problem_response(
            ProblemDetail(
                title="Not ready",
                status=503,
                detail=f"database schema at {revision}, migrations at {head}",
            )
        )
    return Ready(status="ready", database=engine.dialect.name, revision=revision)
