"""The FastAPI application: routers, problem+json errors, OpenAPI at ``/docs``."""

from __future__ import annotations

from fastapi import FastAPI

from service.api import health
from service.problems import install_problem_handlers
from service.settings import Settings, get_settings
from service.version import VERSION

__all__ = ["create_app"]


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app for ``settings`` (default: from the environment)."""
    settings = settings or get_settings()
    app = FastAPI(
        title="Loom",
        version=VERSION,
        summary="What a camera sees of a wire harness: designs, uniqueness and matching.",
    )
    app.state.settings = settings
    install_problem_handlers(app)
    app.include_router(health.router)
    return app
