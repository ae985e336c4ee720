"""Identifying the exoskeleton's own gravity and friction (``exoframe calibrate dynamics``).

- :mod:`.regressor`: the static (zero velocity, zero acceleration) joint-torque regressor from pinocchio and the
  arm's parameter vector (mass and first moments per body);
- :mod:`.base_params`: the identifiable base set (Gautier and Khalil) by QR with column pivoting;
- :mod:`.poses`: well-conditioned static poses inside the safety envelope;
- :mod:`.rig`: driving a master device pose by pose (hold, dither, sweep) and reading its motors' torques;
- :mod:`.friction_fit`: Coulomb + viscous friction per joint from constant-velocity sweeps;
- :mod:`.calfile`: the device calibration file;
- :mod:`.procedure`: the whole calibration, its held-out check and the hands-off drift.
"""
