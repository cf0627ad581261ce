"""The live view's HTTP server: the standard library's, GET only, its connections held by a
Gate until each has sent a whole request, then answered by a bounded pool of threads.

It serves one page (static/), plotly.js from the installed plotly package, and JSON from
RunIndex. Nothing it answers is read from a path a request names: runs are looked up by id
among those found below the folder. Off the loopback interface every request must carry
the token (query `token=`, then a cookie the page keeps, or `Authorization: Bearer`). Every
request must name the server in its Host header (see allowed_hosts)."""

from __future__ import annotations

import hmac
import io
import ipaddress
import json
import math
import sys
from http import HTTPStatus
from http.cookies import SimpleCookie
from http.server import BaseHTTPRequestHandler, HTTPServer
from importlib.resources import files
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from gaitctl.core.errors import GaitctlError, InputError

from .gate import Gate
from .groups import groups
from .runs import RunIndex
from .sessions import sessions

STATIC = {"/": ("index.html", "text/html; charset=utf-8"), "/static/app.js": ("app.js", "text/javascript"),
          "/static/style.css": ("style.css", "text/css")}
_COOKIE = "gaitctl_token"
_HEADERS = {"X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer", "X-Frame-Options": "DENY",
            "Content-Security-Policy": "default-src 'self'; script-src 'self' 'unsafe-eval'; "  # plotly's WebGL
                                       "style-src 'self' 'unsafe-inline'; img-src 'self' data:"}  # traces compile


