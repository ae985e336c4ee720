"""The impedance slave kit: :func:`check_impedance_slave`, the statics and limits of a slave's impedance mode.

For a simulated slave that runs :class:`exoframe.slave_control.ImpedanceDrive` (an ``impedance_drive``
attribute after ``start``). Three checks, each against a closed form or a stated limit, none tuned to an
engine:

1. **Static push.** A force ``F`` along base x on the end-effector, the target held at the start pose: the
   hand settles at ``F / K`` from its target (``K``: the law's translational stiffness along x), within
   ``rel_tol``, and not sideways (each other axis below ``rel_tol`` of it).
2. **Torque limits.** A ``step_rad`` step on every joint (towards the side with room): every torque the law
   sends stays inside its torque limits, changes per tick by at most ``rate x dt`` (the law's rate limit over
   the tick), and the step does drive the rate limit (else the check saw nothing).
3. **Rigid wall.** A target ``wall_overshoot_m`` behind a wall ``wall_gap_m`` ahead of the hand along base x
   (``[scene]`` wall through the slave's context, the target's joints from IK on the slave's URDF): the
   reported contact wrench (on the robot, base frame) balances the impedance spring, ``F_x = -K (x_target -
   x_hand)``, within ``rel_tol``, and the settled force stays at newtons (at most ``wall_peak_max_n`` over the
   averaging window), not a position servo's push. The first impact's peak (``wall_impact_peak_n``: a hand
   arriving at a rigid surface, resolved within a few physics steps) is reported, not checked: it is the
   scene's contact model's, not the impedance law's.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from exoframe.kinds.slave import SlaveContext, SlaveRobot, SlaveState
from exoframe.testing.contract import fail

#: the kit's push, N: a hand's light push, the size the force-loop issue's closed-form test names
PUSH_N = 10.0


def _drive(name: str, slave):
    from exoframe.slave_control import ImpedanceDrive

    drive = getattr(slave, "impedance_drive", None)
    if not isinstance(drive, ImpedanceDrive):
        fail(name, f"after start(), impedance_drive must be the slave's exoframe.slave_control.ImpedanceDrive "
                   f"(is it in impedance mode?), got {type(drive).__name__}")
    return drive


def _start(factory, ctx: SlaveContext, name_hint: str = ""):
    slave = factory(ctx)
    if not isinstance(slave, SlaveRobot):
        fail(name_hint or type(slave).__name__, "factory must return a SlaveRobot")
    slave.start()
    return slave, type(slave).__name__


def check_impedance_slave(factory: Callable[[SlaveContext], SlaveRobot],
                          push: Callable[[SlaveRobot, np.ndarray], None], dt_s: float = 0.002,
                          push_ticks: int = 1750, average_ticks: int = 250, step_rad: float = 0.3,
                          step_ticks: int = 150, wall_gap_m: float = 0.1, wall_overshoot_m: float = 0.02,
                          wall_ticks: int = 1500, ramp_ticks: int = 250, rel_tol: float = 0.05,
                          wall_peak_max_n: float = 20.0) -> dict:
    """Check a slave's impedance mode: a static push, the torque limits on a step and a rigid wall.

    Args:
        factory: ``factory(context)`` returns a new, not yet started slave in impedance mode; it is called
            three times (the wall check's context carries a ``[scene]`` wall).
        push: ``push(slave, force_n)`` applies ``force_n`` (3,), N, in the base frame at the end-effector
            point during the next ``step()`` (the engine's external-force call; called every tick).
        dt_s: tick period, s.
        push_ticks: ticks of the push check (the displacement: the mean over the last ``average_ticks``).
        step_rad: the joint step of the limits check, rad, held ``step_ticks`` ticks.
        wall_gap_m: the wall's distance ahead of the hand along base x, m.
        rel_tol: relative tolerance of the closed forms (5 %: the force-loop issue's).
        wall_peak_max_n: the largest contact force allowed on the wall once settled (the averaging window), N.
        average_ticks: the averaging window of the push and the wall checks, ticks.
        step_ticks: ticks of the joint step.
        wall_overshoot_m: how far behind the wall the target is, m.
        wall_ticks: ticks of the wall check.
        ramp_ticks: ticks over which the wall check's target ramps in.

    Returns:
        ``push_displacement_m`` (3,), ``push_expected_m``, ``max_torque_ratio``, ``max_rate_ratio`` (of the
        limits: <= 1), ``wall_force_n``, ``wall_spring_n`` (``K`` x the target's penetration of the hand),
        ``wall_peak_n`` (the settled window's largest force), ``wall_impact_peak_n`` (the whole run's).

    Raises:
        ConformanceError: a check failed; the message names it and the numbers.
    """
    out: dict = {}
    force = np.array([PUSH_N, 0.0, 0.0])
    zero3 = np.zeros(3)
    # 1. static push -------------------------------------------------------------------------------------
    slave, name = _start(factory, SlaveContext(dt_s=dt_s))
    try:
        drive = _drive(name, slave)
        n = slave.n_dof
        k_x = float(drive.law.stiffness6[0])
        if not k_x > 0.0:
            fail(name, f"the impedance law's stiffness along x is {k_x} N/m; the push check needs K > 0")
        st = SlaveState(n)
        slave.read(st)
        q0, p0, quat0 = st.q_rad.copy(), st.ee_pos_m.copy(), st.ee_quat_xyzw.copy()
        zero_n = np.zeros(n)
        disp = np.zeros(3)
        for k in range(push_ticks):
            slave.command(q0, zero_n)
            push(slave, force)
            slave.step()
            slave.read(st)
            if k >= push_ticks - average_ticks:
                disp += st.ee_pos_m - p0
        push(slave, zero3)
        disp /= average_ticks
        expected = PUSH_N / k_x
        out["push_displacement_m"], out["push_expected_m"] = disp.tolist(), expected
        if not np.isfinite(disp).all() or abs(disp[0] - expected) > rel_tol * expected:
            fail(name, f"a static {PUSH_N} N push along base x moved the hand {disp[0] * 1e3:.2f} mm; the impedance "
                       f"law's K = {k_x} N/m gives F / K = {expected * 1e3:.2f} mm (allowed +-{rel_tol:.0%})")
        side = float(max(abs(disp[1]), abs(disp[2])))
        if side > rel_tol * expected:
            fail(name, f"a static {PUSH_N} N push along base x moved the hand {side * 1e3:.2f} mm sideways "
                       f"(y, z: {disp[1] * 1e3:.2f}, {disp[2] * 1e3:.2f} mm); allowed {rel_tol:.0%} of F / K")
    finally:
        slave.close()
    # 2. torque and torque-rate limits on a joint step ---------------------------------------------------
    slave, name = _start(factory, SlaveContext(dt_s=dt_s))
    try:
        drive = _drive(name, slave)
        law = drive.law
        lo, hi = np.asarray(slave.q_min_rad), np.asarray(slave.q_max_rad)
        slave.read(st)
        q = st.q_rad.copy()
        target = q + np.where(hi - q >= q - lo, step_rad, -step_rad)
        target = np.clip(target, lo, hi)
        steps_per_tick = max(1, round(dt_s / law.dt_s))
        rate_step = law.torque_rate_max_nm_s * (law.dt_s * steps_per_tick)
        prev = law.tau_prev_nm.copy()  # the torque the clamp starts from (the bias at start)
        worst_rate = worst_tau = 0.0
        for _ in range(step_ticks):
            slave.command(target, zero_n)
            slave.step()
            tau = drive.tau
            worst_rate = max(worst_rate, float(np.max(np.abs(tau - prev) / rate_step)))
            worst_tau = max(worst_tau, float(np.max(np.abs(tau) / law.torque_max_nm)))
            prev[:] = tau
        out["max_torque_ratio"], out["max_rate_ratio"] = worst_tau, worst_rate
        if worst_tau > 1.0 + 1e-12:
            fail(name, f"on a {step_rad} rad joint step a torque reached {worst_tau:.3f} x its limit "
                       f"{law.torque_max_nm.tolist()} N m")
        if worst_rate > 1.0 + 1e-9:
            fail(name, f"on a {step_rad} rad joint step a torque changed {worst_rate:.3f} x the torque-rate limit "
                       f"in one tick ({law.torque_rate_max_nm_s.tolist()} N m/s over {dt_s} s)")
        if worst_rate < 0.5:
            fail(name, f"a {step_rad} rad joint step moved the torques at most {worst_rate:.3f} x the rate limit "
                       "per tick: the drive's torques do not follow the law (or the step never reached it)")
    finally:
        slave.close()
    # 3. a rigid wall: contact force = K x the target's penetration -------------------------------------
    from exoframe.kinematics import ArmModel, DampedNewtonIK, quat_xyzw_to_matrix

    wall_x = float(p0[0] + wall_gap_m)
    scene = {"obstacles": [{"kind": "wall", "axis": "x", "surface_m": wall_x}]}
    slave, name = _start(factory, SlaveContext(dt_s=dt_s, scene=scene))
    try:
        arm = ArmModel.from_slave(slave)
        rot = np.zeros((3, 3))
        quat_xyzw_to_matrix(quat0, rot)
        q_t = np.zeros(n)
        goal = p0 + np.array([wall_gap_m + wall_overshoot_m, 0.0, 0.0])
        if not DampedNewtonIK(arm).solve(goal, rot, q0, q_t):
            fail(name, f"IK on {slave.urdf_path} found no joints for the wall check's target {goal.tolist()}")
        fx_sum = gap_sum = peak = impact = 0.0
        q_cmd = np.zeros(n)
        for k in range(wall_ticks):
            a = min(1.0, k / ramp_ticks)  # the target ramps in, as the motion filter would bring it
            np.multiply(q_t - q0, a, out=q_cmd)
            q_cmd += q0
            slave.command(q_cmd, zero_n)
            slave.step()
            slave.read(st)
            f_n = float(np.linalg.norm(st.wrench_n[:3]))
            impact = max(impact, f_n)
            if k >= wall_ticks - average_ticks:
                peak = max(peak, f_n)
                fx_sum += float(st.wrench_n[0])
                gap_sum += float(goal[0] - st.ee_pos_m[0])
        fx, spring = fx_sum / average_ticks, k_x * gap_sum / average_ticks
        out["wall_force_n"], out["wall_spring_n"], out["wall_peak_n"] = fx, spring, peak
        out["wall_impact_peak_n"] = impact
        if spring < 0.1 * k_x * wall_overshoot_m:
            fail(name, f"the hand went {-gap_sum / average_ticks * 1e3:.1f} mm past a target "
                       f"{wall_overshoot_m * 1e3:.0f} mm behind a wall at x = {wall_x:.3f} m: the wall did not stop it")
        if not np.isfinite(fx) or abs(fx + spring) > rel_tol * spring:
            fail(name, f"pushing into a wall: reported contact force F_x = {fx:.2f} N; the impedance spring "
                       f"K (x_target - x_hand) = {spring:.2f} N needs F_x = {-spring:.2f} N (the wrench on the "
                       f"robot, base frame; allowed +-{rel_tol:.0%})")
        if peak > wall_peak_max_n:
            fail(name, f"pushing into a wall the settled contact force reached {peak:.1f} N (allowed "
                       f"{wall_peak_max_n} N over the last {average_ticks} ticks)")
    finally:
        slave.close()
    return out
