"""Liveness: the process answers."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from service.version import VERSION

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: str
    version: str


@router.get("/healthz", response_model=Health, summary="The service is alive")
def healthz() -> Health:
    return Health(status="ok", version=VERSION)
