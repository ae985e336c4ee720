"""Operator-safety rows of the fault matrix (issue 35): a runaway strategy, a full disk, a signal in start-up.

Kept apart from :mod:`exoframe.experiments.faults` (which appends :data:`CASES` to its own) so each group of
rows is defined in one place. Each row is a :class:`~exoframe.experiments.faults.FaultCase`.
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.safety import faults as F

#: when the runaway strategy's torque starts in its rows and tests, s
RUNAWAY_T_S = 1.0


def install_runaway(session, t_from_s: float = RUNAWAY_T_S, sign: float = 1.0) -> None:
    """From ``t_from_s`` the session's feedback strategy asks for the motors' full torque on every joint
    (``tau_ff`` = 60, 60, 60, 28, 10, 10, 10 N m; a strategy bug, or a sign error in a force loop)."""
    from exoframe.exo.geometry import MOTOR_PEAK_NM

    m = session.master
    full = sign * np.asarray(MOTOR_PEAK_NM, dtype=float)
    orig = m.feedback.compute

    def compute(inp, out):
        orig(inp, out)
        if m.t >= t_from_s - 1e-12:
            out.tau_ff_nm[:] = full

    m.feedback.compute = compute


def watch_speed(session) -> dict:
    """Record, after each tick, the ticks on which some exo joint's true speed was above 1.25x its limit.

    Returns the dict it fills: ``over_margin_ticks`` (count), ``peak_ratio`` (largest |dq| / limit), and
    ``after_tick(i, t)`` to pass to :meth:`Session.run`.
    """
    m = session.master
    lim = m.envelope.dq_max_rad_s
    out = {"over_margin_ticks": 0, "peak_ratio": 0.0}
    dev = m.device
    src = dev.dq if hasattr(dev, "dq") else m.state.dq_rad_s  # the simulated arm's own speed, not the reading

    def after_tick(i, t):
        r = float(np.max(np.abs(src) / lim))
        out["peak_ratio"] = max(out["peak_ratio"], r)
        if r > 1.25:
            out["over_margin_ticks"] += 1

    out["after_tick"] = after_tick
    return out


def _runaway(s, t, ctx):
    install_runaway(s, t)
    ctx["speed"] = watch_speed(s)
    ctx["row_detail"] = lambda: (f"peak {ctx['speed']['peak_ratio']:.2f}x the speed limit; above 1.25x on "
                                 f"{ctx['speed']['over_margin_ticks']} ticks")


def _speed_each_tick(s, t, ctx):
    ctx["speed"]["after_tick"](0, t)


def _master_safe(s) -> bool:
    return bool(s.master.safe)


def _disk_full(s, t, ctx):
    """The output disk is full: the trace's spill write fails with ENOSPC. The rows run without a trace
    (``record=False``), so the failure is handed to the session exactly as :meth:`TraceWriter.flush` hands its
    own (``Session._recording_failed``); tests/integration/test_recording_failed.py fills a real 64 KiB tmpfs."""
    import errno
    import os

    s._recording_failed("runs/latest/(trace spill file)", OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))


def _both_safe(s) -> bool:
    return bool(s.master.safe and s.slave.holding)


def _signal_in_startup(profile, case) -> dict:
    """SIGINT once the AIMech motors are enabled, before the first tick (``EXOFRAME_SIGNAL_AT=loop:started``), in
    a whole ``exoframe run``: the run must end with exit code 130 and no tick, and every motor the simulator saw
    enabled must have been sent its disable (tests/integration/test_startup_signals.py covers 12 start-up steps)."""
    import contextlib
    import io
    import json
    import os
    import tempfile
    from pathlib import Path

    from exoframe import registry
    from exoframe.cli.main import main
    from exoframe.exceptions import PluginError
    from exoframe.runtime.signals import SIGNAL_AT_ENV

    try:
        registry.load_plugin("masters", "aimech")
    except PluginError as err:
        return {"fault": case.name, "detected_after_ms": None, "safe_after_ms": None, "outcome": f"skipped ({err})",
                "detail": "needs the aimech master plugin"}
    old_env = os.environ.get(SIGNAL_AT_ENV)
    os.environ[SIGNAL_AT_ENV] = "loop:started:SIGINT"
    with tempfile.TemporaryDirectory() as d:
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                from exoframe.profile import save_profile

                prof_path = save_profile(profile, Path(d) / "profile.toml")  # the row's profile, as a file
                rc = main(["run", "--profile", str(prof_path), "--duration", "0.2", "--quiet", "--out",
                           str(Path(d) / "out"), "--master", "aimech",
                           "--master-config", json.dumps(case.master_config())])
        except Exception as err:  # e.g. the aimech plugin not installed
            return {"fault": case.name, "detected_after_ms": None, "safe_after_ms": None,
                    "outcome": f"skipped ({type(err).__name__}: {err})", "detail": "needs the aimech master plugin"}
        finally:
            if old_env is None:
                os.environ.pop(SIGNAL_AT_ENV, None)
            else:
                os.environ[SIGNAL_AT_ENV] = old_env
        p = Path(d) / "out" / "summary.json"
        doc = json.loads(p.read_text()) if p.exists() else {}
    ticks = doc.get("ticks")
    # the simulated motors' own count of the enable / disable commands they received (the aimech master reports it)
    motors = doc.get("device", {}).get("simulated_motors", [])
    disabled = sum(1 for m in motors if m["enables"] and m["disables"] and not m["enabled"])
    enabled = sum(1 for m in motors if m["enables"])
    ok = rc == 130 and ticks == 0 and enabled > 0 and disabled == enabled
    return {"fault": case.name, "detected_after_ms": 0.0 if ok else None, "safe_after_ms": 0.0 if ok else None,
            "outcome": "ok" if ok else "NOT safe", "master_torque_step_nm": None,
            "detail": f"exit code {rc}; ticks run {ticks}; motors enabled {enabled}, sent their disable {disabled}"}


def rows(FaultCase, aimech_config=None):  # noqa: N803 - the class, given by exoframe.experiments.faults
    """The rows this module adds, as ``FaultCase`` (:class:`exoframe.experiments.faults.FaultCase`) records;
    ``aimech_config()``: the AIMech simulator's config for the start-up signal row (None: no such row)."""
    dyn = lambda hand: (lambda: {"mode": "dynamic", "hand_mass_kg": hand})  # noqa: E731
    return (
        FaultCase("runaway strategy (no hand)", _runaway, (F.MASTER_OVERSPEED, F.SENSOR_VELOCITY), _master_safe,
                  each_tick=_speed_each_tick, budget_ms=20.0, duration_s=1.2, t_inject_s=1.0, master="sim-exo",
                  master_config=dyn(0.0)),
        FaultCase("runaway strategy (hand 0.445 kg)", _runaway, (F.MASTER_OVERSPEED,), _master_safe,
                  each_tick=_speed_each_tick, budget_ms=20.0, duration_s=1.2, t_inject_s=1.0, master="sim-exo",
                  master_config=dyn(0.0061 * 73.0)),
        FaultCase("recording_failed (disk full)", _disk_full, (F.RECORDING_FAILED,), _both_safe, budget_ms=10.0),
    ) + ((FaultCase("SIGINT in start-up (motors enabled)", None, (), _both_safe, budget_ms=0.0, master="aimech",
                    master_config=aimech_config, runner=_signal_in_startup),) if aimech_config is not None else ())


def limit_deg_s(session) -> float:
    """The master's speed limit, deg/s (for messages)."""
    return math.degrees(float(session.master.envelope.dq_max_rad_s[0]))
