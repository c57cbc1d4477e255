"""Read design and observed-graph files from disk, bounded in size."""

from __future__ import annotations

from pathlib import Path

from graphs.formats import ImportResult, read_topology
from graphs.observed import ObservedGraph, parse_observed
from schemas.errors import LoomError
from service.settings import Settings

__all__ = ["FileProblem", "read_graph_file", "read_topology_file"]


class FileProblem(LoomError):
    """A design file that cannot be read at all (missing, a folder, too large)."""

    title = "Cannot read the file"


def _read_bounded(path: Path, *, settings: Settings, field: str) -> bytes:
    if not path.is_file():
        raise FileProblem(f"no such file: {path}", field=field)
    size = path.stat().st_size
    if size > settings.max_upload_bytes:
        raise FileProblem(
            f"{path} is {size} bytes; the limit is {settings.max_upload_bytes} bytes "
            "(LOOM_MAX_UPLOAD_MB)",
            field=field,
        )
    return path.read_bytes()


def read_graph_file(path: Path, *, settings: Settings) -> ObservedGraph:
    """An observed graph (Loom JSON, see ``schemas/graph.py``) from a file."""
    return parse_observed(_read_bounded(path, settings=settings, field="graph"))


def read_topology_file(path: Path, *, settings: Settings, field: str = "file") -> ImportResult:
    """A design in any supported format, validated against the configured XSDs."""
    return read_topology(
        _read_bounded(path, settings=settings, field=field),
        name=path.stem,
        xsd_dir=settings.resolved_xsd_dir(),
        max_bytes=settings.max_upload_bytes,
    )
