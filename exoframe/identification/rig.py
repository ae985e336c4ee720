"""Driving a master device for identification: move, hold with a dither, sweep, let go; reading its torques.

The rig talks to any :class:`~exoframe.kinds.master.MasterDevice` through ``read`` / ``write``, the calls the
master station makes: on the AIMech that is the CAN driver, whose measured torque is each motor's reported
torque (its phase current x torque constant, as the drivers decode it), in simulation the same driver against
the motor simulator. Each tick: read, a joint PD around a reference plus the controller's nominal gravity
(``tau = G_nom(q) + K_p (q_ref - q) + K_d (dq_ref - dq)``), write. Time is the device's tick count x dt
(session time; the simulator steps once per tick).

A hold superimposes a small sinusoidal dither on the pose and averages over whole cycles: Coulomb friction
(c sign(dq), odd in the speed) and the inertial torque then average out, where a still joint could stick
anywhere in its friction band; the regressor is averaged over the same samples, so the average is exact for
the gravity term (tau = Y theta is linear in Y).
"""

from __future__ import annotations

import math

import numpy as np

from exoframe.kinds.master import MasterState

#: the rig's joint PD, N m/rad and N m s/rad (stiff enough to break the dither through the friction band)
KP_NM_RAD = (60.0, 60.0, 40.0, 30.0, 6.0, 6.0, 6.0)
KD_NM_S_RAD = (6.0, 7.0, 2.5, 2.4, 0.2, 0.2, 0.18)


