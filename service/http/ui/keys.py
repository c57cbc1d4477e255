"""The key form's target without keys: nothing to exchange, so on to the design list.

With keys on, :class:`service.http.middleware.tenants.ApiKeys` answers ``POST /ui/session``
(and renders the page asking for a key) before any route runs.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import RedirectResponse

__all__ = ["router"]

router = APIRouter()


@router.post("/session", summary="The key form's target (keys off: nothing to exchange)")
def session() -> RedirectResponse:
    return RedirectResponse("/ui/", status_code=303)
