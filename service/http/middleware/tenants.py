"""API keys and tenants: ``LOOM_API_KEYS``.

Format: ``tenant:key`` pairs separated by commas (``plant-a:s3cret,plant-b:0ther``),
or ``@/path/to/file`` naming a file with one ``tenant:key`` per line (``#``
comments and blank lines allowed). Unset: no keys, every caller is the tenant
``default``. Keys are compared in constant time against every configured key
and never logged or echoed.
"""

from __future__ import annotations

import hmac
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_TENANT", "ApiKeys", "KeyRing", "parse_api_keys"]

DEFAULT_TENANT = "default"


def parse_api_keys(spec: str | None) -> dict[str, str]:
    """``key → tenant`` from the ``LOOM_API_KEYS`` text (see the module docstring).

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
    keys: dict[str, str] = {}
    for number, entry in enumerate(entries, 1):
        if not entry or entry.startswith("#"):
            continue
        tenant, sep, key = entry.partition(":")
        tenant, key = tenant.strip(), key.strip()
        if not sep or not tenant or len(key) < 8:
            raise ValueError(
                f"LOOM_API_KEYS entry {number} must be tenant:key with a key of 8+ characters"
            )
        if key in keys:
            raise ValueError(f"LOOM_API_KEYS entry {number} repeats a key")
        keys[key] = tenant
    return keys


class KeyRing:
    """Looks a presented key up in constant time (no early exit, no length leak)."""

    def __init__(self, keys: Mapping[str, str]) -> None:
        self._keys = [(k.encode(), t) for k, t in keys.items()]

    @property
    def enabled(self) -> bool:
        return bool(self._keys)

    def tenant_of(self, presented: str | None) -> str | None:
        if presented is None:
            return None
        given = presented.encode()
        found = None
        for key, tenant in self._keys:
            if hmac.compare_digest(key, given):
                found = tenant
        return found


class ApiKeys:
    """ASGI middleware: with keys configured, every path but the health checks needs
    ``X-API-Key``; the caller's tenant goes into ``scope["state"]["tenant"]``."""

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
            state["tenant"] = DEFAULT_TENANT
        elif scope.get("path") not in self.OPEN_PATHS:
            presented = dict(scope.get("headers", [])).get(b"x-api-key")
            tenant = self.ring.tenant_of(None if presented is None else presented.decode("latin-1"))
            if tenant is None:
                await _unauthorised(send, missing=presented is None)
                return
            state["tenant"] = tenant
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
