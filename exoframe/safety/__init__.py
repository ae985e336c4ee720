"""The safety layer: what every session applies whatever plugins are loaded.

- :mod:`faults` — structured fault records and the append-only, latched :class:`FaultLog`.
- :mod:`master_envelope` — operator-side torque / speed / acceleration envelope and the master safe state.
- :mod:`sensor_check` — validation of master readings before they are used or sent.
- :mod:`slave_filter` — slave target shaping: QP safety filter (Cartesian speed, workspace, joint limits)
  then Ruckig jerk limiting.
- :mod:`watchdog`, :mod:`estop`, :mod:`jam` — stops and detectors.
- :mod:`config` — the profile's ``[safety]`` table, validated.
"""
