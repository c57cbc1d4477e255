"""The FastAPI application: routers under ``/v1``, problem+json errors, OpenAPI at ``/docs``.

On start it migrates the database and starts the job workers; on stop it
stops them. ``create_app(settings)`` builds one app per settings (tests make
their own).
"""

from __future__ import annotations

import gc
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from sqlalchemy import ColumnElement, func, select, true

from service.http import ui
from service.http.api import health, instances, jobs, matches, results, scenes, stations, topologies
from service.http.api import metrics as metrics_api
from service.http.docs import install_offline_docs
from service.http.middleware.limits import BodyLimit
from service.http.middleware.observability import Metrics, Observability, configure_logging
from service.http.middleware.tenants import ApiKeys, KeyRing, parse_api_key_entries
from service.http.openapi import install_openapi
from service.http.problems import install_problem_handlers
from service.jobs import sandbox
from service.jobs.pool import WorkerPool
from service.settings import Settings, get_settings
from service.store import migrate, storage
from service.store.db import Job, make_engine, make_sessionmaker
from service.store.design_cache import VersionCache
from service.version import VERSION

__all__ = ["create_app"]


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app for ``settings`` (default: from the environment)."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        url = settings.resolved_database_url()
        if url.startswith("sqlite"):
            settings.data_dir.mkdir(parents=True, exist_ok=True)
        engine = make_engine(url)
        migrate.upgrade(engine)
        sessions = make_sessionmaker(engine)
        sandbox.configure(sandbox.Limits.of(settings))  # every job's child process

        def documents(job: Job) -> str:
            """The job's design as stored JSON text: the job's child decodes and checks it."""
            if job.topology_id is None:
                return ""
            assert job.topology_version is not None
            with sessions() as session:
                return storage.document_text(
                    session=session, topology_id=job.topology_id, version=job.topology_version
                )

        pool = WorkerPool(
            sessions,
            workers=settings.workers,
            lease_s=settings.job_lease_s,
            documents=documents,
            observe=app.state.metrics.observe_work,
        )
        app.state.engine, app.state.sessions, app.state.pool = engine, sessions, pool
        pool.start()
        # Everything loaded so far lives as long as the process: keep it out of the
        # cyclic collector, whose full passes over it would pause every request.
        gc.collect()
        gc.freeze()
        try:
            yield
        finally:
            pool.stop()
            engine.dispose()

    app = FastAPI(
        title="Loom",
        version=VERSION,
        summary="What a camera sees of a wire harness: designs, uniqueness and matching.",
        lifespan=lifespan,
        docs_url=None,  # served from local assets: service.http.docs
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.cache = VersionCache()
    install_problem_handlers(app)
    install_openapi(app)
    app.include_router(health.router)
    app.include_router(metrics_api.router)
    for router in (
        topologies.router,
        matches.router,
        instances.router,
        stations.router,
        scenes.router,
        jobs.router,
        results.router,
    ):
        app.include_router(router, prefix="/v1")
    # After the API: routes are tried in order, and the API's are the hot ones.
    app.include_router(ui.router)
    install_offline_docs(app)
    ring = KeyRing(parse_api_key_entries(settings.api_keys))
    app.state.metrics = metrics = Metrics(
        job_states=lambda tenant: _job_states(app, tenant),
        queue=lambda tenant: _queue_length(app, tenant),
    )
    app.add_middleware(ApiKeys, ring=ring)
    app.add_middleware(BodyLimit, max_bytes=settings.max_upload_bytes)
    app.add_middleware(Observability, metrics=metrics)
    configure_logging(settings.log_level)
    return app


def _of_tenant(tenant: str | None) -> ColumnElement[bool]:
    """The condition on ``tenant``'s jobs (``None``: every tenant's)."""
    return true() if tenant is None else Job.tenant == tenant


def _job_states(app: FastAPI, tenant: str | None) -> dict[str, int]:
    query = select(Job.state, func.count()).where(_of_tenant(tenant)).group_by(Job.state)
    with app.state.sessions() as session:
        rows = session.execute(query).all()
    return {state: count for state, count in rows}


def _queue_length(app: FastAPI, tenant: str | None) -> int:
    waiting = (Job.state == "processing", Job.lease_owner.is_(None), _of_tenant(tenant))
    with app.state.sessions() as session:
        return session.scalar(select(func.count()).select_from(Job).where(*waiting)) or 0
