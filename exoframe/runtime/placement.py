"""CPU placement of a run: the loop's thread on a CPU of its own, everything else (the trace writer, the view's
process, the AIMech motor simulator, the e-stop key's thread, any child process) on the other CPUs; memory
locked; the garbage collector kept out of the loop.

A 1 kHz loop that shares its core with its own side processes waits for them whenever the kernel gives them the
core; ``SCHED_FIFO`` (:mod:`exoframe.runtime.realtime`) orders the tasks on one core, placement keeps them on
different cores. The order of events in a run:

1. :meth:`CpuPlacement.enter_side` (``build_session``, before any plugin is built): every thread of this
   process moves to the side CPUs, so each thread and process started from now on inherits them; a child
   process is also placed explicitly (:func:`place_side_process`, called at each spawn) in case it was started
   from a thread placed otherwise.
2. :meth:`CpuPlacement.enter_loop` (the loop's start, in its thread): that thread moves to the loop CPU; on a
   paced clock memory is locked (``mlockall``); the collector runs once, freezes what start-up built
   (``gc.freeze``) and is disabled for the loop.
3. :meth:`CpuPlacement.exit` (every exit path): the process's threads get their first CPUs back, memory is
   unlocked, the collector is enabled and collects the youngest generation (what the loop left).

Bounded allocation is what makes a disabled collector safe: :attr:`CpuPlacement.info` counts the container
objects the loop left allocated (``gc_objects_during_loop``: the collector's generation-0 count, which only
grows while it is disabled) so a run shows it.

With ``mode="require"`` a placement the machine cannot give (a CPU this process may not use, no CPU left for
the side processes) is a :class:`~exoframe.exceptions.StartupError` before anything is built; with ``"auto"``
the run goes on unplaced and ``info["why"]`` says why.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import gc
import os
import sys
from pathlib import Path

from exoframe.exceptions import ConfigError, StartupError

#: mlockall(2) flags (linux/mman.h); MCL_ONFAULT (Linux >= 4.4): lock pages as they are touched instead of
#: reading every mapped page in first (the loop's pages are resident after start-up): here 0.04 s and the
#: resident size unchanged (214 MB) against 0.57 s and 579 MB without it
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4

#: the side CPUs of the placement in force in this process (None: no placement), read at each spawn
_SIDE_CPUS: frozenset[int] | None = None
#: the CPUs this process could use before a placement narrowed them
_PROCESS_CPUS: frozenset[int] | None = None


def parse_cpu_list(text: str | None) -> tuple[int, ...] | None:
    """``"0,2-3"`` -> ``(0, 2, 3)`` (the kernel's list format); None or ``""`` -> None; a clear error otherwise."""
    if text is None or str(text).strip() == "":
        return None
    out: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                out.update(range(lo, hi + 1))
            else:
                out.add(int(part))
        except ValueError:
            raise ConfigError(f"CPU list {text!r}: {part!r} is not a CPU number or range; allowed: e.g. '0', "
                              f"'0,2', '2-3'") from None
    if any(c < 0 for c in out):
        raise ConfigError(f"CPU list {text!r}: CPU numbers are >= 0")
    return tuple(sorted(out))


def format_cpu_list(cpus) -> str:
    """``(0, 2, 3)`` -> ``"0,2-3"``."""
    cpus = sorted(set(cpus))
    parts, i = [], 0
    while i < len(cpus):
        j = i
        while j + 1 < len(cpus) and cpus[j + 1] == cpus[j] + 1:
            j += 1
        parts.append(str(cpus[i]) if i == j else f"{cpus[i]}-{cpus[j]}")
        i = j + 1
    return ",".join(parts)


def process_cpus() -> frozenset[int]:
    """The CPUs this process may use, as they were before a placement narrowed its threads."""
    return _PROCESS_CPUS if _PROCESS_CPUS is not None else frozenset(os.sched_getaffinity(0))


def thread_ids(pid: int | str = "self") -> list[int]:
    """The kernel thread ids of process ``pid`` (``/proc/<pid>/task``)."""
    try:
        return [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return []


def cpus_allowed_list(pid: int | str, tid: int | None = None) -> tuple[int, ...]:
    """The CPUs a task may run on, read back from ``/proc/<pid>/task/<tid>/status`` (``Cpus_allowed_list``)."""
    path = Path(f"/proc/{pid}/task/{tid}/status" if tid is not None else f"/proc/{pid}/status")
    for line in path.read_text().splitlines():
        if line.startswith("Cpus_allowed_list:"):
            return parse_cpu_list(line.split(":", 1)[1]) or ()
    return ()


def _set_threads(pid: int | str, cpus) -> None:
    for tid in thread_ids(pid):
        try:
            os.sched_setaffinity(tid, cpus)
        except OSError:  # a thread that ended meanwhile
            pass


def place_side_process(pid: int) -> None:
    """Put every thread of child process ``pid`` on the side CPUs of the placement in force (no-op without
    one). Called right after each spawn; threads the child starts later inherit its main thread's CPUs."""
    if _SIDE_CPUS is not None:
        _set_threads(pid, _SIDE_CPUS)


@contextlib.contextmanager
def on_loop_cpu(placement):
    """The calling thread on ``placement``'s loop CPU for the block (an empty loop measured where the run's loop
    will be), then back; no-op when ``placement`` is None or not in force."""
    if placement is None or placement._saved is None:
        yield
        return
    saved = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {placement.loop_cpu})
    try:
        yield
    finally:
        os.sched_setaffinity(0, saved)


def _libc():
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def mlockall() -> str:
    """Lock this process's memory, now and future (``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)``, without
    ``MCL_ONFAULT`` on a kernel without it); returns "" or why it was refused."""
    try:
        libc = _libc()
    except OSError as err:
        return f"no C library to call mlockall: {err}"
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0 and (
            ctypes.get_errno() != errno.EINVAL or libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0):  # an older kernel
        e = ctypes.get_errno()
        return (f"mlockall refused ({os.strerror(e)}): needs CAP_IPC_LOCK or a memlock limit above the process's "
                f"size (ulimit -l; 'memlock unlimited' in /etc/security/limits.conf)")
    return ""


def munlockall() -> None:
    """Unlock this process's memory (never raises)."""
    try:
        _libc().munlockall()
    except OSError:
        pass


class CpuPlacement:
    """Where a run's threads go (module docstring).

    Args:
        loop_cpu: the loop thread's CPU, or None (not placed: the threads keep the CPUs they have).
        side_cpus: the CPUs of everything else; None: every CPU of this process but ``loop_cpu``.
        mode: ``"auto"``, ``"require"`` or ``"off"`` (the run's ``--realtime``): require refuses a placement
            the machine cannot give, off never locks memory.
        mlock: lock memory on a paced clock (``mlockall``; refused: a warning on stderr and ``info["mlock_why"]``).
        gc_freeze: freeze start-up's objects and disable the collector during the loop.
    """

    def __init__(self, loop_cpu: int | None = None, side_cpus=None, mode: str = "auto", mlock: bool = True,
                 gc_freeze: bool = True) -> None:
        if loop_cpu is not None and (not isinstance(loop_cpu, int) or loop_cpu < 0):
            raise ConfigError(f"loop CPU {loop_cpu!r}: a CPU number >= 0")
        if side_cpus is not None and loop_cpu is None:
            raise ConfigError("side CPUs given without a loop CPU: --side-cpus needs --loop-cpu N")
        self.loop_cpu = loop_cpu
        self.side_cpus = tuple(sorted(set(side_cpus))) if side_cpus is not None else None
        self.mode, self.mlock, self.gc_freeze = mode, bool(mlock), bool(gc_freeze)
        self._saved: frozenset[int] | None = None
        self._locked = False
        self._gc_was_enabled = True
        self._gc_count0 = 0
        self.info: dict = {"loop_cpu": None, "side_cpus": None, "mlock": False, "gc_frozen": False,
                           "why": "not entered"}

    @classmethod
    def from_options(cls, opts) -> "CpuPlacement":
        """From a :class:`~exoframe.runtime.session.RunOptions` (``loop_cpu``, ``side_cpus``, ``mlock``,
        ``gc_freeze``, ``realtime``)."""
        return cls(getattr(opts, "loop_cpu", None), getattr(opts, "side_cpus", None), opts.realtime,
                   getattr(opts, "mlock", True), getattr(opts, "gc_freeze", True))

    def why_not(self) -> str:
        """"" when the CPUs asked for can be had, else why not (checked against this process's CPUs)."""
        if self.loop_cpu is None:
            return ""
        have = process_cpus()
        shown = format_cpu_list(have)
        if self.loop_cpu not in have:
            return f"loop CPU {self.loop_cpu} is not one this process may use (CPUs {shown})"
        side = self.resolved_side_cpus()
        if not side:
            return f"no CPU left for the side processes besides loop CPU {self.loop_cpu} (CPUs {shown})"
        if self.loop_cpu in side:
            return f"side CPUs {format_cpu_list(side)} include loop CPU {self.loop_cpu}"
        bad = sorted(set(side) - have)
        if bad:
            return f"side CPUs {format_cpu_list(bad)} are not ones this process may use (CPUs {shown})"
        return ""

    def resolved_side_cpus(self) -> tuple[int, ...]:
        """The side CPUs asked for, or every CPU of this process but the loop's."""
        if self.side_cpus is not None:
            return self.side_cpus
        return tuple(sorted(process_cpus() - {self.loop_cpu}))

    def check(self) -> str:
        """Raise :class:`StartupError` under require when the CPUs cannot be had; else return why not ("")."""
        why = self.why_not()
        if why and self.mode == "require":
            raise StartupError(f"--realtime require: CPU placement impossible: {why}")
        return why

    def enter_side(self) -> None:
        """Move every thread of this process to the side CPUs (before anything is built); see :meth:`check`."""
        global _SIDE_CPUS, _PROCESS_CPUS
        why = self.check()
        self.info = {"loop_cpu": None, "side_cpus": None, "mlock": False, "gc_frozen": False, "why": why}
        if self.loop_cpu is None or why or _SIDE_CPUS is not None:
            if _SIDE_CPUS is not None and not why and self.loop_cpu is not None:
                self.info["why"] = "another placement is in force in this process"
            elif self.loop_cpu is None:
                self.info["why"] = "no loop CPU asked (--loop-cpu N)"
            return
        side = frozenset(self.resolved_side_cpus())
        self._saved = frozenset(os.sched_getaffinity(0))
        _PROCESS_CPUS = process_cpus()
        _SIDE_CPUS = side
        _set_threads("self", side)
        self.info.update(side_cpus=sorted(side), why="")

    def enter_loop(self, paced: bool) -> dict:
        """In the loop's thread, at its start: the loop CPU, mlockall (paced clock), the collector frozen."""
        if self._saved is not None:
            os.sched_setaffinity(0, {self.loop_cpu})
            self.info["loop_cpu"] = self.loop_cpu
        if paced and self.mlock and self.mode != "off":
            why = mlockall()
            if why:  # a warning under every mode: the run is still placed and scheduled as asked
                print(f"warning: memory not locked: {why}", file=sys.stderr)
                self.info["mlock_why"] = why
            else:
                self._locked = True
        self.info["mlock"] = self._locked
        if self.gc_freeze:
            gc.collect()
            gc.freeze()
            self._gc_was_enabled = gc.isenabled()
            gc.disable()
            self._gc_count0 = gc.get_count()[0]
            self.info["gc_frozen"] = True
        return self.info

    def exit(self) -> None:
        """Every thread back on the CPUs it had, memory unlocked, the collector enabled and run (never raises)."""
        global _SIDE_CPUS, _PROCESS_CPUS
        if self.info.get("gc_frozen") and "gc_objects_during_loop" not in self.info:
            # containers the loop left allocated: the generation-0 count only grows while the collector is off
            self.info["gc_objects_during_loop"] = int(gc.get_count()[0] - self._gc_count0)
            gc.unfreeze()
            if self._gc_was_enabled:
                gc.enable()
            gc.collect(0)  # what the loop left (a few dozen objects); a full pass over the heap took 0.1-0.3 s
        if self._locked:
            munlockall()
            self._locked = False
        saved, self._saved = self._saved, None
        if saved is not None:
            _set_threads("self", saved)
            _SIDE_CPUS = None
            _PROCESS_CPUS = None
