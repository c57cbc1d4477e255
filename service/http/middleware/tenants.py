"""API keys and tenants: ``LOOM_API_KEYS``.

Format: ``tenant:key`` pairs separated by commas (``plant-a:s3cret,plant-b:0ther``),
or ``@/path/to/file`` naming a file with one ``tenant:key`` per line (``#``
comments and blank lines allowed). An entry ending in ``:admin``
(``ops:s3cret-ops:admin``) marks an admin key: its caller is still its tenant for
designs and jobs, but ``/metrics`` shows it the whole service's counts, where other
keys see their own tenant's. Unset: no keys, every caller is the tenant
``default`` and sees everything. Keys are compared in constant time against every
configured key and never logged or echoed.

The viewer (``/ui/``) is for people in a browser, who cannot send a header: there a key may
come once as ``?key=…`` (a link from the MES) or from the page's key form (``POST
/ui/session``). The service answers either with an HttpOnly, ``SameSite=Strict`` session
cookie holding a digest of the key (never the key) and a 303 to the same URL without the key;
the cookie then authorises ``/ui/`` pages and what they load. A ``/ui/`` page without a key
is an HTML page asking for one (401), not JSON. Strict cookies are not sent on the redirect
that ends a cross-site link, so that one request also gets a short-lived ``Lax`` marker: a
page that arrives with the marker but without the session reloads itself once, from our own
origin, which sends the Strict cookie.
"""

from __future__ import annotations

import hashlib
import hmac
import html
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple
from urllib.parse import parse_qsl, quote, urlencode

__all__ = [
    "ADMIN_MARK",
    "DEFAULT_TENANT",
    "SESSION_COOKIE",
    "ApiKey",
    "ApiKeys",
    "KeyRing",
    "parse_api_key_entries",
    "parse_api_keys",
    "session_token",
]

DEFAULT_TENANT = "default"
#: The suffix of a ``LOOM_API_KEYS`` entry that marks an admin key.
ADMIN_MARK = ":admin"
#: The viewer's session cookie: a digest of the key (:func:`session_token`), never the key.
SESSION_COOKIE = "loom_ui_session"
#: The marker that a cross-site link just set the session (see the module docstring).
HOP_COOKIE = "loom_ui_hop"
UI_PREFIX = "/ui"
UI_STATIC = "/ui/static/"  # the viewer's CSS and JS: no data, open like the health checks
SESSION_PATH = "/ui/session"  # where the key form posts
KEY_PARAM = "key"
_SESSION_LABEL = b"loom-ui-session-v1"
_FORM_MAX = 4096


def session_token(key: str) -> str:
    """The session cookie's value for ``key``: an HMAC-SHA256 digest, from which the key
    cannot be recovered (so the cookie is no API key), that the ring maps to the tenant."""
    return hmac.new(_SESSION_LABEL, key.encode(), hashlib.sha256).hexdigest()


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
        self._sessions = [(session_token(k.decode()).encode(), v) for k, v in self._keys]

    @property
    def enabled(self) -> bool:
        return bool(self._keys)

    def entry_of(self, presented: str | None) -> ApiKey | None:
        """The presented key's tenant and mark, or ``None`` for an unknown key."""
        if presented is None:
            return None
        return _lookup(self._keys, presented.encode())

    def entry_of_session(self, token: str | None) -> ApiKey | None:
        """The tenant and mark of a viewer session cookie's value, or ``None``."""
        return None if token is None else _lookup(self._sessions, token.encode())

    def tenant_of(self, presented: str | None) -> str | None:
        entry = self.entry_of(presented)
        return None if entry is None else entry.tenant


def _lookup(pairs: list[tuple[bytes, ApiKey]], given: bytes) -> ApiKey | None:
    """Compare against every entry (no early exit) in constant time."""
    found = None
    for key, entry in pairs:
        if hmac.compare_digest(key, given):
            found = entry
    return found


