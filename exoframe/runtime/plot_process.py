"""The report's plots drawn in a side process: ``python -m exoframe.runtime.plot_process``, one per ``exoframe run``.

Why: matplotlib's import (~0.6 s) and the two report figures (~0.6 s) were a third of a short run's whole
process, all after its loop. :class:`PlotProcess` is started before the run's set-up: the child imports
matplotlib and :mod:`exoframe.runtime.report` (in a thread) while the loop's process loads its kernels and
builds the session, and draws the
same figures (:func:`~exoframe.runtime.report.plot_tracking`, :func:`~exoframe.runtime.report.plot_master`) from
the trace's rows sent at the end of the loop, while the loop's process waits for the trace writer: the two at
the same time, one in a forked copy of the child (:func:`_draw_both`).

Protocol: one pickled job on the child's standard input (the rows, the column names, the envelope bounds,
the title, the two paths), one JSON line on its standard output: ``{file: null | "Type: message"}`` per plot.
A plot the child could not draw (or a child that died) is drawn again in the loop's process
(:meth:`Session.write_outputs <exoframe.runtime.session.Session.write_outputs>`), so its error is raised and
recorded there exactly as without the side process. The channel's end without a job (the run failed or was
killed) ends the child.
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import threading

import numpy as np


class _Rows:
    """The trace as the plot functions read it: ``rows()``, ``index``, ``columns``."""

    def __init__(self, rows: np.ndarray, columns: list[str]) -> None:
        self._rows, self.columns = rows, list(columns)
        self.index = {c: i for i, c in enumerate(self.columns)}

    def rows(self) -> np.ndarray:
        return self._rows


class PlotProcess:
    """The loop's side of the plot process: start it early, :meth:`submit` the trace after the loop, read the
    result with :meth:`result`; :meth:`close` ends it (always call it)."""

    def __init__(self) -> None:
        from exoframe.runtime.side_process import side_process_env

        self._proc = subprocess.Popen([sys.executable, "-m", "exoframe.runtime.plot_process"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                      close_fds=True, env=side_process_env())
        self._sent = False

    def submit(self, rec, tracking_path, master_path, tau_max_nm, title: str) -> bool:
        """Send the job (the trace ``rec``'s rows); False if the child is gone (then nothing was drawn)."""
        job = {"rows": np.ascontiguousarray(rec.rows()), "columns": list(rec.columns), "title": title,
               "tau_max_nm": None if tau_max_nm is None else [float(x) for x in tau_max_nm],
               "tracking": str(tracking_path), "master": str(master_path)}
        try:
            self._proc.stdin.write(pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))
            self._proc.stdin.close()
        except OSError:  # (BrokenPipeError: the child died)
            return False
        self._sent = True
        return True

    def result(self, timeout_s: float = 120.0) -> dict:
        """``{path: None | error text}`` of the plots the child drew; ``{}`` if it drew none (died, timed out)."""
        if not self._sent:
            return {}
        import select

        out = self._proc.stdout
        if not select.select([out], [], [], timeout_s)[0]:
            return {}
        line = out.readline().decode(errors="replace").strip()
        try:
            res = json.loads(line)
        except ValueError:
            return {}
        return res if isinstance(res, dict) else {}

    def close(self) -> None:
        """End the child (drawn or not) and reap it."""
        p = self._proc
        if p.poll() is None:
            try:
                if not self._sent:
                    p.stdin.close()  # no job: the child exits at the channel's end
                p.wait(5.0)
            except (OSError, subprocess.TimeoutExpired):
                p.kill()
                p.wait()
        p.stdout.close()


def _import_plotting(box: dict) -> None:
    """Import matplotlib (Agg) and the report's plot functions.

    At the normal priority: this is set-up work (~0.7 s of CPU), done while the loop's process spends longer
    loading its kernels and building the session; at nice 19 a busy machine starved it for seconds, past the
    loop's end."""
    try:
        from exoframe.runtime import report
        from exoframe.runtime.plotting import pyplot

        pyplot()
        box["report"] = report
    except BaseException as err:  # reported per plot
        box["err"] = f"{type(err).__name__}: {err}"


def _draw(report, box: dict, job: dict, key: str) -> dict:
    """Draw the job's plot ``key`` ("tracking" or "master"); ``{path: None | "Type: message"}``."""
    path = job[key]
    if report is None:
        return {path: box.get("err", "not imported")}
    rec = _Rows(job["rows"], job["columns"])
    try:
        if key == "tracking":
            report.plot_tracking(rec, path, title=job["title"])
        else:
            report.plot_master(rec, path, job["tau_max_nm"], title=job["title"])
    except Exception as err:
        return {path: f"{type(err).__name__}: {err}"}
    return {path: None}


def _draw_both(report, box: dict, job: dict) -> dict:
    """Both plots, each in its own process where a fork is possible: this one draws ``tracking``, a forked copy
    (matplotlib already imported, nothing to start) draws ``master`` at the same time and sends its result back
    through a pipe. On a free second core the two figures (~0.25 s each) take the time of one. A fork that
    fails draws both here, one after the other; a copy that dies leaves its plot out of the result (then the
    loop's process draws it, as for any plot missing here)."""
    try:
        r, w = os.pipe()
        pid = os.fork()
    except OSError:
        return {**_draw(report, box, job, "tracking"), **_draw(report, box, job, "master")}
    if pid == 0:  # the copy: one plot, its result on the pipe, then out without any teardown
        code = 1
        try:
            os.close(r)
            os.write(w, json.dumps(_draw(report, box, job, "master")).encode())
            code = 0
        finally:
            os._exit(code)
    os.close(w)
    res = _draw(report, box, job, "tracking")
    chunks = []
    while True:
        chunk = os.read(r, 65536)
        if not chunk:
            break
        chunks.append(chunk)
    os.close(r)
    os.waitpid(pid, 0)
    try:
        res.update(json.loads(b"".join(chunks).decode(errors="replace")))
    except ValueError:  # the copy died before its result: that plot is drawn again by the loop's process
        pass
    return res


def main() -> int:
    """Import the plotting in a thread (at the normal priority: _import_plotting), read the job from standard
    input, draw both plots at once (:func:`_draw_both`), print the result."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the loop, whose process then ends this one
    box: dict = {}
    t = threading.Thread(target=_import_plotting, args=(box,), daemon=True, name="plot-imports")
    t.start()
    data = sys.stdin.buffer.read()  # this thread keeps the normal priority for the drawing
    if not data:
        return 0  # no job: the run ended before its outputs
    job = pickle.loads(data)
    t.join()  # from here this process has one thread: a fork copies nothing half-done
    res = _draw_both(box.get("report"), box, job)
    sys.stdout.write(json.dumps(res) + "\n")
    sys.stdout.flush()
    os._exit(0)  # the figures are written and closed: skip tearing down matplotlib's modules (~0.3 s)


if __name__ == "__main__":
    sys.exit(main())
