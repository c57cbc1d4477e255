"""Loom's exception hierarchy, shared by every layer.

Each error carries the offending ``field`` (a JSON-path-like string such as
``segments[3].length``) so the service can map it to an RFC 9457 problem body
that names what the caller must fix.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "Conflict",
    "InvalidGraph",
    "InvalidTopology",
    "LoomError",
    "MalformedGraph",
    "MalformedTopology",
    "NotATree",
    "NotFound",
    "SolutionSpaceTooLarge",
    "TooLarge",
    "Unmatchable",
    "UnsafeDocument",
    "UnsupportedFormat",
]


class LoomError(Exception):
    """Base class of every error Loom raises on purpose."""

    #: HTTP status the service answers with.
    status: int = 400
    #: Short, stable title of the problem type.
    title: str = "Loom error"

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        problems: Sequence[tuple[str | None, str]] | None = None,
        location: str = "body",
    ) -> None:
        super().__init__(message)
        self.message = message
        self.field = field
        #: Where ``field`` is: ``body`` (a path into the document), ``query``, ``path``, ``form``.
        self.location = location
        #: Every ``(field, message)`` found, the first one being ``field``.
        self.problems = list(problems) if problems else [(field, message)]

    def __str__(self) -> str:
        return f"{self.field}: {self.message}" if self.field else self.message


class InvalidTopology(LoomError):
    """A harness design that breaks the topology contract."""

    status = 422
    title = "Invalid topology"


class NotATree(InvalidTopology):
    """A design with a cycle: importable, but not a harness tree to score or match."""

    title = "Topology is not a tree"


class InvalidGraph(LoomError):
    """An observed graph that breaks the graph contract."""

    status = 422
    title = "Invalid observed graph"


class UnsupportedFormat(LoomError):
    """Input whose format Loom cannot read (or refuses to read, e.g. unsafe XML)."""

    status = 415
    title = "Unsupported or unsafe input format"


class Unmatchable(LoomError):
    """An observed graph that no correspondence with the design can explain."""

    status = 422
    title = "Observed graph does not match the design"


class SolutionSpaceTooLarge(LoomError):
    """A request to enumerate more correspondences than the configured limit."""

    status = 422
    title = "Solution space too large to enumerate"


class MalformedTopology(InvalidTopology):
    """A design document whose syntax is broken (JSON or XML): a malformed request."""

    status = 400
    title = "Malformed design document"


class MalformedGraph(InvalidGraph):
    """An observed-graph document whose JSON syntax is broken."""

    status = 400
    title = "Malformed observed graph"


class UnsafeDocument(UnsupportedFormat):
    """XML refused as unsafe (DOCTYPE/ENTITY declarations: entity-expansion bombs)."""

    status = 422
    title = "Unsafe XML refused"


class TooLarge(UnsupportedFormat):
    """Input above the configured size limit."""

    status = 413
    title = "Input too large"


class NotFound(LoomError):
    """No such design, version, job or result (for this caller)."""

    status = 404
    title = "Not found"


class Conflict(LoomError):
    """The request conflicts with what is stored (e.g. deleting a design in use)."""

    status = 409
    title = "Conflict"
