"""What the operator felt: the force feedback a run reflected to the exoskeleton, from its trace.

``f_ref_x..z`` is eq. (7)'s force reference F_ref = lambda_f F_ext (N, exo base frame), the force the strategy
turns into joint torque; ``alpha`` is eq. (14)'s blend weight (C3: 1 in free space, down to ``alpha_high`` in
contact). Over the ticks in contact (|F_ext| above the contact metric's threshold) the peak and RMS of |F_ref|
say how hard the surface pushed back on the operator's hand, beside the contact force the robot measured.
"""

from __future__ import annotations

import numpy as np

from exoframe.runtime.trace import CONTACT_METRIC_N


def operator_feel(rows: np.ndarray, index: dict) -> dict | None:
    """``{f_ref_peak_n, f_ref_rms_n, contact_ticks, alpha_min}`` (None without the master's columns)."""
    if "f_ref_x" not in index or "f_x" not in index or not rows.shape[0]:
        return None
    f_ext = np.nan_to_num(np.linalg.norm(rows[:, index["f_x"]: index["f_x"] + 3], axis=1))
    f_ref = np.nan_to_num(np.linalg.norm(rows[:, index["f_ref_x"]: index["f_ref_x"] + 3], axis=1))
    contact = f_ext > CONTACT_METRIC_N
    return {"f_ref_peak_n": float(f_ref.max()),
            "f_ref_rms_n": float(np.sqrt(np.mean(f_ref[contact] ** 2))) if contact.any() else 0.0,
            "contact_ticks": int(contact.sum()),
            "alpha_min": float(rows[:, index["alpha"]].min()) if "alpha" in index else 1.0}
