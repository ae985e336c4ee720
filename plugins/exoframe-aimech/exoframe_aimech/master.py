"""``aimech``: the AIMech exoskeleton over CAN as an exoframe master device.

With ``simulate = true`` (and every bus on python-can's ``virtual`` interface) the plugin starts the
:class:`~exoframe_aimech.motor_sim.MotorSimulator` first, so the real driver runs against simulated motors frame
for frame: in the stations' process on the virtual channels, or (``simulator.process = true``) in a process of
its own on UDP loopback buses (:mod:`exoframe_aimech.sim_process`), as real motors sit on the far side of the
bus: ``exoframe run --master aimech --profile profiles/aimech-sim.toml``.
"""

from __future__ import annotations

import time

import numpy as np

from exoframe.kinds.master import MasterContext, MasterDevice, MasterState
from exoframe_aimech.config import AimechConfig
from exoframe_aimech.driver import AimechDriver


def profile_arm_fits(profile):
    """((slope, intercept) upper, (slope, intercept) forearm) from the profile's rheostat calibration, or None."""
    arm = getattr(profile, "arm", None)
    if arm is None or arm.upper_calibration is None or arm.forearm_calibration is None:
        return None
    u, f = arm.upper_calibration, arm.forearm_calibration
    return (u.slope_mm_per_v, u.intercept_mm), (f.slope_mm_per_v, f.intercept_mm)


