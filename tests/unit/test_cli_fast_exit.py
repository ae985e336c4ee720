"""``exoframe run`` ends its process without the interpreter's teardown (exoframe.cli.main.exit_without_teardown),
but only after what a normal exit does that matters: the atexit handlers and the flush of stdout / stderr."""

import subprocess
import sys
import textwrap

from exoframe.cli.main import main


def _child(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=60)


def test_the_exit_runs_the_atexit_handlers_flushes_and_keeps_the_code():
    p = _child("""
        import atexit, sys
        from exoframe.cli.main import exit_without_teardown
        atexit.register(lambda: print("atexit ran", flush=True))
        print("buffered", end="")  # no newline, no flush: lost if the exit skipped the flush
        print("err", end="", file=sys.stderr)
        exit_without_teardown(7)
        print("not reached")
    """)
    assert p.returncode == 7, p.stderr
    assert p.stdout == "bufferedatexit ran\n"
    assert p.stderr == "err"


def test_a_running_non_daemon_thread_gets_the_normal_exit():
    """The normal exit waits for it: so does this one (it returns, and the interpreter exits as usual)."""
    p = _child("""
        import threading, time
        from exoframe.cli.main import exit_without_teardown
        t = threading.Thread(target=lambda: (time.sleep(0.3), print("thread done", flush=True)))
        t.start()
        exit_without_teardown(5)
        print("returned", flush=True)
    """)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["returned", "thread", "done"]


def test_an_in_process_main_returns_its_code(tmp_path):
    """main(argv) called with arguments (a test, a script) is not the process's entry: it returns."""
    code = main(["run", "--clock", "sim", "--duration", "0.02", "--quiet", "--no-record", "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "summary.json").is_file()


def test_exoframe_run_as_a_process_writes_everything_and_exits_zero(tmp_path):
    """The console entry (argv None) takes the fast exit: the last line is still printed, the files are whole."""
    p = subprocess.run([sys.executable, "-m", "exoframe.cli.main", "run", "--clock", "sim", "--duration", "0.1",
                        "--quiet", "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.rstrip().splitlines()[-1] == f"report written to {tmp_path.resolve()}"
    for name in ("summary.json", "report.md", "trace.csv", "tracking.png", "master.png", "run.mcap"):
        assert (tmp_path / name).stat().st_size > 0, name
