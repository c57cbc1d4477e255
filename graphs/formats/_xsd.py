"""Optional XSD validation of KBL and VEC uploads, reported as warnings.

Real design files often break their schema in small ways (an empty IDREFS
list, a missing ``Version``) that do not touch the topology, so a violation
is a warning the customer can act on, never a reason to refuse the import.

The schema is chosen from the folder by file name, matching the document's
version: KBL ``version_id`` "2.3 SR-1" → ``kbl23_sr1.xsd``, "2.4" →
``kbl24.xsd``, "2.5" → ``kbl2.5.xsd``; VEC ``VecVersion`` "2.1.0" →
``vec_2.1.0.xsd``. Every KBL schema shares one target namespace (the KBL 2.3
one), so the namespace cannot tell them apart and the version must. An exact
match is preferred; failing that, the same major.minor with another service
release or patch is used and the warnings say so.
"""

from __future__ import annotations

import os
import re
import threading
from functools import lru_cache
from pathlib import Path

from lxml import etree

from graphs.formats.xml_safety import safe_parser

__all__ = ["MAX_REPORTED", "validate"]

#: Violations reported one by one; the rest are counted.
MAX_REPORTED = 20

_KBL_VERSION = re.compile(r"^\s*(\d+)\.(\d+)(?:\s*[-_ ]?\s*SR\s*-?\s*(\d+))?", re.IGNORECASE)
_KBL_FILE = re.compile(r"^kbl[_-]?(\d)\.?(\d+)(?:[_-]?sr-?(\d+))?\.xsd$", re.IGNORECASE)
_VEC_VERSION = re.compile(r"^\s*(\d+)\.(\d+)(?:\.(\d+))?")
_VEC_FILE = re.compile(r"^vec[_-]?v?(\d+)\.(\d+)(?:\.(\d+))?\.xsd$", re.IGNORECASE)

# lxml keeps a schema's error log on the schema object: one validation at a time.
_LOCK = threading.Lock()

_Key = tuple[int, int, int | None]


def validate(
    root: etree._Element, *, fmt: str, version: str | None, xsd_dir: str | os.PathLike[str]
) -> list[str]:
    """Validate ``root`` against the matching schema in ``xsd_dir``; return warnings.

    Parameters
    ----------
    root : lxml.etree._Element
        The parsed document.
    fmt : {"kbl", "vec"}
        Which family of schema to look for.
    version : str or None
        The document's own version string.
    xsd_dir : path-like
        Folder holding the official schemas.

    Returns
    -------
    list of str
        ``"XSD kbl24.xsd: line N: ..."`` for each of the first
        :data:`MAX_REPORTED` violations, then a count of the rest; or one
        warning saying why no validation was possible.
    """
    folder = Path(xsd_dir)
    label = fmt.upper()
    if not folder.is_dir():
        return [f"XSD folder {str(folder)!r} does not exist; {label} file not validated"]
    if version is None:
        return [f"the {label} file states no version; not validated against an XSD"]
    wanted = _parse_version(fmt, version)
    if wanted is None:
        return [f"{label} version {version!r} not understood; not validated against an XSD"]
    path, exact = _pick(folder, fmt, wanted)
    if path is None:
        return [f"no XSD for {label} {version} in {str(folder)!r}; file not validated"]
    warnings = []
    if not exact:
        warnings.append(f"no exact XSD for {label} {version}; validated against {path.name}")
    try:
        schema = _compiled(str(path.resolve()))
    except (etree.XMLSchemaParseError, etree.XMLSyntaxError, OSError) as exc:
        return [*warnings, f"XSD {path.name} could not be loaded ({exc}); file not validated"]
    with _LOCK:
        schema.validate(root.getroottree())
        errors = list(schema.error_log)
    for e in errors[:MAX_REPORTED]:
        warnings.append(f"XSD {path.name}: line {e.line}: {e.message}")
    if len(errors) > MAX_REPORTED:
        warnings.append(f"XSD {path.name}: {len(errors) - MAX_REPORTED} more violation(s)")
    return warnings


@lru_cache(maxsize=16)
def _compiled(path: str) -> etree.XMLSchema:
    """Compile a schema once per process (the VEC one is a megabyte of XSD)."""
    return etree.XMLSchema(etree.parse(path, safe_parser()))


def _parse_version(fmt: str, version: str) -> _Key | None:
    m = (_KBL_VERSION if fmt == "kbl" else _VEC_VERSION).match(version)
    if m is None:
        return None
    third = int(m.group(3)) if m.group(3) else None
    if fmt == "vec" and third is None:
        third = 0
    return int(m.group(1)), int(m.group(2)), third


def _pick(folder: Path, fmt: str, wanted: _Key) -> tuple[Path | None, bool]:
    """The best schema file for ``wanted``: exact, else same major.minor (newest)."""
    pattern = _KBL_FILE if fmt == "kbl" else _VEC_FILE
    close: list[tuple[int, Path]] = []
    for path in sorted(folder.iterdir()):
        m = pattern.match(path.name)
        if m is None or not path.is_file():
            continue
        third = int(m.group(3)) if m.group(3) else None
        if fmt == "vec" and third is None:
            third = 0
        key = (int(m.group(1)), int(m.group(2)), third)
        if key == wanted:
            return path, True
        if key[:2] == wanted[:2]:
            close.append((third or 0, path))
    if not close:
        return None, False
    return max(close, key=lambda item: item[0])[1], False