class Rig:
    """A master device driven tick by tick. ``gravity_exo``: the model whose G(q) is fed forward (nominal)."""

    def __init__(self, device, gravity_exo, dt_s: float, kp=KP_NM_RAD, kd=KD_NM_S_RAD) -> None:
        self.device = device
        self.exo = gravity_exo
        self.dt = float(dt_s)
        self.kp = np.array(kp, dtype=float)
        self.kd = np.array(kd, dtype=float)
        self.state = MasterState()
        self.t = 0.0
        self.ticks = 0
        self.tau = np.zeros(7)
        self.q_ref = np.zeros(7)
        self.dq_ref = np.zeros(7)

    # --- one tick -------------------------------------------------------------------------------------
    def read(self) -> MasterState:
        """Read the device at the current session time; a device fault stops the calibration."""
        self.device.read(self.t, self.state)
        if self.state.fault_code or self.state.estop:
            raise RuntimeError(f"device fault (code {self.state.fault_code}, e-stop {self.state.estop}) at "
                               f"t = {self.t:.3f} s: calibration stopped")
        return self.state

    def write(self, tau_nm) -> None:
        """Send ``tau_nm`` (7,) and advance session time one tick."""
        np.copyto(self.tau, tau_nm)
        self.device.write(self.tau)
        self.t += self.dt
        self.ticks += 1

    def pd_tick(self) -> MasterState:
        """Read, then write G_nom(q) + PD toward (q_ref, dq_ref); returns the reading."""
        st = self.read()
        self.exo.update(st.q_rad.copy())
        tau = self.exo.gravity_nm + self.kp * (self.q_ref - st.q_rad) + self.kd * (self.dq_ref - st.dq_rad_s)
        self.write(tau)
        return st

    # --- segments -------------------------------------------------------------------------------------
    def start(self, settle_s: float) -> np.ndarray:
        """Hold the posture found at start for ``settle_s`` (the driver's torque ramp); returns it."""
        st = self.read()
        self.q_ref[:] = st.q_rad
        self.dq_ref[:] = 0.0
        self.exo.update(st.q_rad.copy())
        self.write(self.exo.gravity_nm)
        self.run(settle_s)
        return self.q_ref.copy()

    def run(self, duration_s: float) -> None:
        """PD ticks at the current reference for ``duration_s``."""
        for _ in range(int(round(duration_s / self.dt))):
            self.pd_tick()

    def move_to(self, q_target, duration_s: float) -> None:
        """Quintic (minimum-jerk) reference from the current one to ``q_target`` in ``duration_s``."""
        q0 = self.q_ref.copy()
        d = np.asarray(q_target, dtype=float) - q0
        n = max(1, int(round(duration_s / self.dt)))
        for k in range(1, n + 1):
            s = k / n
            self.q_ref[:] = q0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
            self.dq_ref[:] = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s
            self.pd_tick()
        self.dq_ref[:] = 0.0

    def hold(self, q_target, settle_s: float, cycles: int, dither_rad, dither_hz: float, regressor=None,
             every: int = 2, tol_nm: float = 0.02, extra_cycles: int = 1):
        """Hold ``q_target`` with a dither ``dither_rad`` (7,) at ``dither_hz``; after ``settle_s`` average
        ``cycles`` whole cycles. While the last two cycles' mean torques differ by more than ``tol_nm`` at any
        joint (the move's transient not yet gone), up to ``extra_cycles`` more run and the last ``cycles``
        count. Returns (mean measured torque (7,), mean regressor (7, n) or None, mean q (7,))."""
        q_t = np.asarray(q_target, dtype=float)
        a = np.asarray(dither_rad, dtype=float)
        w = 2 * math.pi * dither_hz
        n_settle = int(round(settle_s / self.dt))
        n_cycle = int(round(1.0 / dither_hz / self.dt))
        per_cycle = []  # (tau sum, y sum, q sum, count) of each averaged cycle
        k = 0
        while True:
            tt = k * self.dt
            ramp = min(1.0, 2.0 * tt / max(settle_s, 1e-9))  # the dither eases in over half the settle
            self.q_ref[:] = q_t + ramp * a * math.sin(w * tt)
            self.dq_ref[:] = ramp * a * w * math.cos(w * tt)
            st = self.pd_tick()
            if k >= n_settle:
                c = (k - n_settle) // n_cycle
                if c == len(per_cycle):
                    per_cycle.append([np.zeros(7), None, np.zeros(7), 0])
                if (k - n_settle) % every == 0:
                    acc = per_cycle[c]
                    acc[0] += st.tau_measured_nm
                    acc[2] += st.q_rad
                    if regressor is not None:
                        y = regressor.at(st.q_rad.copy())
                        acc[1] = y if acc[1] is None else acc[1] + y
                    acc[3] += 1
                if (k - n_settle + 1) % n_cycle == 0 and len(per_cycle) >= cycles:
                    m1 = per_cycle[-1][0] / per_cycle[-1][3]
                    m0 = per_cycle[-2][0] / per_cycle[-2][3] if len(per_cycle) > 1 else m1
                    if np.abs(m1 - m0).max() <= tol_nm or len(per_cycle) >= cycles + extra_cycles:
                        break
            k += 1
        self.q_ref[:] = q_t
        self.dq_ref[:] = 0.0
        used = per_cycle[-cycles:]
        n = sum(u[3] for u in used)
        tau = sum(u[0] for u in used) / n
        y = None if regressor is None else sum(u[1] for u in used) / n
        return tau, y, sum(u[2] for u in used) / n

    def sweep(self, joint: int, q_from: float, q_to: float, speed_rad_s: float, accel_s: float, skip_s: float,
              gravity_exo=None, rest_held: bool = True):
        """Move ``joint``'s reference from ``q_from`` to ``q_to`` (the others held): the speed eases up to
        ``speed_rad_s`` over ``accel_s`` (smoothstep; a step in the reference speed would kick the joint with
        K_d v, whose decay biases the sweep), runs constant, eases down over the last ``accel_s``. Returns
        (q, dq, tau) of that joint sampled in the constant part, from ``skip_s`` after it begins; with
        ``gravity_exo`` its G(q) at each sample's full posture is taken off tau (the held joints stick at slightly
        different places each way, which moves this joint's gravity).

        ``rest_held``: once the speed is up, the held joints' references move to where they stand (they are
        stuck in their friction band), so none of them leans on its own stiction with K_p times the error the
        speed-up's inertial kick left; a held joint that does lean couples into the swept one's torque, by a
        different amount each way (measured on the simulator: the shoulder abduction's torque off by 1.3x
        the shoulder rotation's leftover 0.14 N m, one way only). Feed the identified G forward meanwhile, so
        the held joints' gravity is carried by the loop, not by their stiction."""
        dist = abs(q_to - q_from)
        v = math.copysign(speed_rad_s, q_to - q_from)
        dur = dist / speed_rad_s + accel_s  # each easing covers v accel_s / 2
        n = int(round(dur / self.dt))
        out = []
        q = q_from
        held = np.arange(7) != joint
        k_rest = int(round(accel_s / self.dt))
        for k in range(n):
            tt = (k + 1) * self.dt
            if rest_held and k == k_rest:
                self.q_ref[held] = self.state.q_rad[held]
            s_up = min(1.0, tt / accel_s)
            s_dn = min(1.0, max(0.0, (dur - tt) / accel_s))
            vel = v * min(3 * s_up**2 - 2 * s_up**3, 3 * s_dn**2 - 2 * s_dn**3)
            q += vel * self.dt
            self.q_ref[joint] = q
            self.dq_ref[joint] = vel
            st = self.pd_tick()
            if accel_s + skip_s <= tt <= dur - accel_s:
                tau = st.tau_measured_nm[joint]
                if gravity_exo is not None:
                    gravity_exo.update(st.q_rad.copy())
                    tau -= gravity_exo.gravity_nm[joint]
                out.append((st.q_rad[joint], st.dq_rad_s[joint], tau))
        self.dq_ref[joint] = 0.0
        self.q_ref[joint] = q_to
        return np.array(out)

    def hands_off(self, model_exo, duration_s: float, friction_ff=None) -> np.ndarray:
        """Let go: write only ``model_exo``'s G(q) (plus ``friction_ff(dq)`` if given) for ``duration_s``, the
        master's gravity compensation with the operator's hands off. Returns the joint angles (ticks, 7)."""
        n = int(round(duration_s / self.dt))
        qs = np.zeros((n + 1, 7))
        for k in range(n + 1):
            st = self.read()
            qs[k] = st.q_rad
            model_exo.update(st.q_rad.copy())
            tau = model_exo.gravity_nm.copy()
            if friction_ff is not None:
                tau += friction_ff(st.dq_rad_s)
            self.write(tau)
        self.q_ref[:] = qs[-1]
        return qs
