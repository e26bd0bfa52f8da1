"""Who may use the shop console: the operator's own page and scripts that hold the token.

A web page from anywhere else reaches ``127.0.0.1`` too: a browser sends what another
origin asks for (a ``no-cors`` fetch, a ``text/plain`` form, an ``<img>``) and resolves a
foreign name to this PC (DNS rebinding). So every request is checked here, as an ASGI
layer in front of the whole app, before anything reads its body:

- ``Host`` must be one this server answers to (loopback names and the ones it binds):
  a rebound name is refused before the app sees it;
- a browser's ``Origin`` must be this server's own, and ``Sec-Fetch-Site`` must not say
  another site or origin (another port on 127.0.0.1 is the *same site*, not the same origin);
- every ``/api`` call carries the token in a header (``X-SFS-Token`` or ``Authorization:
  Bearer``): a header no other origin can add without a CORS preflight, which is never
  granted; only the event stream, which a browser cannot give headers, takes it as ``?token=``;
- JSON routes take ``application/json`` only and the upload ``multipart/form-data`` only;
- bodies are counted as they arrive, whatever ``Content-Length`` says.

The page itself needs the token to be served: ``/?token=T`` (the address ``sfs-cam
serve`` prints) sets an ``HttpOnly; SameSite=Strict`` cookie and redirects to ``/``, so the
token leaves the address bar; the page embeds the token for its script. The cookie opens
the page only, never the API: as the same site it travels with requests from other
ports too, so it cannot tell the operator from an attacker there.
"""

from __future__ import annotations

import hashlib
import hmac
import json
from typing import Any, Awaitable, Callable
from urllib.parse import parse_qs

__all__ = ["SECURITY_HEADERS", "BodyTooLarge", "ConsoleGuard", "page_cookie", "allowed_hosts"]

Scope = dict[str, Any]
Receive = Callable[[], Awaitable[dict[str, Any]]]
Send = Callable[[dict[str, Any]], Awaitable[None]]

