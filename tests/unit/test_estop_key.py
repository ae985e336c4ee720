"""The e-stop key works through a real pseudo-terminal, and the terminal settings come back."""

import os
import pty
import termios
import time

from exoframe.cli.estop_key import EstopKeyListener


class _Stream:
    def __init__(self, fd):
        self.fd = fd

    def fileno(self):
        return self.fd


def test_space_on_a_tty_triggers_and_terminal_is_restored():
    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    hits = []
    with EstopKeyListener(lambda: hits.append(time.monotonic()), _Stream(slave)) as lis:
        assert lis.enabled
        os.write(master, b"x")  # not an e-stop key
        time.sleep(0.2)
        assert hits == []
        os.write(master, b" ")
        deadline = time.monotonic() + 2.0
        while not hits and time.monotonic() < deadline:
            time.sleep(0.01)
    assert len(hits) == 1
    assert termios.tcgetattr(slave) == before
    os.close(master)
    os.close(slave)


def test_not_a_tty_is_a_no_op(tmp_path):
    f = open(tmp_path / "in.txt", "w+")
    with EstopKeyListener(lambda: None, f) as lis:
        assert not lis.enabled
    f.close()
