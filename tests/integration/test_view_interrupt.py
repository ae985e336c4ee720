"""``exoframe view FILE`` interrupted the moment it prints its URL (what the doc-test and a script do) ends with
exit code 130 and its server stopped. Before its signal handlers were installed ahead of the URL, a SIGINT that
arrived between the two raised KeyboardInterrupt past ``view.stop()``: the view's server threads stayed alive and
the process hung until killed (one doc-test run in six on a loaded host)."""

import io
import signal
import threading

import pytest

pytest.importorskip("viser")

from exoframe.cli import view_cmd  # noqa: E402
from exoframe.cli.main import build_parser, main  # noqa: E402


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "run"
    assert main(["run", "--profile", "profiles/demo.toml", "--duration", "0.2", "--clock", "sim", "--quiet",
                 "--out", str(out)]) == 0
    return out / "run.mcap"


class _InterruptOnUrl(io.StringIO):
    """Standard output that sends this process SIGINT as soon as the view's URL is written to it."""

    def write(self, text):
        n = super().write(text)
        if "view: http://127.0.0.1:" in self.getvalue() and not getattr(self, "sent", False):
            self.sent = True
            signal.raise_signal(signal.SIGINT)  # delivered now, in this (the main) thread
        return n


def test_interrupted_at_its_url_the_view_stops_and_returns_130(recording, monkeypatch):
    before = set(threading.enumerate())
    handler = signal.getsignal(signal.SIGINT)  # (SIG_IGN in an xdist worker)
    out = _InterruptOnUrl()
    monkeypatch.setattr("sys.stdout", out)
    args = build_parser(["view", str(recording), "--port", "0"]).parse_args(["view", str(recording), "--port", "0"])
    try:
        code = view_cmd.run(args)
    except KeyboardInterrupt:
        code = "KeyboardInterrupt"  # the signal beat the handlers: the view was never stopped
    assert code == 130
    assert out.sent
    left = [t for t in threading.enumerate() if t not in before and t.is_alive()]
    for t in left:
        t.join(timeout=5.0)
    assert not [t.name for t in left if t.is_alive()], "the view's threads outlived the command"
    assert signal.getsignal(signal.SIGINT) == handler  # the caller's handler is put back
