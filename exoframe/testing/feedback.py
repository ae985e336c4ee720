"""The feedback strategy kit: :func:`check_feedback`."""

from __future__ import annotations

from typing import Callable

import numpy as np

from exoframe.kinds.feedback import FeedbackContext, FeedbackInput, FeedbackOutput, FeedbackStrategy, N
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
from exoframe.testing.feedback_physics import check_direction, check_gain, check_no_temporaries

#: the arrays of a FeedbackOutput and their shapes
OUTPUT_ARRAYS = {"q_d_rad": (N,), "dq_d_rad_s": (N,), "tau_ff_nm": (N,)}


def operator_input(profile=None) -> FeedbackInput:
    """A :class:`~exoframe.kinds.feedback.FeedbackInput` at the operator's exo home posture, at rest: measured
    and reference joints equal, the handle's Jacobian (m/rad), position and reference position (m) from the exo
    model, no force, feedback valid."""
    from exoframe.exo.model import ExoModel

    profile = default_profile(profile)
    exo = ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm)
    exo.update(exo.home_q_rad)
    inp = FeedbackInput()
    inp.q_h_rad[:] = exo.home_q_rad
    inp.q_d0_rad[:] = exo.home_q_rad
    inp.jac_p[:] = exo.jac_p
    inp.p_act_m[:] = exo.ee_pos_m
    inp.p_0_m[:] = exo.ee_pos_m
    return inp


def check_feedback(factory: Callable[[FeedbackContext], FeedbackStrategy], profile=None, dt_s: float = 0.002,
                   force_n: tuple = (5.0, -3.0, 4.0), n_ticks: int = 100, alloc_calls: int = 200) -> dict:
    """Check a feedback strategy against the :class:`~exoframe.kinds.feedback.FeedbackStrategy` contract.

    ``factory(context)`` returns a new strategy for a :class:`~exoframe.kinds.feedback.FeedbackContext`
    (``dt_s``, ``profile``; default a new profile). On :func:`operator_input`: after ``reset``, free space
    (``F_ref = 0``, ``feedback_ok`` False) must give ``tau_ff = 0`` and ``q_d = q_d0``, ``dq_d = dq_d0``; with a
    force ``force_n`` (N, exo base frame) for ``n_ticks`` ticks every output is finite, written in place, and
    ``alpha`` in [0, 1]; after ``reset`` the same force run gives what a new strategy gives (reset clears the
    state); ``compute`` keeps no memory per call and allocates no temporaries (tracemalloc over 1000 calls); the
    torque renders a force along ``F_ref`` and the reference yields along it (no sign flip), and
    ``|tau_ff| <= 1.5 ||J||_2 |F_ref|`` (no unbounded gain; :mod:`exoframe.testing.feedback_physics`). Returns
    what it measured.
    """
    ctx = FeedbackContext(dt_s=dt_s, profile=default_profile(profile))
    strat = factory(ctx)
    name = type(strat).__name__
    if not isinstance(strat, FeedbackStrategy):
        fail(name, "factory must return a FeedbackStrategy")
    check_config_class(type(strat), name)
    inp = operator_input(ctx.profile)
    res = FeedbackOutput()
    before = arrays_of(res, tuple(OUTPUT_ARRAYS))
    out: dict = {}
    strat.reset()
    _free_space(name, strat, inp, res, before)
    first = _force_run(name, strat, inp, res, before, force_n, n_ticks)
    out["tau_ff_max_nm"] = float(np.abs(first[:N]).max())
    out["q_d_offset_max_rad"] = float(np.abs(first[N:2 * N] - inp.q_d0_rad).max())
    strat.reset()
    _free_space(name, strat, inp, res, before)
    again = _force_run(name, strat, inp, res, before, force_n, n_ticks)
    fresh_strat = factory(FeedbackContext(dt_s=dt_s, profile=ctx.profile))
    fresh_strat.reset()
    _free_space(name, fresh_strat, inp, res, before)
    fresh = _force_run(name, fresh_strat, inp, res, before, force_n, n_ticks)
    diff = float(np.abs(again - fresh).max())
    out["reset_difference"] = diff
    if diff > 1e-9:
        fail(name, f"reset() does not clear the strategy's state: after reset the same force run differs by "
                   f"{diff:.3g} from a new strategy's")
    dq_offset = first[N:2 * N] - inp.q_d0_rad
    out.update(check_direction(name, inp.jac_p, np.asarray(force_n, float), first[:N], dq_offset))
    out.update(check_gain(name, inp.jac_p, np.asarray(force_n, float), first[:N]))
    inp.feedback_ok = True
    inp.f_ref_n[:] = force_n
    out.update(growth_per_call(name, lambda: strat.compute(inp, res), "compute()", alloc_calls))
    out.update(check_no_temporaries(name, lambda: strat.compute(inp, res)))
    return out


def _free_space(name: str, strat, inp: FeedbackInput, res: FeedbackOutput, before: dict) -> None:
    """No contact: F_ref = 0 and the reports stale; the strategy must add nothing."""
    inp.f_ref_n[:] = 0.0
    inp.feedback_ok = False
    res.tau_ff_nm[:] = np.nan  # a strategy must write every output, not leave the last tick's
    res.q_d_rad[:] = np.nan
    res.dq_d_rad_s[:] = np.nan
    strat.compute(inp, res)
    check_in_place(name, "compute()", res, before)
    _check_output(name, res)
    if np.abs(res.tau_ff_nm).max() > 1e-12:
        fail(name, f"free space (F_ref = 0, feedback_ok False) must give tau_ff = 0, got {res.tau_ff_nm.tolist()}")
    if np.abs(res.q_d_rad - inp.q_d0_rad).max() > 1e-12 or np.abs(res.dq_d_rad_s - inp.dq_d0_rad_s).max() > 1e-12:
        fail(name, f"free space (F_ref = 0, feedback_ok False) must give q_d = q_d0 and dq_d = dq_d0, got q_d "
                   f"{res.q_d_rad.tolist()} for q_d0 {inp.q_d0_rad.tolist()}")


def _force_run(name: str, strat, inp: FeedbackInput, res: FeedbackOutput, before: dict, force_n, n_ticks: int):
    """``n_ticks`` ticks in contact; returns the last outputs stacked (tau_ff, q_d, dq_d, alpha)."""
    inp.feedback_ok = True
    inp.f_ref_n[:] = force_n
    for _ in range(n_ticks):
        strat.compute(inp, res)
        check_in_place(name, "compute()", res, before)
        _check_output(name, res)
    return np.concatenate([res.tau_ff_nm, res.q_d_rad, res.dq_d_rad_s, [res.alpha]])


def _check_output(name: str, res: FeedbackOutput) -> None:
    for field, shape in OUTPUT_ARRAYS.items():
        arr = getattr(res, field)
        check_array(name, f"compute(): FeedbackOutput.{field}", arr, shape)
        check_finite(name, f"compute(): FeedbackOutput.{field}", arr)
    a = res.alpha
    if not (isinstance(a, (float, int, np.floating)) and 0.0 <= float(a) <= 1.0):
        fail(name, f"compute(): FeedbackOutput.alpha must be a number in [0, 1], got {a!r}")
