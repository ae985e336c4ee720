"""Real-time scheduling of the loop's thread for a paced (real-clock) run: ``SCHED_FIFO`` where allowed.

A 1 kHz loop scheduled like every other task waits whenever the kernel gives its CPU to another one: the live
view's process, the trace writer, a compiler, a browser. ``SCHED_FIFO`` (what libfranka sets for its control
thread) puts the loop's thread ahead of every normally scheduled task, so none of them can delay a tick; the
kernel's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) still leaves the
others a share of that CPU, and they have the other cores.

The policy is set with ``SCHED_RESET_ON_FORK``: threads and processes the loop starts (a side process, a
thread a plugin opens) get normal scheduling, not the loop's. It is set when the loop starts and the thread's
previous policy is put back when it ends, on every exit path (a test runner's thread is the loop's thread in
an in-process run).

Modes (``exoframe run --realtime``):

* ``auto`` (default): ``SCHED_FIFO`` at :data:`DEFAULT_PRIORITY` where the process may (root, ``CAP_SYS_NICE``
  or an ``rtprio`` limit in ``/etc/security/limits.conf``) and has at least two CPUs (on one, a busy-waiting
  real-time loop would leave the e-stop key's thread a few per cent of it), else normal scheduling; the run's
  ``summary.json`` says which and why (``scheduling``);
* ``require``: the run does not start without it (a :class:`~exoframe.exceptions.StartupError` saying what to
  grant);
* ``off``: normal scheduling.

A sim-clock run is never changed: it runs as fast as it can and would hold a CPU at real-time priority for
its whole length.
"""

from __future__ import annotations

import os

from exoframe.exceptions import ConfigError, StartupError
from exoframe.runtime.placement import process_cpus

MODES = ("auto", "require", "off")
#: the loop thread's SCHED_FIFO priority unless told (1-99; libfranka's control thread takes the maximum, 99;
#: 80 leaves the kernel's own real-time threads above it)
DEFAULT_PRIORITY = 80


def check_mode(mode: str, priority: int) -> None:
    """Raise :class:`ConfigError` naming the bad value and what is allowed."""
    if mode not in MODES:
        raise ConfigError(f"realtime mode {mode!r} is not one of {', '.join(MODES)}")
    if not (isinstance(priority, int) and 1 <= priority <= 99):
        raise ConfigError(f"realtime priority {priority!r}: SCHED_FIFO priorities are integers from 1 to 99")


#: the most of each period a paced loop's thread spends on the CPU while it runs at real-time priority
#: (:attr:`RealClock.duty_max <exoframe.clock.RealClock.duty_max>`): below the kernel's 95 % real-time share of
#: a second with room for a slow tick, so the kernel never has to throttle the loop for the rest of a second
DUTY_MAX = 0.85


class RealtimeScheduling:
    """Put the calling thread on ``SCHED_FIFO`` for the length of a paced loop (:meth:`enter` / :meth:`exit`).

    Args:
        mode: ``"auto"``, ``"require"`` or ``"off"`` (module docstring).
        priority: the SCHED_FIFO priority, 1-99.

    After :meth:`enter`, :attr:`info` is ``{"policy": "SCHED_FIFO" | "normal", "priority": int, "mode": str,
    "why": str}`` (``why``: empty when the mode was honoured, else the reason scheduling stayed normal), and on
    SCHED_FIFO also ``"duty_max"``: the clock's cap on the loop's share of each period (:data:`DUTY_MAX`).
    """

    def __init__(self, mode: str = "auto", priority: int = DEFAULT_PRIORITY) -> None:
        check_mode(mode, priority)
        self.mode, self.priority = mode, priority
        self.info = {"policy": "normal", "priority": 0, "mode": mode, "why": "not entered"}
        self._saved = None
        self._capped = None  # the clock whose spin this holds to DUTY_MAX

    def enter(self, clock=None) -> dict:
        """Switch the calling thread; raises :class:`StartupError` in ``require`` mode when not allowed.

        ``clock``: the loop's :class:`~exoframe.clock.RealClock`; while the thread holds SCHED_FIFO its
        ``duty_max`` is :data:`DUTY_MAX` (clear of the kernel's RT throttling), and :meth:`exit` lifts it."""
        if self.mode == "off":
            self.info = {"policy": "normal", "priority": 0, "mode": "off", "why": "--realtime off"}
            return self.info
        if not hasattr(os, "SCHED_FIFO"):
            why = "this platform has no SCHED_FIFO"
        elif self.mode == "auto" and len(process_cpus()) < 2:  # the process's CPUs, not a placed thread's
            # on one CPU a real-time loop would leave the e-stop key's thread and the side processes only the
            # kernel's throttling share (5 %); require still takes it
            why = "one usable CPU: the e-stop listener and the side processes need it (--realtime require takes it)"
        else:
            saved = (os.sched_getscheduler(0), os.sched_getparam(0))
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(self.priority))
            except PermissionError:
                why = ("not permitted: SCHED_FIFO needs root, CAP_SYS_NICE or an rtprio limit of at least "
                       f"{self.priority} (ulimit -r; /etc/security/limits.conf)")
            else:
                self._saved = saved
                self.info = {"policy": "SCHED_FIFO", "priority": self.priority, "mode": self.mode, "why": "",
                             "duty_max": DUTY_MAX}
                if clock is not None:
                    clock.duty_max = DUTY_MAX
                    self._capped = clock
                return self.info
        if self.mode == "require":
            raise StartupError(f"--realtime require: {why}")
        self.info = {"policy": "normal", "priority": 0, "mode": self.mode, "why": why}
        return self.info

    def exit(self) -> None:
        """Put the thread's previous policy back and lift the clock's cap (never raises)."""
        capped, self._capped = self._capped, None
        if capped is not None:
            capped.duty_max = None
        saved, self._saved = self._saved, None
        if saved is None:
            return
        policy, param = saved
        try:
            os.sched_setscheduler(0, policy, param)
        except OSError:
            pass
