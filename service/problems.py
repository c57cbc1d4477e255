"""Map every error to an RFC 9457 ``application/problem+json`` response, in one place."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from schemas.errors import LoomError
from schemas.problems import FieldProblem, ProblemDetail
from schemas.validation import format_location

__all__ = ["PROBLEM_JSON", "install_problem_handlers", "problem_response"]

PROBLEM_JSON = "application/problem+json"


def problem_response(problem: ProblemDetail) -> JSONResponse:
    return JSONResponse(
        problem.model_dump(exclude_none=True), status_code=problem.status, media_type=PROBLEM_JSON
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
            errors=[FieldProblem(field=f, message=m) for f, m in exc.problems],
        )
    )


def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = [
        FieldProblem(field=format_location(tuple(e["loc"])), message=str(e["msg"]))
        for e in exc.errors()
    ]
    first = errors[0] if errors else FieldProblem(field=None, message="invalid request")
    return problem_response(
        ProblemDetail(
            title="Invalid request",
            status=422,
            detail=f"{first.field}: {first.message}" if first.field else first.message,
            instance=request.url.path,
            field=first.field,
            errors=errors,
        )
    )


def _http_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    return problem_response(
        ProblemDetail(
            title=str(exc.detail) if exc.detail else "HTTP error",
            status=exc.status_code,
            instance=request.url.path,
        )
    )


def install_problem_handlers(app: FastAPI) -> None:
    """Register the handlers: Loom errors, request validation, plain HTTP errors."""
    app.add_exception_handler(LoomError, _loom_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
