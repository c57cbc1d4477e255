"""Read a design file from disk, bounded in size, with the configured XSDs."""

from __future__ import annotations

from pathlib import Path

from graphs.formats import ImportResult, read_topology
from schemas.errors import LoomError
from service.settings import Settings

__all__ = ["FileProblem", "read_topology_file"]


class FileProblem(LoomError):
    """A design file that cannot be read at all (missing, a folder, too large)."""

    title = "Cannot read the file"


def read_topology_file(path: Path, *, settings: Settings) -> ImportResult:
    if not path.is_file():
        raise FileProblem(f"no such file: {path}", field="file")
    size = path.stat().st_size
    if size > settings.max_upload_bytes:
        raise FileProblem(
            f"{path} is {size} bytes; the limit is {settings.max_upload_bytes} bytes "
            "(LOOM_MAX_UPLOAD_BYTES)",
            field="file",
        )
    return read_topology(
        path.read_bytes(),
        name=path.stem,
        xsd_dir=settings.resolved_xsd_dir(),
        max_bytes=settings.max_upload_bytes,
    )
