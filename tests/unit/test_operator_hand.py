"""The simulated operator's hand (de Leva 1996) in the worn arm's dynamics, and why the contact loop needs it."""

import numpy as np
import pinocchio as pin

from exoframe.builtin.sim_master import (
    HAND_COM_FRACTION,
    HAND_GYRATION_FRACTIONS,
    HAND_LENGTH_M,
    HAND_MASS_KG,
    add_operator_hand,
)
from exoframe.exo.model import ExoModel
from exoframe.profile import load_profile
from exoframe.safety.master_envelope import MasterEnvelope

DT = 0.002


def _arms():
    bare, worn = ExoModel(339.0, 256.0), ExoModel(339.0, 256.0)
    add_operator_hand(worn, HAND_MASS_KG)
    return bare, worn


def test_hand_adds_its_parallel_axis_inertia_to_the_last_joint():
    """The last joint (deviation, link-7 z) turns only the last body: its mass-matrix entry grows by the hand's
    m (d^2 + r_z^2), d the centre of mass on link-7 x, r_z the radius of gyration about the palm normal."""
    bare, worn = _arms()
    q = bare.home_q_rad
    d = HAND_COM_FRACTION * HAND_LENGTH_M
    r_z = HAND_GYRATION_FRACTIONS[2] * HAND_LENGTH_M
    extra = worn.mass_matrix(q)[6, 6] - bare.mass_matrix(q)[6, 6]
    assert abs(extra - HAND_MASS_KG * (d**2 + r_z**2)) < 1e-12
    assert 0.440 < HAND_MASS_KG < 0.450  # 0.61 % of de Leva's 73 kg male


def test_hand_weight_is_what_pinocchio_adds_to_gravity():
    """The hand's weight (which the operator carries) is J_com^T m g from the hand's own Jacobian."""
    bare, worn = _arms()
    q = bare.home_q_rad + np.array([0.1, -0.2, 0.3, -0.1, 0.4, 0.2, -0.3])
    worn.update(q)
    m, dat = worn.model, worn.model.createData()
    j = m.njoints - 1
    com_local = np.array([HAND_COM_FRACTION * HAND_LENGTH_M, 0.0, 0.0])
    # independent: central differences of the hand's potential energy m g z_com(q)
    def z_com(qq):
        pin.forwardKinematics(m, dat, qq)
        return (dat.oMi[j].act(com_local))[2]

    g = 9.81
    grad = np.array([(z_com(q + 1e-6 * e) - z_com(q - 1e-6 * e)) / 2e-6 for e in np.eye(7)])
    assert np.allclose(worn.gravity(q) - worn.gravity_nm, HAND_MASS_KG * g * grad, atol=1e-6)


def test_the_envelope_damping_is_discretely_stable_on_the_bare_wrist_too():
    """The limit damping kd acts through a torque held for one tick: on a joint of inertia I it is stable only for
    kd dt / I < 2. Uncapped, the bare exo wrist failed it (the 7-DOF loop rang at 250 Hz at 12 rad/s); the envelope
    now caps it (with the law's own kd on top) at the lightest posture's bound, so it holds with or without a hand."""
    bare, worn = _arms()
    prof = load_profile("profiles/demo.toml")
    kd = MasterEnvelope(prof, DT).kd_nm_s_per_rad + np.asarray(prof.gains.kd_nm_s_per_rad)
    q = bare.home_q_rad
    uncapped = 0.25 * MasterEnvelope(prof, DT).tau_max_nm / np.radians(120.0)
    assert np.any(uncapped[4:] * DT / np.diag(bare.mass_matrix(q))[4:] > 2.0)  # what the cap prevents
    ratio_bare = kd * DT / np.diag(bare.mass_matrix(q))
    ratio_worn = kd * DT / np.diag(worn.mass_matrix(q))
    assert np.all(ratio_bare < 2.0)
    assert np.all(ratio_worn < 1.5)
