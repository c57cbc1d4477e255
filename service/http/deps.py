"""Dependencies of the route functions, as ``Annotated`` aliases."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from service.http.middleware.tenants import DEFAULT_TENANT
from service.jobs.pool import WorkerPool
from service.settings import Settings

__all__ = ["PoolDep", "SessionDep", "SettingsDep", "TenantDep"]


def _settings(request: Request) -> Settings:
    return request.app.state.settings


async def _session(request: Request) -> AsyncIterator[Session]:
    """A session per request. Made on the event loop (no I/O until first use), so a
    request does not pay two thread hops for it; endpoints use it from one thread."""
    with request.app.state.sessions() as session:
        yield session


def _pool(request: Request) -> WorkerPool:
    return request.app.state.pool


def _tenant(request: Request) -> str:
    """The caller's tenant, set by :class:`service.http.middleware.tenants.ApiKeys`.

    ``default`` without keys.
    """
    return getattr(request.state, "tenant", DEFAULT_TENANT)


SettingsDep = Annotated[Settings, Depends(_settings)]
SessionDep = Annotated[Session, Depends(_session)]
PoolDep = Annotated[WorkerPool, Depends(_pool)]
TenantDep = Annotated[str, Depends(_tenant)]