class AimechMaster(MasterDevice):
    """RobStride RS03 shoulder + DAMIAO DM4340/DM4310 elbow and wrist, arm-length rheostats, e-stop button.

    With the simulator in its own process (``simulator.process``) and a session clock that measures compute in
    wall time, ``sim_ns`` accumulates the time the driver waits for the simulated motors' replies (wall time
    less this thread's CPU time): the loop excludes it from tick compute, as it excludes pybullet's physics
    step. On a clock that measures compute in CPU time (the sim clock's default) the wait is off the CPU and
    already out of the tick's compute, so nothing is added. On hardware ``sim_ns`` stays 0: the bus's real
    round trip is part of the tick.

    Capabilities: arm-length sensing (the ADC node, through the profile's calibration fit), a hardware e-stop
    (wired to the same node; a silent node also asserts it) and torque sensing (the motors' reported torque).
    """

    Config = AimechConfig
    senses_arm_length = True
    has_hardware_estop = True
    senses_torque = True

    def __init__(self, config: AimechConfig, context: MasterContext) -> None:
        super().__init__(config, context)
        self.fits = profile_arm_fits(context.profile)
        self.driver = AimechDriver(config, context.dt_s, self.fits)
        self.simulator = None
        self._exo = None
        # the simulator runs in its own process and the tick is timed in wall time: the wait for its replies
        # is the world's, added to sim_ns
        self._wait_is_world = False

    def start(self) -> None:
        """Start the simulator (when configured), then the driver's start-up sequence."""
        if self.config.simulate:
            from exoframe_aimech.motor_sim import MotorSimulator

            prof = self.context.profile
            upper = prof.arm.upper_arm_mm if prof is not None else 339.0
            fore = prof.arm.forearm_mm if prof is not None else 256.0
            # the as-built device the profile names (its seed), not the controller's nominal model
            seed = prof.device.seed if prof is not None and hasattr(prof, "device") else None
            if self.config.simulator.process:  # on the far side of the bus, in its own process
                from exoframe_aimech.sim_process import SimulatorProcess

                self.simulator = SimulatorProcess(self.config, self.context.dt_s, upper, fore, self.fits,
                                                  device_seed=seed).start()
                self.driver = AimechDriver(self.simulator.bus_config(), self.context.dt_s, self.fits)
                clock = self.context.clock
                self._wait_is_world = getattr(clock, "compute_basis", "wall") == "wall"  # CPU time: already out
            else:
                kw = {"fits": self.fits} if self.fits is not None else {}
                if seed is not None:
                    from exoframe.exo.as_built import AsBuiltDevice

                    kw["device"] = AsBuiltDevice.from_seed(seed)
                self.simulator = MotorSimulator(self.config, self.context.dt_s, upper, fore, **kw).start()
        exo = self.context.exo
        self._exo = exo
        try:
            # the first torque frame after enable holds the device's weight at the posture read before enable
            self.driver.start(self._gravity_at if exo is not None else None)
        except BaseException:
            self._stop_simulator()
            raise

    def read(self, t_s: float, state: MasterState) -> None:
        """Read every motor at ``t_s`` (s) and fill ``state`` with the driver's latest joint state."""
        d = self.driver
        if self._wait_is_world:
            c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
            d.read(t_s)
            self._blocked(c0, w0)
        else:
            d.read(t_s)
        np.copyto(state.q_rad, d.q_rad)
        np.copyto(state.dq_rad_s, d.dq_rad_s)
        np.copyto(state.tau_measured_nm, d.tau_nm)
        np.copyto(state.arm_lengths_m, d.arm_lengths_m)
        state.estop = d.estop
        state.fault_code = d.fault_code

    def _gravity_at(self, q_rad: np.ndarray) -> np.ndarray:
        """The device's gravity torque (7,), N m, at ``q_rad`` (its own exo model; the live G is in there)."""
        self._exo.update(q_rad)
        return self._exo.gravity_nm

    def write(self, tau_nm: np.ndarray) -> None:
        """Send joint torques ``tau_nm`` (7,), N m, to the motors.

        During the driver's torque ramp-in the device's gravity torque at the latest reading is the part sent
        whole (only the rest ramps), so enabling never drops the exoskeleton's weight onto the operator.
        """
        d = self.driver
        if self._wait_is_world:
            c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        if self._exo is not None and d.ticks * d.dt_s < self.config.torque_ramp_s:
            d.write(tau_nm, self._gravity_at(d.q_rad))  # the ramp's first second only
        else:
            d.write(tau_nm)
        if self._wait_is_world:
            self._blocked(c0, w0)

    def _blocked(self, cpu0_ns: int, wall0_ns: int) -> None:
        """Add the wall time this thread spent waiting (not computing) since ``wall0_ns`` to ``sim_ns``: with
        the simulator in its own process that wait is the simulated motors' and the bus's, the world's time
        (as pybullet's physics step is), so the stations' tick compute holds the driver's own cost."""
        self.sim_ns += max(0, (time.perf_counter_ns() - wall0_ns) - (time.thread_time_ns() - cpu0_ns))

    def safe_stop(self) -> None:
        """Put the motors in the safe state (the driver's safe stop)."""
        self.driver.safe_stop()

    def close(self) -> None:
        """Disable every motor, release the buses, stop the simulator. Never raises."""
        try:
            self.driver.close()
        finally:
            self._stop_simulator()

    def _stop_simulator(self) -> None:
        if self.simulator is not None:
            self.simulator.close()
            # what the simulated motors saw (an in-process simulator): each one's enables, disables, and
            # whether it was left enabled, for the record (``diagnostics()``) once the simulator is gone
            motors = getattr(self.simulator, "motors", None)
            if motors is not None:
                self.simulated_motors = [{"index": m.index, "enables": m.enable_commands,
                                          "disables": m.disable_commands, "enabled": bool(m.enabled)}
                                         for m in motors if m.index >= 0]
            self.simulator = None

    def diagnostics(self) -> dict:
        """The CAN buses' counts for ``summary.json`` (``device``; :mod:`exoframe_aimech.can_diagnostics`)."""
        out = {"can": self.driver.can_diagnostics.summary()}
        if getattr(self, "simulated_motors", None) is not None:
            out["simulated_motors"] = self.simulated_motors
        return out

    @property
    def events(self) -> list:
        """Warnings as ``(t_s, kind, text)``, appended as they happen (the station copies them to its events)."""
        return self.driver.can_diagnostics.events

    @property
    def fault_message(self) -> str:
        """The first fault in words ('' while healthy)."""
        return str(self.driver.fault) if self.driver.fault is not None else ""