class ApiKeys:
    """ASGI middleware: with keys configured, every path but the health checks needs
    ``X-API-Key`` (``/ui/`` pages also take the viewer's session, see the module docstring);
    the caller's tenant goes into ``scope["state"]["tenant"]``, and whether it is an admin
    (every caller is, without keys) into ``scope["state"]["admin"]``."""

    OPEN_PATHS = frozenset({"/healthz", "/readyz"})

    def __init__(self, app: Any, *, ring: KeyRing) -> None:
        self.app = app
        self.ring = ring

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        path = scope.get("path", "")
        if not self.ring.enabled:
            state["tenant"], state["admin"] = DEFAULT_TENANT, True
        elif path in self.OPEN_PATHS or path.startswith(UI_STATIC):
            pass
        elif path == UI_PREFIX or path.startswith(UI_PREFIX + "/"):
            entry = await self._viewer(scope, receive, send)
            if entry is None:
                return  # answered: a redirect or the page asking for a key
            state["tenant"], state["admin"] = entry
        else:
            presented = dict(scope.get("headers", [])).get(b"x-api-key")
            entry = self.ring.entry_of(None if presented is None else presented.decode("latin-1"))
            if entry is None:
                await _unauthorised(send, missing=presented is None)
                return
            state["tenant"], state["admin"] = entry
        await self.app(scope, receive, send)

    async def _viewer(self, scope: dict[str, Any], receive: Any, send: Any) -> ApiKey | None:
        """A ``/ui/`` caller's entry, or ``None`` once this has answered the request itself."""
        path, method = scope.get("path", ""), scope.get("method", "GET")
        headers = dict(scope.get("headers", []))
        query = parse_qsl(scope.get("query_string", b"").decode("latin-1"), keep_blank_values=True)
        here = _url(scope, path, [(k, v) for k, v in query if k != KEY_PARAM])
        given = [v for k, v in query if k == KEY_PARAM]
        if given:  # a link carrying the key once: the cookie, and the URL without the key
            return await self._exchange(scope, send, given[-1], here, here)
        if path == SESSION_PATH and method == "POST":
            form = await _form(receive)
            target = _safe_next(scope, form.get("next"))
            return await self._exchange(scope, send, form.get("key", ""), target, target)
        header = headers.get(b"x-api-key")
        entry = self.ring.entry_of(None if header is None else header.decode("latin-1"))
        cookies = _cookies(headers)
        entry = entry or self.ring.entry_of_session(cookies.get(SESSION_COOKIE))
        if entry is not None:
            return entry
        if HOP_COOKIE in cookies and method == "GET":
            await _html(send, 200, _hop_page(), [_clear_hop()])
        else:
            problem = None if SESSION_COOKIE not in cookies else "that session has expired"
            await _html(send, 401, _key_page(here, problem), [])
        return None

    async def _exchange(
        self, scope: dict[str, Any], send: Any, key: str, target: str, again: str
    ) -> None:
        """Answer a presented key: the session cookie and a 303 to ``target``, or the page
        asking for a key (to come back to ``again``) when the key is not valid."""
        if self.ring.entry_of(key) is None:
            await _html(send, 401, _key_page(again, "that key is not valid"), [])
            return
        secure = "; Secure" if scope.get("scheme") == "https" else ""
        cookie = f"{SESSION_COOKIE}={session_token(key)}; Path={UI_PREFIX}; HttpOnly"
        hop = f"{HOP_COOKIE}=1; Path={UI_PREFIX}; Max-Age=60; HttpOnly; SameSite=Lax"
        await send(
            {
                "type": "http.response.start",
                "status": 303,
                "headers": [
                    (b"location", target.encode("latin-1")),
                    (b"set-cookie", f"{cookie}; SameSite=Strict{secure}".encode()),
                    (b"set-cookie", f"{hop}{secure}".encode()),
                    (b"cache-control", b"no-store"),
                    (b"content-length", b"0"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": b""})


def _page(title: str, body: str, head: str = "") -> bytes:
    """A viewer page in the viewer's style (its stylesheet is open, like the health checks)."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)} · Loom</title>"
        f'<link rel="stylesheet" href="{UI_STATIC}ui.css">{head}</head><body>'
        '<header><a class="brand" href="/ui/">Loom</a></header>'
        f"<main><h1>{html.escape(title)}</h1>{body}</main></body></html>"
    ).encode()


def _key_page(next_url: str, problem: str | None) -> bytes:
    """The form asking for a key: it posts to ``/ui/session`` and comes back to
    ``next_url`` (which never carries the key)."""
    note = f'<p class="problem" role="alert">{html.escape(problem)}.</p>' if problem else ""
    return _page(
        "API key needed",
        "<p>This service has API keys switched on (<code>LOOM_API_KEYS</code>). Enter your "
        "key to open the viewer; this browser keeps a session cookie (a digest, never the "
        f"key).</p>{note}"
        f'<form method="post" action="{SESSION_PATH}" class="key-form">'
        f'<input type="hidden" name="next" value="{html.escape(next_url, quote=True)}">'
        '<label>API key <input type="password" name="key" autocomplete="current-password" '
        'required autofocus></label> <button type="submit">Open</button></form>',
    )


def _hop_page() -> bytes:
    """Reload once from this origin (see the module docstring)."""
    return _page(
        "Opening",
        '<p>Opening the viewer… <a href="">continue</a></p>',
        head='<meta http-equiv="refresh" content="0">',
    )


def _url(scope: dict[str, Any], path: str, query: list[tuple[str, str]]) -> str:
    """``path`` (under the app's root path) with ``query``, safe for a ``Location`` header."""
    rest = urlencode(query)
    return quote(scope.get("root_path", "") + path) + (f"?{rest}" if rest else "")


def _safe_next(scope: dict[str, Any], given: str | None) -> str:
    """Where the key form returns to: a viewer URL of this service, else the design list."""
    root = scope.get("root_path", "")
    if given and given.startswith(f"{root}{UI_PREFIX}/") and "\\" not in given:
        path, _, query = given[len(root) :].partition("?")
        return _url(scope, path, parse_qsl(query, keep_blank_values=True))
    return _url(scope, f"{UI_PREFIX}/", [])


def _cookies(headers: dict[bytes, bytes]) -> dict[str, str]:
    cookies: dict[str, str] = {}
    for part in headers.get(b"cookie", b"").decode("latin-1").split(";"):
        name, sep, value = part.strip().partition("=")
        if sep:
            cookies.setdefault(name, value)
    return cookies


def _clear_hop() -> tuple[bytes, bytes]:
    return b"set-cookie", f"{HOP_COOKIE}=; Path={UI_PREFIX}; Max-Age=0; HttpOnly".encode()


async def _form(receive: Any) -> dict[str, str]:
    """The urlencoded key form (a few hundred bytes; more is not a key form: empty)."""
    body = b""
    while True:
        message = await receive()
        body += message.get("body", b"")
        if len(body) > _FORM_MAX:
            return {}
        if not message.get("more_body"):
            break
    return dict(parse_qsl(body.decode("utf-8", "replace"), keep_blank_values=True))


async def _html(send: Any, status: int, body: bytes, extra: list[tuple[bytes, bytes]]) -> None:
    headers = [
        (b"content-type", b"text/html; charset=utf-8"),
        (b"content-length", str(len(body)).encode()),
        (b"cache-control", b"no-store"),
        *extra,
    ]
    if status == 401:
        headers.append((b"www-authenticate", b'ApiKey header="X-API-Key"'))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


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
