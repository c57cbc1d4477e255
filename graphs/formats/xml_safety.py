"""Parse uploaded XML without giving it a way to hurt the service.

KBL and VEC documents never need a document type declaration, so any
``<!DOCTYPE`` or ``<!ENTITY`` is refused *before* the parser sees the bytes:
that turns entity-expansion bombs ("billion laughs") and external-entity
reads (XXE) into a cheap byte scan instead of something the parser has to
survive. What remains is parsed with entity resolution, DTD loading, network
access and libxml2's "huge tree" mode all off, so even a declaration that
slipped past the scan could not be expanded or fetched.

The scan has to see the characters, not just the bytes: a UTF-16 or UTF-32
document spells ``<!DOCTYPE`` with NUL bytes in between, so wide encodings
(recognised by their byte-order mark or by the XML declaration's first bytes)
are decoded before scanning, and XML with NUL bytes in an encoding we cannot
name is refused. So is XML whose declaration names any other encoding than
those the scan reads correctly — UTF-8 (and its subset US-ASCII) or
ISO-8859-1 for byte documents, UTF-16 or UTF-32 for wide ones — because in
UTF-7, EBCDIC or ISO-2022 a declaration is not spelt in ASCII bytes
(UTF-7 writes ``<`` as ``+ADw-``) and the scan would be blind to it.
"""

from __future__ import annotations

import codecs
import re

from lxml import etree

from schemas.errors import MalformedTopology, TooLarge, UnsafeDocument, UnsupportedFormat

__all__ = ["DEFAULT_MAX_BYTES", "check_size", "parse_xml", "refuse_declarations", "safe_parser"]

#: Largest upload :func:`parse_xml` accepts unless told otherwise (64 MiB).
DEFAULT_MAX_BYTES = 64 * 1024 * 1024

_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_DECLARATION_TEXT = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_ENCODING_DECLARED = re.compile(
    r"\A\s*<\?xml\s[^>]*?\bencoding\s*=\s*[\"']([^\"']*)[\"']", re.IGNORECASE
)
# Declared encodings the scan reads correctly, by kind of document (names normalised:
# lower case, no "-" or "_").
_SCANNABLE: dict[bool, frozenset[str]] = {
    False: frozenset({"utf8", "usascii", "ascii", "iso88591", "latin1"}),
    True: frozenset({"utf16", "utf16le", "utf16be", "utf32", "utf32le", "utf32be"}),
}
# libxml2 appends the position to its message; we report it ourselves.
_POSITION_SUFFIX = re.compile(r",\s*line \d+,\s*column \d+\s*$")

# Order matters: the UTF-32-LE mark starts with the UTF-16-LE one.
_BOMS: tuple[tuple[bytes, str], ...] = (
    (codecs.BOM_UTF32_LE, "utf-32-le"),
    (codecs.BOM_UTF32_BE, "utf-32-be"),
    (codecs.BOM_UTF8, "utf-8"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)
# How ``<?`` (or ``<`` and a letter) starts in a wide encoding without a BOM
# (XML 1.0, appendix F).
_WIDE_STARTS: tuple[tuple[bytes, str], ...] = (
    (b"\x3c\x00\x00\x00", "utf-32-le"),
    (b"\x00\x00\x00\x3c", "utf-32-be"),
    (b"\x3c\x00", "utf-16-le"),
    (b"\x00\x3c", "utf-16-be"),
)


def safe_parser() -> etree.XMLParser:
    """A fresh parser that resolves nothing and fetches nothing.

    A new parser per document, because lxml parsers keep state (their error
    log) and the service parses uploads concurrently.

    Returns
    -------
    lxml.etree.XMLParser
        A parser with entities, DTDs and network access off.
    """
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_blank_text=False,
    )


def check_size(content: bytes, *, max_bytes: int) -> None:
    """Refuse ``content`` above ``max_bytes`` before any work is spent on it.

    Parameters
    ----------
    content : bytes
        The whole upload.
    max_bytes : int
        Largest size accepted, in bytes.

    Raises
    ------
    UnsupportedFormat
        If the input is larger than the limit.
    """
    if len(content) > max_bytes:
        raise TooLarge(
            f"input is {len(content):,} bytes, above the limit of {max_bytes:,} bytes",
            field="$",
        )