#: on every response: no framing, no inline script, no referrer, no sniffing, no caching of the API
SECURITY_HEADERS = (
    (b"content-security-policy", b"default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
                                 b"connect-src 'self'; media-src 'self' data:; base-uri 'none'; form-action 'self'; "
                                 b"frame-ancestors 'none'"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-content-type-options", b"nosniff"),
    (b"cross-origin-opener-policy", b"same-origin"),
    (b"cross-origin-resource-policy", b"same-origin"),
)
_SAFE_SITES = (b"same-origin", b"none")  # Sec-Fetch-Site: the page itself, or an address typed or clicked in a terminal


def allowed_hosts(bind: str, extra: tuple[str, ...] = ()) -> frozenset[str]:
    """The host names (no port) this server answers to: loopback, the bound one, ``extra``."""
    names = {"127.0.0.1", "localhost", "[::1]", "::1"}
    if bind not in ("0.0.0.0", "::", ""):
        names.add(bind)
    names.update(extra)
    return frozenset(n.lower() for n in names)


def page_cookie(token: str, port: int | str) -> tuple[str, str]:
    """The page cookie's name (one per port: cookies ignore ports) and value (not the token)."""
    value = hmac.new(token.encode("utf-8"), b"sfs-cam console page", hashlib.sha256).hexdigest()
    return f"sfs_cam_{port}", value


def _host_name(host: str) -> str:
    """``host[:port]`` → host, lower case; ``[::1]:8765`` → ``[::1]``."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[: host.find("]") + 1] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def _same(given: bytes, token: bytes) -> bool:
    return bool(given) and hmac.compare_digest(given, token)  # bytes: any header value compares, none raises


class BodyTooLarge(Exception):
    """A request body past the limit, found while it streams in (the app answers 413)."""


class ConsoleGuard:
    """ASGI middleware: refuses what is not the operator's (see the module docstring).

    app : the console app; token : the server's token (always one); hosts : see
    :func:`allowed_hosts`; max_body : bytes a request body may have; on_refused : called
    with (path, reason) for every refusal (the server's record of attempts)
    """

    def __init__(self, app: Callable[..., Awaitable[None]], token: str, hosts: frozenset[str], max_body: int,
                 on_refused: Callable[[str, str], None] | None = None):
        if not token:
            raise ValueError("the console needs a token")
        self.app, self.token, self.hosts, self.max_body = app, token.encode("utf-8"), hosts, max_body
        self.on_refused = on_refused

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return

        async def send_secured(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = dict(message, headers=[*message.get("headers", []), *SECURITY_HEADERS])
            await send(message)

        why = self._refusal(scope)
        if why is not None:
            status, reason = why
            if self.on_refused is not None:
                self.on_refused(scope.get("path", ""), reason)
            await _plain(send_secured, status, {"error": reason})
            return
        if scope["path"] == "/" and scope["type"] == "http":
            login = self._login(scope)
            if login is not None:
                await login(send_secured)
                return
        seen = 0
        started = False

        async def counted() -> dict[str, Any]:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_body:
                    raise BodyTooLarge(f"request larger than {self.max_body // (1024 * 1024)} MB")
            return message

        async def tracked(message: dict[str, Any]) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send_secured(message)

        try:
            await self.app(scope, counted, tracked)
        except BodyTooLarge:
            if not started:
                await _plain(send_secured, 413, {"error": f"request larger than {self.max_body // (1024 * 1024)} MB"})

    def _headers(self, scope: Scope) -> dict[bytes, bytes]:
        return {k.lower(): v for k, v in scope.get("headers", [])}

    def _refusal(self, scope: Scope) -> tuple[int, str] | None:
        h = self._headers(scope)
        host = h.get(b"host", b"").decode("latin-1")
        if _host_name(host) not in self.hosts:
            return 421, f"this console does not answer to the host name {_host_name(host)!r} (a page that " \
                        "resolves a foreign name to this PC is refused)"
        origin = h.get(b"origin")
        if origin is not None and origin.decode("latin-1").lower() != f"http://{host.lower()}":
            return 403, "a request from another origin: only the console's own page may use it"
        site = h.get(b"sec-fetch-site")
        if site is not None and site not in _SAFE_SITES:
            return 403, f"a request from another page ({site.decode('latin-1')}): only the console's own page may " \
                        "use it"
        path, method = scope["path"], scope.get("method", "GET")
        if path.startswith("/api"):
            given = h.get(b"x-sfs-token") or h.get(b"authorization", b"").removeprefix(b"Bearer ").strip()
            if not given and path == "/api/events" and method == "GET":
                given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [""])[0].encode(
                    "latin-1")
            if not _same(given, self.token):
                return 401, "a valid token is needed (the X-SFS-Token header, or Authorization: Bearer)"
            if method not in ("GET", "HEAD"):
                kind = h.get(b"content-type", b"").split(b";")[0].strip().lower()
                want = b"multipart/form-data" if path == "/api/jobs" else b"application/json"
                if kind != want:
                    return 415, f"{method} {path} takes {want.decode()} only (got {kind.decode('latin-1') or 'none'})"
            length = h.get(b"content-length")
            if length is not None and (not length.isdigit() or int(length) > self.max_body):
                return 413, f"request larger than {self.max_body // (1024 * 1024)} MB"
        elif method not in ("GET", "HEAD"):
            return 405, "only the API takes requests that change anything"
        return None

    def _login(self, scope: Scope) -> Callable[[Send], Awaitable[None]] | None:
        """``/`` without the page cookie: the token in the query sets it (a redirect that
        takes the token out of the address bar); without either, a page saying how to get in.
        None: the cookie is good, serve the page."""
        h = self._headers(scope)
        port = scope.get("server", ("", ""))[1]
        name, value = page_cookie(self.token.decode("utf-8"), port)
        cookies = dict(c.strip().split("=", 1) for c in h.get(b"cookie", b"").decode("latin-1").split(";") if "=" in c)
        given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [""])[0].encode("utf-8",
                                                                                                      "replace")
        if _same(given, self.token):
            async def redirect(send: Send) -> None:
                await send({"type": "http.response.start", "status": 303, "headers": [
                    (b"location", b"/"), (b"cache-control", b"no-store"),
                    (b"set-cookie", f"{name}={value}; HttpOnly; SameSite=Strict; Path=/".encode())]})
                await send({"type": "http.response.body", "body": b""})
            return redirect
        if _same(cookies.get(name, "").encode("latin-1"), value.encode()):
            return None

        async def locked(send: Send) -> None:
            body = (b"<!doctype html><meta charset='utf-8'><title>sfs-cam console</title>"
                    b"<p>Open the address that <code>sfs-cam serve</code> printed: it carries the console's token.</p>")
            await send({"type": "http.response.start", "status": 401,
                        "headers": [(b"content-type", b"text/html; charset=utf-8"), (b"cache-control", b"no-store")]})
            await send({"type": "http.response.body", "body": body})
        return locked


async def _plain(send: Send, status: int, body: dict[str, str]) -> None:
    data = json.dumps(body, ensure_ascii=False).encode("utf-8")
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json; charset=utf-8"), (b"cache-control", b"no-store")]})
    await send({"type": "http.response.body", "body": data})
