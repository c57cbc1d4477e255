"""Read a harness design from whatever a customer uploads.

One entry point, :func:`read_topology`, takes the raw bytes and tells the
format from the *content* (a file name or extension proves nothing):

======== ============================================== =====================
format   recognised by                                  reader
======== ============================================== =====================
json     a JSON object with ``nodes`` / ``segments``    :class:`HarnessTopology`
trackdlo a JSON object with ``topologyModel``           :mod:`.trackdlo`
kbl      XML whose root is ``KBL_container``            :mod:`.kbl`
vec      XML whose root is ``VecContent``               :mod:`.vec`
======== ============================================== =====================

Imports are lenient: real files are imperfect, so whatever can be read is
read and the rest is reported in :attr:`ImportResult.warnings`. Only what
makes a topology impossible (no such format, unsafe or broken syntax, a
segment without an end) raises. The result is always in metres and has
passed :func:`graphs.topology.check_topology`, whose warnings (cycles,
unknown lengths) are appended, after those of
:func:`graphs.plausibility.plausibility_warnings` (lengths implausible for the
design's units, read before the conversion to metres).

Examples
--------
>>> doc = (b'{"name": "paper-fig2", "units": "m", "nodes": [{"id": "n0"}, {"id": "n1"}],'
...        b' "segments": [{"id": "s0", "from": "n0", "to": "n1", "length": 0.345}],'
...        b' "root": "n0"}')
>>> result = read_topology(doc)
>>> result.format, result.topology.segments[0].length
('json', 0.345)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from graphs.formats import _xsd
from graphs.formats._xmltools import local
from graphs.formats.kbl import kbl_version, read_kbl
from graphs.formats.trackdlo import is_trackdlo, read_trackdlo
from graphs.formats.vec import read_vec, vec_version
from graphs.formats.xml_safety import DEFAULT_MAX_BYTES, check_size, parse_xml, wide_encoding
from graphs.json_input import decode_json
from graphs.plausibility import plausibility_warnings
from graphs.topology import check_topology
from schemas.errors import InvalidTopology, MalformedTopology, UnsupportedFormat
from schemas.topology import HarnessTopology
from schemas.validation import validate_as

__all__ = ["FORMATS", "ImportResult", "detect_format", "read_topology"]

#: Formats :func:`read_topology` can return.
FORMATS = ("json", "kbl", "vec", "trackdlo")

_JSON_KEYS = ("nodes", "segments")


@dataclass(frozen=True, slots=True)
class ImportResult:
    """An imported design and what the import had to say about it."""

    #: The design, always in metres (``units == "m"``).
    topology: HarnessTopology
    #: Human-readable notes on what was read leniently, in file order.
    warnings: tuple[str, ...]
    #: ``"json"``, ``"kbl"``, ``"vec"`` or ``"trackdlo"``.
    format: str
    #: The file's own version ("2.3 SR-1", "2.4", "2.1.0"), if it states one.
    format_version: str | None


def read_topology(
    content: bytes,
    *,
    name: str | None = None,
    xsd_dir: str | os.PathLike[str] | None = None,
    max_bytes: int = DEFAULT_MAX_BYTES,
) -> ImportResult:
    """Import a harness design from uploaded bytes, detecting its format.

    Parameters
    ----------
    content : bytes
        The whole file: Loom JSON, trackDLO JSON, KBL 2.3–2.5 or VEC 2.x XML.
    name : str, optional
        Topology name where the file has none (KBL/VEC name the harness by
        part number and description; trackDLO and Loom JSON by ``name``).
    xsd_dir : path-like, optional
        Folder with the official schemas (``kbl23_sr1.xsd``, ``kbl24.xsd``,
        ``kbl2.5.xsd``, ``vec_2.1.0.xsd`` ...). If given, KBL/VEC files are
        validated against the one matching their version and every violation
        becomes a warning (never an error).
    max_bytes : int, optional
        Largest input accepted, 64 MiB by default.

    Returns
    -------
    ImportResult
        The design in metres, the import and structure warnings, the format
        and its version.

    Raises
    ------
    UnsupportedFormat
        Empty or oversized input, content that is neither JSON nor XML, JSON
        or XML of another kind, or XML with a DOCTYPE/ENTITY declaration.
    InvalidTopology
        Broken JSON or XML (with line and column), a document that breaks the
        topology contract (the field names the element), or a structural
        error found by :func:`graphs.topology.check_topology`.

    Examples
    --------
    The harness of :func:`graphs.examples.paper_harness`, as Loom JSON:

    >>> from graphs.examples import paper_harness
    >>> result = read_topology(paper_harness().model_dump_json(by_alias=True).encode())
    >>> result.format, len(result.topology.segments), result.warnings
    ('json', 9, ())
    """
    if not isinstance(content, bytes | bytearray | memoryview):
        raise TypeError(f"content must be bytes, got {type(content).__name__}")
    content = bytes(content)
    check_size(content, max_bytes=max_bytes)
    kind = _syntax(content)
    warnings: list[str] = []
    if kind == "json":
        data = _decode_json(content)
        if is_trackdlo(data):
            fmt, version = "trackdlo", None
            spec, warnings = read_trackdlo(data, name=name)
        else:
            fmt, version = "json", None
            spec = _read_loom_json(data, name=name)
    else:
        root = parse_xml(content, max_bytes=max_bytes)
        tag = local(root)
        if tag == "KBL_container":
            fmt, version = "kbl", kbl_version(root)
            spec, warnings = read_kbl(root, name=name)
        elif tag == "VecContent":
            fmt, version = "vec", vec_version(root)
            spec, warnings = read_vec(root, name=name)
        else:
            raise UnsupportedFormat(
                f"XML root element is {root.tag!r}; expected KBL_container (KBL) or "
                "VecContent (VEC)",
                field="$",
            )
        if xsd_dir is not None:
            warnings += _xsd.validate(root, fmt=fmt, version=version, xsd_dir=xsd_dir)
    warnings += plausibility_warnings(spec)  # in the units as written
    spec = spec.in_metres()
    warnings += check_topology(spec)
    return ImportResult(topology=spec, warnings=tuple(warnings), format=fmt, format_version=version)


def detect_format(content: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """The format :func:`read_topology` would read ``content`` as, without importing it.

    Parses the document (safely, with the same limits) but builds nothing.

    Parameters
    ----------
    content : bytes
        The whole file, as for :func:`read_topology`.
    max_bytes : int, optional
        Largest input accepted, 64 MiB by default.

    Returns
    -------
    str
        One of :data:`FORMATS`: ``"json"``, ``"kbl"``, ``"vec"`` or ``"trackdlo"``.

    Raises
    ------
    UnsupportedFormat, InvalidTopology
        As :func:`read_topology` would for the same bytes.
    """
    content = bytes(content)
    check_size(content, max_bytes=max_bytes)
    if _syntax(content) == "json":
        return "trackdlo" if is_trackdlo(_decode_json(content)) else "json"
    tag = local(parse_xml(content, max_bytes=max_bytes))
    if tag == "KBL_container":
        return "kbl"
    if tag == "VecContent":
        return "vec"
    raise UnsupportedFormat(f"XML root element {tag!r} is neither KBL nor VEC", field="$")


def _syntax(content: bytes) -> str:
    """``"json"`` or ``"xml"`` from the first significant character."""
    if not content.strip():
        raise UnsupportedFormat(
            "empty input: expected a Loom or trackDLO JSON document, KBL or VEC", field="$"
        )
    head = _head_text(content).lstrip()
    if not head:
        raise UnsupportedFormat("input holds only whitespace", field="$")
    if head[0] in "{[":
        return "json"
    if head[0] == "<":
        return "xml"
    raise UnsupportedFormat(
        f"not a harness design: content starts with {content[:16]!r}, expected JSON "
        "('{') or XML ('<')",
        field="$",
    )


def _head_text(content: bytes) -> str:
    """The first characters of ``content``, decoded just enough to see what it is."""
    codec = wide_encoding(content)
    head = content[:256]
    if codec is None:
        return head.removeprefix(b"\xef\xbb\xbf").decode("latin-1")
    return head.decode(codec, errors="ignore").lstrip("\ufeff")


def _decode_json(content: bytes) -> Any:
    return decode_json(content, error=MalformedTopology)


def _read_loom_json(data: Any, *, name: str | None) -> HarnessTopology:
    if not isinstance(data, dict) or not any(key in data for key in _JSON_KEYS):
        got = (
            f"an object with keys {sorted(data)[:6]}"
            if isinstance(data, dict)
            else f"a JSON {type(data).__name__}"
        )
        raise UnsupportedFormat(
            f"JSON is neither a Loom HarnessTopology (needs 'nodes' and 'segments') nor a "
            f"trackDLO model ('topologyModel'); got {got}",
            field="$",
        )
    if name is not None and "name" not in data:
        data = {**data, "name": name}
    return validate_as(HarnessTopology, data, InvalidTopology)
