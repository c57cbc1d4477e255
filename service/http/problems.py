"""Map every error to an RFC 9457 ``application/problem+json`` response, in one place."""

from __future__ import annotations

import logging
import re

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import iter_route_contexts
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from schemas.errors import LoomError
from schemas.problems import FieldProblem, ProblemDetail
from schemas.validation import format_location

__all__ = ["PROBLEM_JSON", "install_problem_handlers", "problem_response", "to_pointer"]

PROBLEM_JSON = "application/problem+json"
log = logging.getLogger("loom.errors")
_PART = re.compile(r"\[(\d+)\]|\.?([^.\[\]]+)")


def to_pointer(field: str | None, location: str = "body") -> str | None:
    """``segments[2].length`` → ``/segments/2/length`` (RFC 6901); ``$`` → the root ``""``.

    Fields outside the body (query, path, form parameters) keep their name.
    """
    if field is None:
        return None
    if location != "body":
        return field
    if field == "$":
        return ""
    parts = [m.group(1) or m.group(2) for m in _PART.finditer(field)]
    return "".join("/" + p.replace("~", "~0").replace("/", "~1") for p in parts)


def problem_response(problem: ProblemDetail, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(
        problem.model_dump(exclude_none=True),
        status_code=problem.status,
        media_type=PROBLEM_JSON,
        headers=headers,
    )


def _loom_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, LoomError)
    return problem_response(
        ProblemDetail(
            title=exc.title,
            status=exc.status,
            detail=str(exc),
            instance=request.url.path,
            field=exc.field,
            errors=[
                FieldProblem(pointer=to_pointer(f, exc.location), message=m)
                for f, m in exc.problems
            ],
        )
    )


def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = []
    for e in exc.errors():
        loc = tuple(e["loc"])
        where, rest = (
            (loc[0], loc[1:]) if loc and loc[0] in ("body", "query", "path") else ("", loc)
        )
        field = format_location(rest) if rest else None
        pointer = to_pointer(field or "$") if where == "body" else field
        errors.append(FieldProblem(pointer=pointer, message=str(e["msg"])))
    first = errors[0] if errors else FieldProblem(pointer=None, message="invalid request")
    return problem_response(
        ProblemDetail(
            title="Invalid request",
            status=422,
            detail=f"{first.pointer}: {first.message}" if first.pointer else first.message,
            instance=request.url.path,
            field=first.pointer,
            errors=errors,
        )
    )


def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    headers = dict(exc.headers) if exc.headers else {}
    if exc.status_code == 405:
        headers["Allow"] = ", ".join(allowed_methods(request))
    return problem_response(
        ProblemDetail(
            title=str(exc.detail) if exc.detail else "HTTP error",
            status=exc.status_code,
            instance=request.url.path,
        ),
        headers=headers or None,
    )


def allowed_methods(request: Request) -> list[str]:
    """Every method some route takes at this request's path (RFC 9110 §10.2.1 ``Allow``).

    Starlette answers 405 from the first route whose path matched, naming only its method;
    FastAPI has one route per method, so the others are gathered here.
    """
    path = request.url.path
    methods: set[str] = set()
    for route in iter_route_contexts(request.app.routes):
        if route.path and route.methods and compile_path(route.path)[0].match(path):
            methods.update(route.methods)
    return sorted(methods)


def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    """500 naming the request id, never the exception: its text may hold paths or data.

    This handler runs outside the other middlewares (Starlette's outermost layer), so it
    sets ``X-Request-ID`` itself; the cause goes to the log under the same id.
    """
    request_id = getattr(request.state, "request_id", None)
    log.exception("unexpected error on %s", request.url.path, extra={"request_id": request_id})
    return problem_response(
        ProblemDetail(
            title="Internal error",
            status=500,
            detail="an unexpected error occurred; it has been logged under the request id",
            instance=request.url.path,
            request_id=request_id,
        ),
        headers={"X-Request-ID": request_id} if request_id else None,
    )


def install_problem_handlers(app: FastAPI) -> None:
    """Register the handlers: Loom errors, request validation, HTTP errors, the rest."""
    app.add_exception_handler(LoomError, _loom_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(Exception, _unexpected)
