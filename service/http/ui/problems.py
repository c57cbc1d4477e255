"""Problems as pages: what a person sees where the API would answer problem+json."""

from __future__ import annotations

from fastapi.responses import HTMLResponse

from schemas.errors import LoomError
from service.http.ui.html import esc, page

__all__ = ["problem_page"]


def problem_page(exc: LoomError) -> HTMLResponse:
    """The error's title and message, with the API's status (404 for another tenant's ids)."""
    body = f'<p class="problem" role="alert">{esc(exc)}</p><p><a href="/ui/">Designs</a></p>'
    return HTMLResponse(page(exc.title, body), status_code=exc.status)
