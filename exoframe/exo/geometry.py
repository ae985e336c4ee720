"""Fixed facts of the AIMech mechanism that profiles and models both check against."""

#: adjustable range of the upper-arm extension (shoulder J3 to elbow J4 spacing), mm
UPPER_ARM_RANGE_MM = (280.0, 380.0)
#: adjustable range of the forearm extension (elbow J4 to wrist J5 spacing), mm
FOREARM_RANGE_MM = (220.0, 300.0)
#: actuated joints, shoulder to wrist
JOINT_NAMES = (
    "shoulder_flexion", "shoulder_abduction", "shoulder_rotation",
    "elbow_flexion",
    "wrist_pronation", "wrist_flexion", "wrist_deviation",
)
#: motor model per actuated joint
MOTOR_MODELS = ("RS03", "RS03", "RS03", "DM4340", "DM4310", "DM4310", "DM4310")
#: motors' peak torque, N m (RS03 60, DM4340 28, DM4310 10: vendor datasheets, see urdf/README.md)
MOTOR_PEAK_NM = (60.0, 60.0, 60.0, 28.0, 10.0, 10.0, 10.0)
#: motors' rated (continuous) torque, N m (RS03 20, DM4340 9, DM4310 3)
MOTOR_RATED_NM = (20.0, 20.0, 20.0, 9.0, 3.0, 3.0, 3.0)


def check_arm_lengths_mm(upper_arm_mm: float, forearm_mm: float) -> None:
    """Raise ``ValueError`` naming the allowed range if either length is outside the mechanism's range."""
    for label, value, (lo, hi) in (("upper-arm", upper_arm_mm, UPPER_ARM_RANGE_MM),
                                   ("forearm", forearm_mm, FOREARM_RANGE_MM)):
        if not (lo <= value <= hi):  # also rejects NaN
            raise ValueError(f"{label} length {value} mm is outside the mechanism's adjustable range "
                             f"{lo:g}-{hi:g} mm")
