"""API keys and tenants: ``LOOM_API_KEYS``.

Format: ``tenant:key`` pairs separated by commas (``plant-a:s3cret,plant-b:0ther``),
or ``@/path/to/file`` naming a file with one ``tenant:key`` per line (``#``
comments and blank lines allowed). An entry ending in ``:admin``
(``ops:s3cret-ops:admin``) marks an admin key: its caller is still its tenant for
designs and jobs, but ``/metrics`` shows it the whole service's counts, where other
keys see their own tenant's. Unset: no keys, every caller is the tenant
``default`` and sees everything. Keys are compared in constant time against every
configured key and never logged or echoed.
"""

from __future__ import annotations

import hmac
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

__all__ = [
    "ADMIN_MARK",
    "DEFAULT_TENANT",
    "ApiKey",
    "ApiKeys",
    "KeyRing",
    "parse_api_key_entries",
    "parse_api_keys",
]

DEFAULT_TENANT = "default"
#: The suffix of a ``LOOM_API_KEYS`` entry that marks an admin key.
ADMIN_MARK = ":admin"


class ApiKey(NamedTuple):
    """Whose a key is, and whether it may see the whole service's metrics."""

    tenant: str
    admin: bool = False


def parse_api_keys(spec: str | None) -> dict[str, str]:
    """``key → tenant`` from the ``LOOM_API_KEYS`` text (see the module docstring).

    Raises ``ValueError`` naming the entry (never the key) when malformed.
    """
    return {key: entry.tenant for key, entry in parse_api_key_entries(spec).items()}


def parse_api_key_entries(spec: str | None) -> dict[str, ApiKey]:
    """``key → (tenant, admin)`` from the ``LOOM_API_KEYS`` text (see the module docstring).

    Raises ``ValueError`` naming the entry (never the key) when malformed.
    """
    if not spec or not spec.strip():
        return {}
    text = spec.strip()
    if text.startswith("@"):
        text = Path(text[1:]).read_text()
        entries = [line.strip() for line in text.splitlines()]
    else:
        entries = [part.strip() for part in text.split(",")]
    keys: dict[str, ApiKey] = {}
    for number, entry in enumerate(entries, 1):
        if not entry or entry.startswith("#"):
            continue
        admin = entry.endswith(ADMIN_MARK)
        tenant, sep, key = entry.removesuffix(ADMIN_MARK).partition(":")
        tenant, key = tenant.strip(), key.strip()
        if not sep or not tenant or len(key) < 8:
            raise ValueError(
                f"LOOM_API_KEYS entry {number} must be tenant:key with a key of 8+ characters"
            )
        if key in keys:
            raise ValueError(f"LOOM_API_KEYS entry {number} repeats a key")
        keys[key] = ApiKey(tenant, admin)
    return keys


class KeyRing:
    """Looks a presented key up in constant time (no early exit, no length leak)."""

    def __init__(self, keys: Mapping[str, str | ApiKey]) -> None:
        self._keys = [
            (k.encode(), v if isinstance(v, ApiKey) else ApiKey(v)) for k, v in keys.items()
        ]

    @property
    def enabled(self) -> bool:
        return bool(self._keys)

    def entry_of(self, presented: str | None) -> ApiKey | None:
        """The presented key's tenant and mark, or ``None`` for an unknown key."""
        if presented is None:
            return None
        given = presented.encode()
        found = None
        for key, entry in self._keys:
            if hmac.compare_digest(key, given):
                found = entry
        return found

    def tenant_of(self, presented: str | None) -> str | None:
        entry = self.entry_of(presented)
        return None if entry is None else entry.tenant


class ApiKeys:
    """ASGI middleware: with keys configured, every path but the health checks needs
    ``X-API-Key``; the caller's tenant goes into ``scope["state"]["tenant"]``, and whether
    it is an admin (every caller is, without keys) into ``scope["state"]["admin"]``."""

    OPEN_PATHS = frozenset({"/healthz", "/readyz"})

    def __init__(self, app: Any, *, ring: KeyRing) -> None:
        self.app = app
        self.ring = ring

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        if not self.ring.enabled:
            state["tenant"], state["admin"] = DEFAULT_TENANT, True
        elif scope.get("path") not in self.OPEN_PATHS:
            presented = dict(scope.get("headers", [])).get(b"x-api-key")
            entry = self.ring.entry_of(None if presented is None else presented.decode("latin-1"))
            if entry is None:
                await _unauthorised(send, missing=presented is None)
                return
            state["tenant"], state["admin"] = entry
        await self.app(scope, receive, send)


async def _unauthorised(send: Any, *, missing: bool) -> None:
    what = "no X-API-Key header" if missing else "the X-API-Key is not valid"
    body = json.dumps(
        {
            "type": "about:blank",
            "title": "Unauthorised",
            "status": 401,
            "detail": f"{what}; send a key of LOOM_API_KEYS in X-API-Key",
            "errors": [{"pointer": "X-API-Key", "message": what}],
        }
    ).encode()
    await send(
        {
            "type": "http.response.start",
            "status": 401,
            "headers": [
                (b"content-type", b"application/problem+json"),
                (b"content-length", str(len(body)).encode()),
                (b"www-authenticate", b'ApiKey header="X-API-Key"'),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
