"""Read design and observed-graph files from disk, bounded in size.

Errors name the option and the file, and say what was expected: a folder where a file is
wanted, an image where JSON is, or a design and an observed graph given the wrong way round
(the usual mistakes at a command line, where the reader cannot see the file's content).
"""

from __future__ import annotations

import json
from pathlib import Path

from graphs.formats import ImportResult, read_topology
from graphs.observed import ObservedGraph, parse_observed
from schemas.errors import LoomError
from service.settings import Settings

__all__ = ["FileProblem", "read_graph_file", "read_topology_file"]

GRAPH = "an observed graph (JSON: units, nodes, segments; docs/MATCHING.md)"
DESIGN = "a harness design (Loom JSON, KBL, VEC or trackDLO)"

#: Leading bytes of files people give by mistake, and what they are.
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"BM", "a BMP image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive"),
)
#: Keys a design has and an observed graph never has, and the reverse.
_DESIGN_KEYS = ("name", "part_number", "root", "routes", "topologyModel")
_GRAPH_KEYS = ("frame", "position", "polyline", "truncated")


class FileProblem(LoomError):
    """A file that cannot be read at all (missing, a folder, too large, of another kind)."""

    title = "Cannot read the file"


def _read_bounded(path: Path, *, settings: Settings, option: str, expected: str) -> bytes:
    if path.is_dir():
        raise FileProblem(f"{path} is a folder; expected a file: {expected}", field=option)
    if not path.is_file():
        raise FileProblem(f"no such file: {path} (expected {expected})", field=option)
    size = path.stat().st_size
    if size > settings.max_upload_bytes:
        raise FileProblem(
            f"{path} is {size} bytes; the limit is {settings.max_upload_bytes} bytes "
            "(LOOM_MAX_UPLOAD_MB)",
            field=option,
        )
    content = path.read_bytes()
    kind = next((what for magic, what in _MAGIC if content.startswith(magic)), None)
    if kind is not None:
        raise FileProblem(f"{path} is {kind}; expected {expected}", field=option)
    return content


def _keys(content: bytes) -> set[str]:
    """The keys of a JSON document and of its nodes and segments (none if it is not JSON),
    to guess what the document is; free ``features`` are not looked into."""
    try:
        data = json.loads(content)
    except (ValueError, RecursionError):
        return set()
    if not isinstance(data, dict):
        return set()
    found = {k for k in data if isinstance(k, str)}
    for part in ("nodes", "segments"):
        items = data.get(part)
        for item in items if isinstance(items, list) else []:
            if isinstance(item, dict):
                found.update(k for k in item if isinstance(k, str))
    return found


def _in_file(exc: LoomError, *, option: str, path: Path, hint: str = "") -> LoomError:
    """``exc`` again, its message naming the option and the file (its type and fields kept)."""
    where = f"{exc.field}: " if exc.field and exc.field != "$" else ""
    again = type(exc)(
        f"{path}: {where}{exc.message}{hint}",
        field=option,
        problems=exc.problems,
        location=exc.location,
    )
    return again


def read_graph_file(path: Path, *, settings: Settings, option: str = "--graph") -> ObservedGraph:
    """An observed graph (Loom JSON, see ``schemas/graph.py``) from a file."""
    content = _read_bounded(path, settings=settings, option=option, expected=GRAPH)
    try:
        return parse_observed(content)
    except LoomError as exc:
        design_keys = sorted(_keys(content) & set(_DESIGN_KEYS))
        hint = ""
        if design_keys or content.lstrip().startswith(b"<"):
            has = f" (it has {', '.join(map(repr, design_keys))})" if design_keys else ""
            hint = (
                f"; this looks like a design{has}, not an observed graph: "
                "did you swap --topology and --graph?"
            )
        raise _in_file(exc, option=option, path=path, hint=hint) from None


def read_topology_file(path: Path, *, settings: Settings, option: str = "file") -> ImportResult:
    """A design in any supported format, validated against the configured XSDs."""
    content = _read_bounded(path, settings=settings, option=option, expected=DESIGN)
    try:
        return read_topology(
            content,
            name=path.stem,
            xsd_dir=settings.resolved_xsd_dir(),
            max_bytes=settings.max_upload_bytes,
        )
    except LoomError as exc:
        graph_keys = sorted(_keys(content) & set(_GRAPH_KEYS))
        hint = ""
        if graph_keys:
            hint = (
                f"; this looks like an observed graph (it has "
                f"{', '.join(map(repr, graph_keys))}), not a design"
                + (": did you swap --topology and --graph?" if option == "--topology" else "")
            )
        raise _in_file(exc, option=option, path=path, hint=hint) from None
