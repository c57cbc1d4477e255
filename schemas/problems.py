"""RFC 9457 problem details, the body of every error response."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["FieldProblem", "ProblemDetail"]


class FieldProblem(BaseModel):
    """One thing wrong with the input, located by a JSON pointer or a parameter name."""

    pointer: str | None = Field(
        description="JSON pointer into the body (e.g. /segments/2/length), or the name of a "
        "query, path or form parameter"
    )
    message: str


class ProblemDetail(BaseModel):
    """``application/problem+json`` body (RFC 9457)."""

    model_config = ConfigDict(extra="allow")

    type: str = "about:blank"
    title: str
    status: int
    detail: str | None = None
    instance: str | None = None
    field: str | None = Field(
        default=None, description="The first offending field (segments[2].length), if any"
    )
    errors: list[FieldProblem] = Field(default_factory=list)
    request_id: str | None = Field(
        default=None,
        description="The request's X-Request-ID, on a 500: quote it to find the logged cause",
    )
