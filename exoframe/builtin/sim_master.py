"""Simulated exoskeleton master: an operator whose hand draws a figure-eight, worn by the exo model.

Two modes:

- ``kinematic``: the exo's joints follow the operator's hand exactly (position IK on the exo model each tick);
  the torque the station writes is recorded but does not move the arm. Used for the teleop demo.
- ``dynamic``: the exo's joints are integrated through pinocchio forward dynamics under the written motor
  torque plus the operator's arm, modelled as an impedance pulling the hand along the intended path (and a
  weak joint-space posture spring for the redundant elbow). Force feedback can then push the operator back.

Readings carry Gaussian encoder noise. The intended path's joint trajectory comes from the same IK.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from exoframe.exo.figure_eight import FigureEight
from exoframe.kinds.base import PluginConfig
from exoframe.kinds.master import MasterContext, MasterDevice, MasterState

#: ticks of encoder noise drawn at once
NOISE_BLOCK = 1024
#: the operator's hand, which grips the handle and so moves with the exo's last link (de Leva 1996, "Adjustments
#: to Zatsiorsky-Seluyanov's segment inertia parameters", J. Biomech. 29(9), Table 4, male): mass 0.61 % of the
#: 73.0 kg reference body, length 86.2 mm (wrist joint centre to the third metacarpale), centre of mass at 79.0 %
#: of it, radii of gyration about the centre of mass 62.8 % (sagittal axis: the palm normal, here the deviation
#: axis), 51.3 % (transverse: the flexion axis) and 40.1 % (longitudinal) of the length
HAND_MASS_KG = 0.0061 * 73.0
HAND_LENGTH_M = 0.0862
HAND_COM_FRACTION = 0.790
HAND_GYRATION_FRACTIONS = (0.401, 0.513, 0.628)  # about the link-7 x (longitudinal), y (flexion), z (deviation)


class SimExoMaster(MasterDevice):
    """The operator + exoskeleton in simulation. Declares arm-length sensing and a hardware e-stop input."""

    senses_arm_length = True
    has_hardware_estop = True

    class Config(PluginConfig):
        """Settings of the simulated operator and exo: path, noise, operator impedance (dynamic mode)."""

        mode: Literal["kinematic", "dynamic"] = Field("kinematic", description="see module docstring")
        width_m: float = Field(0.1, ge=0.0, le=0.4, description="figure-eight width, m")
        freq_hz: float = Field(0.5, ge=0.0, le=2.0, description="figure-eight frequency, Hz")
        plane: Literal["yz", "xy", "xz"] = Field("yz", description="plane of the figure-eight in the exo base frame")
        centre_offset_m: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                                             description="offset of the figure's centre from the home hand position, m")
        ramp_s: float = Field(1.0, ge=0.0, le=10.0, description="smooth start duration, s")
        noise_rad: float = Field(1e-4, ge=0.0, le=0.01, description="encoder noise std, rad")
        noise_rad_s: float = Field(1e-3, ge=0.0, le=0.1, description="velocity noise std, rad/s")
        seed: int = Field(0, description="noise seed (runs are reproducible)")
        operator_stiffness_n_m: float = Field(400.0, gt=0.0,
                                              description="operator hand impedance stiffness, N/m (dynamic mode)")
        operator_damping_n_s_m: float = Field(40.0, gt=0.0,
                                              description="operator hand impedance damping, N s/m (dynamic mode)")
        posture_stiffness_nm_rad: float = Field(2.0, ge=0.0,
                                                description="operator joint posture stiffness, N m/rad (dynamic mode)")
        posture_damping_nm_s_rad: float = Field(0.3, ge=0.0,
                                                description="operator joint damping, N m s/rad (dynamic mode)")
        hand_mass_kg: float = Field(0.0, ge=0.0, le=2.0,
                                    description="the operator's hand mass, kg, carried by the exo's last link in the "
                                                "dynamics (HAND_MASS_KG = 0.445: de Leva 1996's male hand; its "
                                                "weight is the operator's own, its inertia is not); 0: a massless "
                                                "operator (dynamic mode)")
        substeps: int = Field(4, ge=1, le=50, description="integration substeps per tick (dynamic mode)")
        arm_length_step: list[float] = Field([], max_length=3,
                                             description="[t_s, upper_arm_mm, forearm_mm]: from t_s the wearer slides "
                                                         "the extensions to these lengths (exercises the live model "
                                                         "update)")
        arm_slide_mm_s: float = Field(20.0, gt=0.0, le=200.0, description="speed of that slide, mm/s")

    def __init__(self, config: "SimExoMaster.Config", context: MasterContext) -> None:
        super().__init__(config, context)
        from exoframe.exo.model import ExoModel

        prof = context.profile
        self.upper_mm = prof.arm.upper_arm_mm
        self.fore_mm = prof.arm.forearm_mm
        # the device's own copy of the arm (the station's model is the controller's, kept separate): the
        # as-built device of the profile's [device] seed (exoframe.exo.as_built) when it names one
        device = prof.device.as_built() if hasattr(prof, "device") else None
        self.arm = ExoModel(self.upper_mm, self.fore_mm, inertias=device.inertias() if device is not None else None)
        self._coulomb = device.coulomb_nm.copy() if device is not None else np.zeros(7)
        self._viscous = device.viscous_nm_s.copy() if device is not None else np.zeros(7)
        self._dq_before = np.zeros(7)
        self._has_friction = device is not None
        add_operator_hand(self.arm, config.hand_mass_kg)
        self._hand_weight = np.zeros(7)  # the hand's gravity torque, which the operator's own muscles carry
        self._hand_data = self.arm.model.createData()
        self.intent = ExoModel(self.upper_mm, self.fore_mm)
        self.rng = np.random.default_rng(config.seed)
        # encoder noise, drawn NOISE_BLOCK ticks at a time (one generator call per tick costs ~2-5 us):
        # row k = [q noise (7), dq noise (7)], the order the draws would have had tick by tick
        self._noise = np.zeros((NOISE_BLOCK, 14))
        self._noise_row = NOISE_BLOCK
        self.dt = context.dt_s
        self.q = self.arm.home_q_rad.copy()
        self.dq = np.zeros(7)
        self.q_int = self.q.copy()
        self.dq_int = np.zeros(7)
        self.tau_cmd = np.zeros(7)
        self.tau_op = np.zeros(7)
        self.ddq = np.zeros(7)
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._q_prev = self.q.copy()
        self._f = np.zeros(3)
        self.intent.update(self.q)
        centre = self.intent.ee_pos_m + np.asarray(config.centre_offset_m)
        self.path = FigureEight(centre, config.width_m, config.freq_hz, config.plane, config.ramp_s)
        self.estop_pressed = False  # set by tests / fault injection to emulate the button
        self.sim_ns = 0  # time spent simulating the operator and the arm (excluded from tick compute)
        clock = context.clock  # timed on the session's compute basis, to subtract like for like
        self._ns = clock.compute_ns if clock is not None else time.perf_counter_ns

    # ------------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Put the exo at its home posture, at rest, with the operator's intent there too."""
        self.q[:] = self.arm.home_q_rad
        self.dq.fill(0.0)
        self.q_int[:] = self.q

    def _follow_intent(self, t_s: float) -> None:
        """Intended joint posture and rate at ``t_s``: IK of the figure-eight hand position."""
        self.path.sample(t_s, self._pos, self._vel)
        self._q_prev[:] = self.q_int
        self.intent.ik_position(self._pos, self._q_prev, self.q_int)
        np.subtract(self.q_int, self._q_prev, out=self.dq_int)
        self.dq_int /= self.dt

    def _maybe_change_arm(self, t_s: float) -> None:
        step = self.config.arm_length_step
        if len(step) == 3 and t_s >= step[0] and (self.upper_mm, self.fore_mm) != (step[1], step[2]):
            d = self.config.arm_slide_mm_s * self.dt
            self.upper_mm += max(-d, min(d, step[1] - self.upper_mm))
            self.fore_mm += max(-d, min(d, step[2] - self.fore_mm))
            self.arm.set_arm_lengths_mm(self.upper_mm, self.fore_mm)
            self.intent.set_arm_lengths_mm(self.upper_mm, self.fore_mm)

    def _integrate(self) -> None:
        """Advance the worn arm one tick under motor torque + operator impedance (semi-implicit Euler)."""
        cfg = self.config
        h = self.dt / cfg.substeps
        arm = self.arm
        for _ in range(cfg.substeps):
            arm.update(self.q)
            # operator: Cartesian spring-damper at the hand toward the intended point, mapped by J^T
            np.subtract(self._pos, arm.ee_pos_m, out=self._f)
            self._f *= cfg.operator_stiffness_n_m
            self._f -= cfg.operator_damping_n_s_m * (arm.jac_p @ self.dq - self._vel)
            np.dot(arm.jac_p.T, self._f, out=self.tau_op)
            self.tau_op += cfg.posture_stiffness_nm_rad * (self.q_int - self.q)
            self.tau_op -= cfg.posture_damping_nm_s_rad * self.dq
            self.tau_op += self.tau_cmd
            if self.config.hand_mass_kg > 0.0:  # pinocchio's G(q) has the hand, the compiled chain's does not
                g_worn = pin.computeGeneralizedGravity(arm.model, self._hand_data, self.q)
                np.subtract(g_worn, arm.gravity_nm, out=self._hand_weight)
                self.tau_op += self._hand_weight
            # the joints' own friction (as-built device): viscous, and Coulomb while sliding
            if self._has_friction:
                self.tau_op -= self._viscous * self.dq + self._coulomb * np.sign(self.dq)
            arm.forward_dynamics(self.q, self.dq, self.tau_op, self.ddq)
            self._dq_before[:] = self.dq
            self.dq += h * self.ddq
            if self._has_friction:  # a sliding joint whose speed would reverse sticks
                self.dq[(self._dq_before * self.dq < 0.0) & (self._coulomb > 0.0)] = 0.0
            self.q += h * self.dq
            # the end stops are hard and inelastic: a joint that reaches one stops there (its speed into the
            # stop is gone), as a real joint's does; a clipped angle with its speed kept would read as motion
            lo, hi = self.q < arm.q_min_rad, self.q > arm.q_max_rad
            if lo.any() or hi.any():
                self.dq[(lo & (self.dq < 0)) | (hi & (self.dq > 0))] = 0.0
                np.clip(self.q, arm.q_min_rad, arm.q_max_rad, out=self.q)

    def read(self, t_s: float, state: MasterState) -> None:
        """Advance the simulated operator and exo to ``t_s`` (s) and fill ``state`` with the noisy reading."""
        ns = self._ns
        t0 = ns()
        self._read(t_s, state)
        # the operator and the arm are the simulated world, like pybullet's physics: timed apart
        self.sim_ns += ns() - t0

    def _read(self, t_s: float, state: MasterState) -> None:
        self._maybe_change_arm(t_s)
        self._follow_intent(t_s)
        if self.config.mode == "kinematic":
            self.q[:] = self.q_int
            self.dq[:] = self.dq_int
        else:
            self._integrate()
        if self._noise_row == NOISE_BLOCK:
            self._draw_noise()
        row = self._noise[self._noise_row]
        self._noise_row += 1
        np.add(self.q, row[:7], out=state.q_rad)
        np.add(self.dq, row[7:], out=state.dq_rad_s)
        state.tau_measured_nm[:] = self.tau_cmd
        state.arm_lengths_m[0] = self.upper_mm * 1e-3
        state.arm_lengths_m[1] = self.fore_mm * 1e-3
        state.estop = self.estop_pressed
        state.fault_code = 0

    def _draw_noise(self) -> None:
        self.rng.standard_normal(out=self._noise)
        self._noise[:, :7] *= self.config.noise_rad
        self._noise[:, 7:] *= self.config.noise_rad_s
        self._noise_row = 0

    def write(self, tau_nm: np.ndarray) -> None:
        """Store the commanded joint torques ``tau_nm`` (7,), N m; they drive the arm in dynamic mode."""
        self.tau_cmd[:] = tau_nm

    def safe_stop(self) -> None:
        """Command zero torque."""
        self.tau_cmd.fill(0.0)


def add_operator_hand(arm, mass_kg: float) -> None:
    """Add the operator's hand (``mass_kg``, with de Leva's proportions, see :data:`HAND_MASS_KG`) to the last
    body of ``arm``'s pinocchio model, which its forward dynamics and :meth:`~exoframe.exo.model.ExoModel.gravity`
    use (the compiled chain behind ``update()`` keeps the exo's own links). The hand's long axis is the last
    link's x axis, along which the handle sits; its centre of mass lies at 79 % of its length from the wrist,
    about where the fist closes on the handle."""
    if mass_kg <= 0.0:
        return
    model = arm.model
    j = model.njoints - 1
    r = np.array(HAND_GYRATION_FRACTIONS) * HAND_LENGTH_M
    hand = pin.Inertia(mass_kg, np.array([HAND_COM_FRACTION * HAND_LENGTH_M, 0.0, 0.0]), np.diag(mass_kg * r**2))
    model.inertias[j] = model.inertias[j] + hand
