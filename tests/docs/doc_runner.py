"""Runs a doc-test plan in one process: ``python doc_runner.py PLAN.json RESULTS.json`` in the sandbox directory.

Each ``call`` step runs ``exoframe.cli.main.main(argv)`` here (one interpreter for all of them: the imports are
paid once), its file descriptors 1 and 2 captured (child processes' output included). A ``serve`` step and a
``pair`` of steps run as ``python -m exoframe.cli.main`` processes. A step fails on an exception escaping
``main`` (a crash: its traceback is kept), on an exit code it does not accept, or on missing expected text.

``DOCTEST_PLANT=module:function`` replaces that function with one raising ``AttributeError`` before the runs:
the doc-test's own test plants the crash ``exoframe replay`` once had and checks it is reported.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import traceback


def _plant(spec: str) -> None:
    mod, fn = spec.split(":")

    def crash(*a, **k):
        raise AttributeError("'Namespace' object has no attribute 'realtime' (planted by the doc-test)")

    setattr(importlib.import_module(mod), fn, crash)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _call(argv: list[str]) -> tuple[int | None, str, str]:
    """(exit code or None on a crash, output, traceback)."""
    from exoframe.cli.main import main

    with tempfile.TemporaryFile("w+") as cap:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(cap.fileno(), 1)
        os.dup2(cap.fileno(), 2)
        rc, tb = None, ""
        try:
            rc = int(main(argv) or 0)
        except SystemExit as ex:
            rc = ex.code if isinstance(ex.code, int) else (0 if ex.code is None else 1)
            if not isinstance(ex.code, int) and ex.code is not None:
                print(ex.code, file=sys.stderr)
        except BaseException:  # noqa: BLE001 - a crash is what this reports
            tb = traceback.format_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
        cap.seek(0)
        return rc, cap.read(), tb


def _spawn(argv):
    return subprocess.Popen([sys.executable, "-m", "exoframe.cli.main", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _serve(argv: list[str], ready: str, timeout_s: float = 120.0) -> tuple[int | None, str, str]:
    p = _spawn(argv)
    out, t_end = [], time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        line = p.stdout.readline()
        if not line:
            break
        out.append(line)
        if ready in line:
            p.send_signal(signal.SIGINT)
            break
    else:
        p.kill()
    try:
        rest, _ = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        rest, _ = p.communicate()
    text = "".join(out) + rest
    if ready not in text:
        return None, text, f"never printed {ready!r}"
    rc = p.returncode
    return (0 if rc in (0, 130, -signal.SIGINT) else rc), text, ("Traceback" in text) * text


def _pair(a: list[str], b: list[str]) -> list[tuple[int | None, str, str]]:
    procs = [_spawn(a), _spawn(b)]
    res = []
    for p in procs:
        try:
            out, _ = p.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        res.append((p.returncode, out, "Traceback" in out and out or ""))
    return res


def main() -> int:
    plan_path, results_path = sys.argv[1], sys.argv[2]
    plan = json.loads(open(plan_path).read())
    if os.environ.get("DOCTEST_PLANT"):
        _plant(os.environ["DOCTEST_PLANT"])
    results = []
    for label, steps in plan:
        port = _free_port()
        steps = [{**s, "argv": [a.replace("{port}", str(port)) for a in s["argv"]]} for s in steps]
        i = 0
        while i < len(steps):
            s = steps[i]
            t0 = time.monotonic()
            if s["kind"] == "pair":
                outs = _pair(s["argv"], steps[i + 1]["argv"])
                pairs = [(s, outs[0]), (steps[i + 1], outs[1])]
                i += 2
            else:
                pairs = [(s, _serve(s["argv"], s["ready"]) if s["kind"] == "serve" else _call(s["argv"]))]
                i += 1
            for step, (rc, text, tb) in pairs:
                missing = [e for e in step["expect"] if e not in text]
                results.append({"label": label, "argv": step["argv"], "rc": rc, "ok_rc": step["rc"],
                                "output": text[-4000:], "traceback": tb, "missing": missing,
                                "seconds": round(time.monotonic() - t0, 2)})
            with open(results_path, "w") as f:
                json.dump(results, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