def refuse_declarations(content: bytes) -> None:
    """Refuse any DOCTYPE or ENTITY declaration, in whatever encoding.

    Parameters
    ----------
    content : bytes
        The whole XML document, undecoded.

    Raises
    ------
    UnsupportedFormat
        If the document declares a DOCTYPE or an ENTITY, contains NUL bytes in
        an encoding that cannot be told from its first bytes, or declares an
        encoding the scan cannot read (see the module notes).
    """
    encoding = wide_encoding(content)
    _refuse_unscannable_encoding(content, encoding)
    if encoding is None:
        if b"\x00" in content:
            raise UnsupportedFormat(
                "XML contains NUL bytes but no byte-order mark saying it is UTF-16/32",
                field="$",
            )
        match = _DECLARATION.search(content)
        found = None if match is None else match.group(1).decode("ascii").upper()
    else:
        try:
            text = content.decode(encoding)
        except UnicodeDecodeError as exc:
            raise UnsupportedFormat(
                f"XML looks like {encoding} but does not decode as it: {exc.reason} "
                f"at byte {exc.start}",
                field="$",
            ) from None
        text_match = _DECLARATION_TEXT.search(text)
        found = None if text_match is None else text_match.group(1).upper()
    if found is not None:
        raise UnsafeDocument(
            f"XML with a {found} declaration is refused: KBL and VEC never need one, and "
            "entity declarations are how entity-expansion and external-entity attacks work",
            field="$",
        )


def _refuse_unscannable_encoding(content: bytes, wide: str | None) -> None:
    """Refuse an XML declaration naming an encoding the byte scan would misread."""
    head = content[:1024]
    text = head.decode(wide, errors="ignore") if wide else head.decode("latin-1")
    match = _ENCODING_DECLARED.match(text.lstrip("\ufeff\xef\xbb\xbf"))
    if match is None:
        return
    declared = match.group(1)
    if re.sub(r"[-_\s]", "", declared).lower() not in _SCANNABLE[wide is not None]:
        expected = "UTF-16 or UTF-32" if wide else "UTF-8 (or US-ASCII, ISO-8859-1)"
        raise UnsupportedFormat(
            f"XML declared as encoding {declared[:40]!r} is refused: KBL and VEC files are "
            f"read as {expected} here, the encodings whose markup can be checked before parsing",
            field="$",
        )


def wide_encoding(content: bytes) -> str | None:
    """The UTF-16/32 codec ``content`` is in, or ``None`` for ASCII-compatible bytes.

    A UTF-8 byte-order mark also gives ``None``: UTF-8 can be scanned as bytes.

    Parameters
    ----------
    content : bytes
        The document's bytes (only its first few are looked at).

    Returns
    -------
    str or None
        ``"utf-16-le"``, ``"utf-16-be"``, ``"utf-32-le"`` … from a byte-order mark or
        the byte pattern of ``<``; ``None`` for ASCII-compatible bytes.
    """
    for bom, codec in _BOMS:
        if content.startswith(bom):
            return None if codec == "utf-8" else codec
    for start, codec in _WIDE_STARTS:
        if content.startswith(start):
            return codec
    return None


def parse_xml(content: bytes, *, max_bytes: int = DEFAULT_MAX_BYTES) -> etree._Element:
    """Size-check, scan and parse ``content``; return the root element.

    Parameters
    ----------
    content : bytes
        The whole document, as uploaded.
    max_bytes : int, optional
        Largest document accepted.

    Returns
    -------
    lxml.etree._Element
        The root element; ``sourceline`` is kept on every element so later
        errors can point at the line.

    Raises
    ------
    UnsupportedFormat
        If the document is too large, declares a DOCTYPE/ENTITY, or is in an
        encoding we cannot scan.
    InvalidTopology
        If the XML is malformed; the message gives the line and column.
    """
    check_size(content, max_bytes=max_bytes)
    refuse_declarations(content)
    try:
        return etree.fromstring(content, safe_parser())
    except etree.XMLSyntaxError as exc:
        line, column = exc.position if exc.position else (exc.lineno, 0)
        message = _POSITION_SUFFIX.sub("", exc.msg or str(exc)).strip()
        raise MalformedTopology(
            f"malformed XML at line {line}, column {column}: {message}",
            field="$",
        ) from None
