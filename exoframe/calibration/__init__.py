"""Per-user arm-length calibration (paper: "Arm length parametric modeling estimation experiment", Fig. 10).

- :mod:`.rheostat`: least-squares line L = a V + b from (voltage, length) pairs, with acceptance thresholds;
- :mod:`.repeatability`: length deviations over repeated wearings against the first;
- :mod:`.store`: writing a fit into a profile (atomically, the old fit kept in ``arm.calibration_history``);
- :mod:`.plots`: Fig. 10a / 10b;
- :mod:`.samples`: synthetic calibration data from a known line plus noise (the shipped test data).
"""

from exoframe.calibration.repeatability import RepeatabilityResult, repeatability
from exoframe.calibration.rheostat import (
    CalibrationError,
    FitThresholds,
    RheostatFit,
    check_fit,
    fit_rheostat,
    load_calibration_csv,
)

__all__ = ["CalibrationError", "FitThresholds", "RheostatFit", "check_fit", "fit_rheostat", "load_calibration_csv",
           "RepeatabilityResult", "repeatability"]
