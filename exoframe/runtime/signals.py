"""SIGINT / SIGTERM for one run, from its first line to its last: start-up, the loop, and the shutdown.

:class:`RunSignals` is installed before anything is checked or built. What a signal does depends on the phase:

* **start-up** (nothing runs yet: the profile, the output directory, the plugins being built and started): it
  raises :class:`StartupInterrupted` (a ``KeyboardInterrupt``) where the main thread is; every start-up step
  that acquired something releases it on the way out (``build_session`` closes each plugin it built, so a motor
  already enabled is disabled), and the run ends with exit code 130 before its first engaged tick;
* **running** (:meth:`RunSignals.running`: the session exists): the e-stop latches (source ``sigint`` /
  ``sigterm``) and the loop stops after the current tick; if it arrives while the stations are still starting,
  the loop stops before its first tick;
* **shutdown** (:meth:`RunSignals.shutdown`: the loop has ended, the outputs are being written): it is counted
  and said on stderr, and the outputs are finished (``summary.json`` and ``report.md`` are complete). A third
  signal there raises ``KeyboardInterrupt``: an operator who insists gets the process back.

:func:`checkpoint` marks the start-up steps. With ``EXOFRAME_SIGNAL_AT=<step>[:SIGTERM]`` in the environment the
process sends itself the signal at that step (a test hook: deterministic points, no sleeps); without it a
checkpoint is one dictionary lookup.
"""

from __future__ import annotations

import os
import signal
import sys

#: the environment variable naming the start-up step at which the process signals itself (tests)
SIGNAL_AT_ENV = "EXOFRAME_SIGNAL_AT"
#: the steps :func:`checkpoint` marks, in the order a run passes them (``exoframe run``, in-process)
STARTUP_STEPS = ("args", "profile", "out_dir", "build:clock", "build:slave", "build:slave_started",
                 "build:mapping", "build:master_device", "build:feedback", "build:master_safety",
                 "build:recorder", "loop:started")


class StartupInterrupted(KeyboardInterrupt):
    """A signal arrived while the run was starting: it ends before its first engaged tick (exit code 130)."""


def checkpoint(step: str) -> None:
    """Mark start-up step ``step``; sends this process the signal the environment asks for at that step."""
    spec = os.environ.get(SIGNAL_AT_ENV)
    if not spec:
        return
    name, _, sig = spec.rpartition(":")
    if not sig.startswith("SIG"):  # no signal named: SIGINT
        name, sig = spec, "SIGINT"
    if name == step:
        os.kill(os.getpid(), getattr(signal, sig))


class RunSignals:
    """The run's SIGINT / SIGTERM handler (see the module docstring). Install from the main thread."""

    def __init__(self) -> None:
        self.session = None
        self.phase = "startup"
        self.received: list[str] = []
        self._old: dict = {}

    def install(self) -> RunSignals:
        """Replace the SIGINT / SIGTERM handlers (restored by :meth:`restore`)."""
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handle)
        return self

    def running(self, session) -> None:
        """The session exists: a signal from now on e-stops it and stops the loop."""
        self.session = session
        self.phase = "running"
        if self.received:  # one arrived between the build and this call: stop before the first tick
            self._stop(self.received[-1])

    def shutdown(self) -> None:
        """The loop has ended: a signal now lets the outputs finish."""
        self.phase = "shutdown"

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()

    def _stop(self, name: str) -> None:
        s = self.session
        s.estop.trigger(name, s.clock.now())
        s.request_stop(name)

    def _handle(self, signum, frame) -> None:  # noqa: ARG002
        name = signal.Signals(signum).name.lower()
        self.received.append(name)
        if self.phase == "startup":
            raise StartupInterrupted(f"{name} during start-up")
        if self.phase == "running":
            self._stop(name)
            return
        late = sum(1 for _ in self.received) - 1
        if late >= 3:
            raise KeyboardInterrupt(f"{name} during shutdown (again)")
        print(f"{name}: finishing the run's outputs first (send it twice more to abandon them)", file=sys.stderr,
              flush=True)
