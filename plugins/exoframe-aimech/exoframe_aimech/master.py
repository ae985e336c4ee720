"""``aimech``: the AIMech exoskeleton over CAN as an exoframe master device.

With ``simulate = true`` (and every bus on python-can's ``virtual`` interface) the plugin starts the in-process
:class:`~exoframe_aimech.motor_sim.MotorSimulator` on the same channels first, so the real driver runs against
simulated motors frame for frame: ``exoframe run --master aimech --profile profiles/aimech-sim.toml``.
"""

from __future__ import annotations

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

    def start(self) -> None:
        """Start the simulator (when configured), then the driver's start-up sequence."""
        if self.config.simulate:
            from exoframe_aimech.motor_sim import MotorSimulator

            prof = self.context.profile
            upper = prof.arm.upper_arm_mm if prof is not None else 339.0
            fore = prof.arm.forearm_mm if prof is not None else 256.0
            kw = {"fits": self.fits} if self.fits is not None else {}
            self.simulator = MotorSimulator(self.config, self.context.dt_s, upper, fore, **kw).start()
        try:
            self.driver.start()
        except BaseException:
            self._stop_simulator()
            raise

    def read(self, t_s: float, state: MasterState) -> None:
        """Read every motor at ``t_s`` (s) and fill ``state`` with the driver's latest joint state."""
        d = self.driver
        d.read(t_s)
        np.copyto(state.q_rad, d.q_rad)
        np.copyto(state.dq_rad_s, d.dq_rad_s)
        np.copyto(state.tau_measured_nm, d.tau_nm)
        np.copyto(state.arm_lengths_m, d.arm_lengths_m)
        state.estop = d.estop
        state.fault_code = d.fault_code

    def write(self, tau_nm: np.ndarray) -> None:
        """Send joint torques ``tau_nm`` (7,), N m, to the motors."""
        self.driver.write(tau_nm)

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
            self.simulator = None

    @property
    def fault_message(self) -> str:
        """The first fault in words ('' while healthy)."""
        return str(self.driver.fault) if self.driver.fault is not None else ""
