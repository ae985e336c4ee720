"""Who may talk to a view: its own page only, with the session's token (as Jupyter does).

viser serves the page and its websocket with no credential, so any web page the operator has open could read the
session through the browser (a cross-site websocket: a browser sends it with the foreign page's ``Origin``).
:func:`start_viser` starts viser's server with a check in front of its request handler:

* **token**: a per-session secret (:func:`new_token`, 32 bytes of ``secrets``) in the URL the run prints
  (``http://127.0.0.1:PORT/?token=...``). A request with it (or with the cookie the first one sets:
  ``HttpOnly; SameSite=Strict``, so the page's own assets and websocket carry it) is served; any other page or
  websocket request gets HTTP 403.
* **Origin and Host**: a websocket's ``Origin`` must be the view's own ``http://HOST:PORT`` (with ``localhost``
  for a loopback bind), and its ``Host`` header one of those names (a DNS-rebound name fails here); else 403.
  Bound to another address (``--view-host``), the ``Origin`` must match the ``Host`` the browser used.
* **port**: the port asked for is the port served. A taken port is an error naming it (viser would silently
  move to the next one); port 0 asks for any free one, and the URL printed is the one actually bound.
"""

from __future__ import annotations

import contextlib
import errno
import hmac
import http
import secrets
import socket
from urllib.parse import parse_qs, urlsplit

from exoframe.exceptions import ConfigError

#: the environment variable that hands the token to the view's process (not its argv: other users can read that)
TOKEN_ENV = "EXOFRAME_VIEW_TOKEN"
#: the URL's query parameter and the cookie that carry the token
TOKEN_PARAM = "token"
COOKIE = "exoframe_view_token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost")


def new_token() -> str:
    """A fresh per-session token (URL-safe text)."""
    return secrets.token_urlsafe(32)


def view_url(host: str, port: int, token: str) -> str:
    """The page's address with its token."""
    shown = "127.0.0.1" if host in ("", "0.0.0.0") else host
    return f"http://{shown}:{port}/?{TOKEN_PARAM}={token}"


class PortTaken(ConfigError):
    """The view's port is in use (a one-line error naming it)."""


def check_port_free(host: str, port: int) -> None:
    """Raise :class:`PortTaken` if ``port`` (non-zero) cannot be bound on ``host``."""
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host or "0.0.0.0", port))
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise PortTaken(f"view: port {port} on {host} is taken; choose another with --view PORT (or "
                                f"--port), or 0 for any free one") from None
            raise


class ViewGate:
    """The check in front of viser's request handler (see the module docstring)."""

    def __init__(self, token: str, host: str, port: int) -> None:
        self.token, self.host, self.port = token, host, port
        self.refused = 0

    def _names(self) -> tuple[str, ...]:
        if self.host in LOOPBACK_NAMES:
            return tuple(f"{h}:{self.port}" for h in LOOPBACK_NAMES)
        return (f"{self.host}:{self.port}",)

    def _token_ok(self, request) -> bool:
        given = parse_qs(urlsplit(request.path).query).get(TOKEN_PARAM, [""])[0]
        if given and hmac.compare_digest(given, self.token):
            return True
        for part in request.headers.get("Cookie", "").split(";"):
            k, _, v = part.strip().partition("=")
            if k == COOKIE and hmac.compare_digest(v, self.token):
                return True
        return False

    def refusal(self, request) -> str | None:
        """Why ``request`` is refused ('' never), or None when it may pass."""
        headers = request.headers
        if not self._token_ok(request):
            return "a token is required: open the URL the session printed"
        if headers.get("Upgrade", "").lower() == "websocket":
            host = headers.get("Host", "")
            origin = headers.get("Origin", "")
            names = self._names() if self.host not in ("", "0.0.0.0") else (host,)
            if host not in names or origin not in tuple(f"http://{n}" for n in names):
                return f"websocket from origin {origin or '(none)'} refused: only the view's own page may connect"
        return None

    def wrap(self, inner):
        """Viser's ``process_request`` with the check in front (and the token's cookie on the page)."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def process_request(connection, request):
            why = self.refusal(request)
            if why is not None:
                self.refused += 1
                return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", Headers([("Content-Type", "text/plain")]),
                                (why + "\n").encode())
            resp = inner(connection, request) if inner is not None else None
            if resp is not None and resp.status_code == 200:
                resp.headers["Set-Cookie"] = f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
            return resp

        return process_request


@contextlib.contextmanager
def _gated_serve(gate: ViewGate):
    """While viser starts: its ``websockets`` server gets the gate (a port viser moved on to is refused after
    the start, by :func:`start_viser`: raising in viser's thread would leave its start waiting)."""
    import websockets.asyncio.server as ws_server

    orig = ws_server.serve

    def serve(handler, host, port_attempt, **kw):
        kw["process_request"] = gate.wrap(kw.get("process_request"))
        return orig(handler, host, port_attempt, **kw)

    ws_server.serve = serve
    try:
        yield
    finally:
        ws_server.serve = orig


def start_viser(host: str, port: int, token: str):
    """A started ``viser.ViserServer`` on exactly ``host:port`` (0: any free port), gated by ``token``;
    returns ``(server, gate)``. Raises :class:`PortTaken` for a taken port."""
    import viser

    check_port_free(host, port)
    gate = ViewGate(token, host, port)
    with _gated_serve(gate):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    bound = int(server.get_port())
    if port and bound != port:  # taken between the check and the bind
        server.stop()
        raise PortTaken(f"view: port {port} on {host} is taken; choose another, or 0 for any free one")
    gate.port = bound
    return server, gate