def plotly_js() -> bytes:
    try:
        import plotly
    except ImportError:
        raise GaitctlError("gaitctl serve draws its charts with plotly: pip install 'gaitctl[serve]'") from None
    return (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").read_bytes()


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def allowed_hosts(host: str, port: int) -> frozenset[str] | None:
    """The Host headers answered: a loopback name or the address bound, with the port. A page
    of another site could otherwise read the runs through a name of its own pointed at
    127.0.0.1 (DNS rebinding). Bound to every address, the names the server is reached by are
    unknown: None, any Host, and the token (required there) guards it."""
    if host in ("", "0.0.0.0", "::"):
        return None
    names = {"localhost", "127.0.0.1", "[::1]", f"[{host}]" if ":" in host else host}
    ports = (f":{port}", "") if port == 80 else (f":{port}",)  # port 80 may go unnamed
    return frozenset(name.lower() + suffix for name in names for suffix in ports)


def _finite(value: Any) -> Any:
    """Strict JSON for the browser: a non-finite number (a lost reading) becomes null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


REQUEST_TIMEOUT = 10.0  # seconds a connection may take to send a request (or stay idle between two)
CONNECTIONS = 1000  # open at once; beyond, a new one is closed at once (under the usual 1,024 descriptors)
WORKERS = 64  # requests answered at once; a whole request beyond waits for one in turn
_BUSY = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"


class LiveView(HTTPServer):
    request_queue_size = 128  # connections the kernel holds before they are accepted

    def __init__(self, root: Path, host: str = "127.0.0.1", port: int = 8050, token: str | None = None, *,
                 timeout: float = REQUEST_TIMEOUT, connections: int = CONNECTIONS, workers: int = WORKERS):
        if not is_loopback(host) and not token:
            raise InputError(f"--host {host}: serving beyond this machine needs --token-file FILE "
                             "(a secret of 16 or more characters, readable only by you)")
        self.index = RunIndex(root)
        self.token = token
        self.assets = {path: ((files(__package__) / "static" / name).read_bytes(), kind)
                       for path, (name, kind) in STATIC.items()}
        self.assets["/static/plotly.min.js"] = (plotly_js(), "text/javascript")
        super().__init__((host, port), Handler)
        self.hosts = allowed_hosts(host, self.server_address[1])  # port 0 is known once bound
        self.request_timeout = timeout
        self.gate = Gate(self._answer, timeout=timeout, limit=connections, workers=workers)

    def process_request(self, request: Any, client_address: Any) -> None:
        """A new connection, to the gate; refused at once when as many as it holds are open."""
        if not self.gate.admit(request, client_address):
            try:
                request.setblocking(False)
                request.send(_BUSY)
            except OSError:
                pass
            self.shutdown_request(request)

    def _answer(self, connection: Any, client_address: Any, head: bytes, rest: bytes) -> None:
        """One request, whose head the gate has read whole; the connection back to the gate
        when it is kept alive."""
        try:
            kept = not Handler(connection, client_address, self, head).close_connection
        except Exception:  # noqa: BLE001 - as socketserver does: printed, the connection closed
            self.handle_error(connection, client_address)
            kept = False
        if kept:
            self.gate.wait(connection, client_address, rest)
        else:
            self.gate.close(connection)

    def server_close(self) -> None:
        super().server_close()
        self.gate.stop()

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A browser that closes its connection mid-answer (a tab closed, a reload) or stops
        reading it for the request timeout is no error of the server's: it is not printed.
        Anything else is, as socketserver does."""
        if isinstance(sys.exc_info()[1], (ConnectionResetError, BrokenPipeError, ConnectionAbortedError, TimeoutError)):
            return
        super().handle_error(request, client_address)


class Handler(BaseHTTPRequestHandler):
    """Answers the one request the gate read, then leaves the connection to the server."""

    server: LiveView
    protocol_version = "HTTP/1.1"

    def __init__(self, request: Any, client_address: Any, server: LiveView, head: bytes):
        self._head = head
        super().__init__(request, client_address, server)

    def setup(self) -> None:
        self.timeout = self.server.request_timeout  # a client that stops reading its answer
        super().setup()
        self.rfile.close()
        self.rfile = io.BytesIO(self._head)

    def handle(self) -> None:
        self.close_connection = True  # unless the request keeps it alive
        self.handle_one_request()

    def log_message(self, format: str, *args: Any) -> None:  # the console stays for the URL and errors
        pass

    def do_GET(self) -> None:
        url = urlsplit(self.path)
        query = parse_qs(url.query)
        if not self._host_known():
            return self._send(HTTPStatus.FORBIDDEN, b"unknown Host header: open the address gaitctl serve printed",
                              "text/plain; charset=utf-8")
        if not self._authorised(query):
            return self._send(HTTPStatus.UNAUTHORIZED, b"a token is needed: open the URL with ?token=...",
                              "text/plain; charset=utf-8")
        if url.path in self.server.assets:
            body, kind = self.server.assets[url.path]
            return self._send(HTTPStatus.OK, body, kind, cache=url.path.startswith("/static/"))
        if url.path == "/api/runs":
            index = self.server.index
            runs = index.overview()
            return self._json({"root": str(index.root), "runs": runs, "sessions": sessions(index.root),
                               "groups": groups(index.root, runs)})
        if url.path == "/api/run":
            answer = self.server.index.since(query.get("id", [""])[0], query.get("version", [""])[0])
            if answer is None:
                return self._send(HTTPStatus.NOT_FOUND, b"no such run", "text/plain; charset=utf-8")
            return self._json(answer)
        if url.path == "/api/posterior":
            found = self.server.index.posterior(query.get("id", [""])[0])
            if found is None:
                return self._send(HTTPStatus.NOT_FOUND, b"no such run", "text/plain; charset=utf-8")
            return self._json(found)
        self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain; charset=utf-8")

    def do_HEAD(self) -> None:
        self.do_GET()

    def _refuse(self) -> None:
        self.close_connection = True  # a body may follow, which is not read
        self._send(HTTPStatus.METHOD_NOT_ALLOWED, b"read-only", "text/plain; charset=utf-8", extra={"Allow": "GET, HEAD"})

    do_POST = do_PUT = do_DELETE = do_PATCH = _refuse

    def _host_known(self) -> bool:
        hosts = self.server.hosts
        return hosts is None or self.headers.get("Host", "").strip().lower() in hosts

    def _authorised(self, query: dict[str, list[str]]) -> bool:
        token = self.server.token
        if token is None:
            return True
        offered = [*query.get("token", [])]
        cookie = SimpleCookie(self.headers.get("Cookie", ""))
        if _COOKIE in cookie:
            offered.append(cookie[_COOKIE].value)
        bearer = self.headers.get("Authorization", "")
        if bearer.startswith("Bearer "):
            offered.append(bearer[7:])
        return any(hmac.compare_digest(o.encode(), token.encode()) for o in offered)

    def _json(self, data: dict[str, Any]) -> None:
        self._send(HTTPStatus.OK, json.dumps(_finite(data), allow_nan=False).encode(), "application/json")

    def _send(self, status: HTTPStatus, body: bytes, kind: str, *, cache: bool = False,
              extra: dict[str, str] | None = None) -> None:
        self.send_response(status)
        headers = {**_HEADERS, "Content-Type": kind, "Content-Length": str(len(body)),
                   "Cache-Control": "max-age=3600" if cache else "no-store", **(extra or {})}
        if self.server.token and "token" in parse_qs(urlsplit(self.path).query) and status == HTTPStatus.OK:
            headers["Set-Cookie"] = f"{_COOKIE}={self.server.token}; HttpOnly; SameSite=Strict; Path=/"
        for name, value in headers.items():
            self.send_header(name, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)
