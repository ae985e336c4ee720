"""The live view's feed and its own process without a browser: the seqlock never hands a torn write to the
reader (a writer in another process), the view's process serves the page at a lower priority, and a view
that dies never stops the run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from exoframe.view.feed import FeedBlock, FeedLayout, FeedReader

DEMO = Path(__file__).resolve().parents[2] / "profiles" / "demo.toml"


#: another process writing the seqlock protocol as fast as it can: every value and text byte of write k is k
HAMMER = """
import sys
import numpy as np
from exoframe.view.feed import TEXT_BYTES, FeedBlock, FeedLayout
fd, n_slave, writes = (int(x) for x in sys.argv[1:4])
layout = FeedLayout(n_slave)
block = FeedBlock(layout.nbytes, fd=fd)
seq = np.frombuffer(block.buffer, dtype=np.int64, count=1)
v = np.frombuffer(block.buffer, dtype=np.float64, count=layout.n_values, offset=8)
text = np.frombuffer(block.buffer, dtype=np.uint8, count=TEXT_BYTES, offset=8 + 8 * layout.n_values)
for k in range(1, writes + 1):
    seq[0] = 2 * k - 1
    v[:] = float(k)
    text[:] = k % 251
    seq[0] = 2 * k
"""


def test_reader_never_keeps_a_torn_write():
    layout = FeedLayout(7)
    block = FeedBlock(layout.nbytes)
    reader = FeedReader(block.buffer, layout)
    writer = subprocess.Popen([sys.executable, "-c", HAMMER, str(block.fd), "7", "150000"], pass_fds=(block.fd,))
    try:
        kept = 0
        while writer.poll() is None or kept == 0:
            if reader.read_raw():
                k = reader.values[0]
                assert np.all(reader.values == k), "a read mixed two writes"
                assert np.all(reader.text_bytes == int(k) % 251), "the text part mixed two writes"
                assert reader.seq == 2 * int(k)
                kept += 1
    finally:
        assert writer.wait(timeout=60) == 0
    assert kept > 100
    assert reader.torn > 0, "no read met a write under way: the test did not exercise the seqlock"


def _session(duration_s: float, clock: str = "real"):
    from exoframe.profile import load_profile
    from exoframe.runtime import RunOptions, build_session

    pytest.importorskip("exoframe_pybullet")
    pytest.importorskip("viser")
    return build_session(load_profile(DEMO), RunOptions(duration_s=duration_s, rate_hz=250.0, clock=clock))


def test_view_process_serves_the_page_at_lower_priority_and_draws_the_feed():
    from exoframe.view.live import LiveView
    from exoframe.view.view_process import NICE_INCREMENT

    s = _session(1.0)
    view = LiveView(s, lambda: None, port=0).start()
    try:
        pid = view.process.pid
        assert pid != os.getpid()
        want = min(19, os.getpriority(os.PRIO_PROCESS, 0) + NICE_INCREMENT)
        assert os.getpriority(os.PRIO_PROCESS, pid) == want
        assert view.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(view.url, timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        s.run(after_tick=view.after_tick)
    finally:
        saved = view.stop(out_dir=None)
    assert not saved  # no browser, no picture
    assert view.process is None
    assert s.ticks_done == s.n_ticks
    # the start-up state, at most 25 pictures a second of the 1 s run, and the final one
    assert 2 <= view.frames_drawn <= 2 + 26
    assert view.estops_received == 0 and not s.estop.active


def test_a_dead_view_never_stops_the_run(capfd):
    from exoframe.view.live import LiveView

    s = _session(0.6)
    view = LiveView(s, lambda: None, port=0).start()
    os.kill(view.process.pid, signal.SIGKILL)
    try:
        s.run(after_tick=view.after_tick)
    finally:
        view._estop_thread.join(timeout=5)
        assert not view.stop(out_dir=None)
    assert s.ticks_done == s.n_ticks and not s.stop_reason and not s.estop.active
    err = capfd.readouterr().err
    assert err.count("the view's process ended") == 1, err
    assert "exit code -9" in err
