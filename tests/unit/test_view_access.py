"""The view talks to its own page only (exoframe.view.access): token for the page and the websocket, the page's
own Origin for the websocket, and a taken port is an error naming it."""

import socket
import urllib.error
import urllib.request

import pytest

pytest.importorskip("viser")

from websockets.exceptions import InvalidStatus  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from exoframe.view.access import COOKIE, PortTaken, check_port_free, new_token, start_viser, view_url  # noqa: E402


@pytest.fixture(scope="module")
def served():
    token = new_token()
    server, gate = start_viser("127.0.0.1", 0, token)
    yield server.get_port(), token, gate
    server.stop()


def _get(url, headers=None):
    try:
        r = urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10)
        return r.status, r.headers.get("Set-Cookie") or ""
    except urllib.error.HTTPError as e:
        return e.code, ""


def _ws(url, origin):
    import viser

    try:
        with connect(url, origin=origin, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=10):
            return 101
    except InvalidStatus as e:
        return e.response.status_code


def test_page_needs_the_token(served):
    port, token, _ = served
    assert _get(f"http://127.0.0.1:{port}/")[0] == 403
    assert _get(f"http://127.0.0.1:{port}/?token=wrong")[0] == 403
    status, cookie = _get(view_url("127.0.0.1", port, token))
    assert status == 200 and cookie.startswith(f"{COOKIE}={token};") and "HttpOnly" in cookie
    assert _get(f"http://127.0.0.1:{port}/", {"Cookie": f"{COOKIE}={token}"})[0] == 200  # the page's own assets


def test_websocket_needs_token_and_own_origin(served):
    port, token, gate = served
    own = f"http://127.0.0.1:{port}"
    before = gate.refused
    assert _ws(f"ws://127.0.0.1:{port}/?token={token}", "http://evil.example") == 403
    assert _ws(f"ws://127.0.0.1:{port}/?token={token}", f"http://127.0.0.1:{port + 1}") == 403
    assert _ws(f"ws://127.0.0.1:{port}/", own) == 403
    assert gate.refused == before + 3
    assert _ws(f"ws://127.0.0.1:{port}/?token={token}", own) == 101
    assert _ws(f"ws://localhost:{port}/?token={token}", f"http://localhost:{port}") == 101


def test_taken_port_is_an_error_naming_it():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(PortTaken, match=f"port {port} on 127.0.0.1 is taken"):
            check_port_free("127.0.0.1", port)
        with pytest.raises(PortTaken, match=f"port {port}"):
            start_viser("127.0.0.1", port, new_token())


def test_run_view_on_a_taken_port_is_one_line_before_anything_starts(capsys):
    from exoframe.cli.main import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        rc = main(["run", "--profile", "profiles/demo.toml", "--duration", "0.01", "--view", str(port)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and f"port {port} on 127.0.0.1 is taken" in err[0], err
