"""The master device kit: :func:`check_master`."""

from __future__ import annotations

from typing import Callable

import numpy as np

from exoframe.kinds.capabilities import ArmLengthSensing
from exoframe.kinds.master import N_MASTER_JOINTS, MasterContext, MasterDevice, MasterState
from exoframe.testing.contract import (
    arrays_of,
    check_array,
    check_config_class,
    check_finite,
    check_in_place,
    default_profile,
    fail,
    growth_per_call,
)

#: the arrays of a MasterState and their shapes
STATE_ARRAYS = {"q_rad": (N_MASTER_JOINTS,), "dq_rad_s": (N_MASTER_JOINTS,), "tau_measured_nm": (N_MASTER_JOINTS,),
                "passive": (6,), "arm_lengths_m": (2,)}


def master_context(profile=None, dt_s: float = 0.002) -> MasterContext:
    """The context a session gives a master device: the profile, the tick period (s), the operator's exo model
    sized to the profile's arm lengths and a simulated clock."""
    from exoframe.clock import SimClock
    from exoframe.exo.model import ExoModel

    profile = default_profile(profile)
    exo = ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm)
    return MasterContext(profile=profile, dt_s=dt_s, exo=exo, clock=SimClock(dt_s))


def check_master(factory: Callable[[MasterContext], MasterDevice], profile=None, dt_s: float = 0.002,
                 n_ticks: int = 200, alloc_calls: int = 200,
                 failing_factory: Callable[[MasterContext], MasterDevice] | None = None) -> dict:
    """Check a master device against the :class:`~exoframe.kinds.master.MasterDevice` contract.

    ``factory(context)`` returns a new, not yet started device (``context`` from :func:`master_context` with
    ``profile``, default a new profile). The check starts it; for ``n_ticks`` ticks reads a
    :class:`~exoframe.kinds.master.MasterState` (float64 arrays of the right shape filled in place, finite
    joints and rates, arm lengths > 0 m or NaN where not sensed, and NaN unless the device declares
    arm-length sensing) and writes zero
    torque; checks that ``read`` + ``write`` keep no memory per call; calls ``safe_stop`` twice (idempotent) and
    ``close`` twice. A second device that is never started must close cleanly (a start that failed early
    leaves a device so); ``failing_factory``, when given, builds a device whose ``start()`` must raise, and
    ``close()`` after that failed start must not. Returns what it measured.
    """
    ctx = master_context(profile, dt_s)
    dev = factory(ctx)
    name = type(dev).__name__
    if not isinstance(dev, MasterDevice):
        fail(name, "factory must return a MasterDevice")
    check_config_class(type(dev), name)
    senses_length = isinstance(dev, ArmLengthSensing) and bool(getattr(dev, "senses_arm_length", False))
    out: dict = {"n_ticks": n_ticks, "senses_arm_length": senses_length}
    st = MasterState()
    fields = tuple(STATE_ARRAYS)
    before = arrays_of(st, fields)
    tau = np.zeros(N_MASTER_JOINTS)
    try:
        dev.start()
    except BaseException:
        dev.close()
        raise
    try:
        q_first = None
        for i in range(n_ticks):
            t = i * dt_s
            dev.read(t, st)
            check_in_place(name, "read()", st, before)
            _check_state(name, st, senses_length)
            if q_first is None:
                q_first = st.q_rad.copy()
            dev.write(tau)
        out["q_span_rad"] = float(np.abs(st.q_rad - q_first).max())
        out["arm_lengths_sensed"] = bool(np.isfinite(st.arm_lengths_m).all())
        tick = [n_ticks]

        def one_tick() -> None:
            dev.read(tick[0] * dt_s, st)
            dev.write(tau)
            tick[0] += 1

        out.update(growth_per_call(name, one_tick, "read() + write()", alloc_calls))
        _check_state(name, st, senses_length)
        for k in ("first", "second"):
            try:
                dev.safe_stop()
            except Exception as err:
                fail(name, f"safe_stop() raised on the {k} call ({type(err).__name__}: {err}); it must be "
                           f"idempotent and never raise")
    finally:
        dev.close()
    try:
        dev.close()
    except Exception as err:
        fail(name, f"close() raised when called a second time ({type(err).__name__}: {err}); it runs on every "
                   f"exit path and must be idempotent")
    fresh = factory(master_context(profile, dt_s))
    try:
        fresh.close()
    except Exception as err:
        fail(name, f"close() of a device that never started raised ({type(err).__name__}: {err}); close runs "
                   f"after a failed start too")
    if failing_factory is not None:
        bad = failing_factory(master_context(profile, dt_s))
        try:
            bad.start()
        except Exception as err:
            out["failed_start_error"] = f"{type(err).__name__}: {err}"
        else:
            bad.close()
            fail(name, "failing_factory's device started; it must raise from start()")
        try:
            bad.close()
        except Exception as err:
            fail(name, f"close() after a failed start raised ({type(err).__name__}: {err})")
    return out


def _check_state(name: str, st: MasterState, senses_length: bool) -> None:
    for field, shape in STATE_ARRAYS.items():
        check_array(name, f"read(): MasterState.{field}", getattr(st, field), shape)
    check_finite(name, "read(): MasterState.q_rad", st.q_rad)
    check_finite(name, "read(): MasterState.dq_rad_s", st.dq_rad_s)
    check_finite(name, "read(): MasterState.passive", st.passive)
    if np.isinf(st.tau_measured_nm).any():
        fail(name, f"read(): MasterState.tau_measured_nm has an infinity (NaN marks 'not sensed'): "
                   f"{st.tau_measured_nm.tolist()}")
    lengths = st.arm_lengths_m
    if not all(np.isnan(x) or (np.isfinite(x) and x > 0) for x in lengths):
        fail(name, f"read(): MasterState.arm_lengths_m = {lengths.tolist()}; each must be > 0 m, or NaN where "
                   f"not sensed")
    if not senses_length and np.isfinite(lengths).any():
        fail(name, f"read(): fills MasterState.arm_lengths_m = {lengths.tolist()} without declaring arm-length "
                   f"sensing (senses_arm_length = True)")
