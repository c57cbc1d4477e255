"""Designs read and their uniqueness computed in a child process, as job work is.

An upload is untrusted (KBL/VEC XML for libxml2, JSON of any size): parsing it, checking it,
building its tree and encoding the stored document run in the sandbox
(:mod:`service.jobs.sandbox`), under the job limits, so a parser crash fails the request
and a 100,000-segment design does not hold the service's interpreter for the hundreds of
milliseconds one ``json.loads`` of it takes. The service stores the text the child made
(:class:`~service.store.db.EncodedJSON`) without decoding it.

The uniqueness of a large design is computed the same way, from the stored text; a child
keeps the tolerance-independent part of the last designs it saw, so a second tolerance on
the same child costs only the feature part.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from pathlib import Path
from typing import Any

from graphs.formats import ImportResult, read_topology
from graphs.uniqueness import Tolerances
from schemas.topology import HarnessTopology
from service.jobs.kinds.match import summary_of
from service.reports import UniquenessBasis, uniqueness_basis, uniqueness_report
from service.store.db import EncodedJSON

__all__ = [
    "CHILD_SEGMENTS",
    "content_hash",
    "import_design",
    "stored_fields",
    "uniqueness_json",
]

#: Designs with more segments than this get their uniqueness in a child process; smaller
#: ones are answered in the service (a child round trip would cost more than the work).
CHILD_SEGMENTS = 2_000

_BASES: OrderedDict[tuple[str, int], tuple[ImportResult, UniquenessBasis]] = OrderedDict()
_KEEP = 4


def import_design(
    content: bytes, name: str | None, xsd_dir: Path | None, max_bytes: int
) -> dict[str, Any]:
    """What a stored version keeps of an upload, its document encoded (see :func:`stored_fields`).

    Raises the import's :class:`~schemas.errors.LoomError` (4xx, naming the field).
    """
    imported = read_topology(content, name=name, xsd_dir=xsd_dir, max_bytes=max_bytes)
    fields = stored_fields(imported)
    fields["document"] = EncodedJSON(json.dumps(fields["document"]))
    return fields


def stored_fields(imported: ImportResult) -> dict[str, Any]:
    """What a stored version keeps of an import: name, part number, document, its
    :func:`content_hash`, format, warnings, summary."""
    document = imported.topology.to_json_dict()
    return {
        "name": imported.topology.name,
        "part_number": imported.topology.part_number,
        "document": document,
        "content_hash": content_hash(document),
        "source_format": imported.format,
        "warnings": list(imported.warnings),
        "summary": summary_of(imported),
    }


def content_hash(document: dict[str, Any]) -> str:
    """SHA-256 (hex) of a stored document's canonical JSON (sorted keys, no spaces).

    Equal for the same design however it was sent: key order, whitespace and format (a KBL
    file and the Loom JSON it converts to give the same document) do not change it; the
    name does (it is part of the document).
    """
    text = json.dumps(document, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def uniqueness_json(
    key: tuple[str, int],
    document: str,
    warnings: list[str],
    source_format: str,
    tolerances: Tolerances,
) -> bytes:
    """The uniqueness report of a stored version (``key``: its id and number), as JSON bytes."""
    hit = _BASES.get(key)
    if hit is None:
        spec = HarnessTopology.model_validate_json(document)
        imported = ImportResult(spec, tuple(warnings), source_format, None)
        hit = imported, uniqueness_basis(imported)
        _BASES[key] = hit
        while len(_BASES) > _KEEP:
            _BASES.popitem(last=False)
    _BASES.move_to_end(key)
    report = uniqueness_report(hit[0], tolerances=tolerances, basis=hit[1])
    return report.model_dump_json(exclude_none=True).encode()
