"""The id of the HTTP request being served, for the jobs it creates and the errors they keep.

The request middleware binds it (:func:`bind_request_id`); a context variable carries it
into the worker threads the routes call the store from (``run_in_threadpool`` copies the
context), so :mod:`service.jobs` records it without HTTP passing it down.
"""

from __future__ import annotations

from contextvars import ContextVar, Token

__all__ = ["bind_request_id", "current_request_id", "release_request_id"]

_REQUEST_ID: ContextVar[str | None] = ContextVar("loom_request_id", default=None)


def bind_request_id(request_id: str) -> Token[str | None]:
    """Make ``request_id`` the current one; give the token back to :func:`release_request_id`."""
    return _REQUEST_ID.set(request_id)


def release_request_id(token: Token[str | None]) -> None:
    _REQUEST_ID.reset(token)


def current_request_id() -> str | None:
    """The id of the request this code serves, or None (a worker, a test)."""
    return _REQUEST_ID.get()
