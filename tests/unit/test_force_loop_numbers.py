"""The force loop's closed-form numbers quoted in docs/control.md (contact experiment's defaults)."""

import numpy as np
import pytest

from exoframe.builtin.sim_master import SimExoMaster
from exoframe.experiments.contact import CONTACT_SLAVE_CONFIG, TABLE_STIFFNESS_N_M, force_loop_numbers


def test_loop_numbers_of_the_contact_defaults():
    cfg = SimExoMaster.Config()
    k_s = CONTACT_SLAVE_CONFIG["pybullet"]["impedance"]["translational_stiffness_n_m"][2]
    r = force_loop_numbers(k_s, TABLE_STIFFNESS_N_M, 0.5, 1.0, cfg.operator_stiffness_n_m, cfg.operator_damping_n_s_m)
    assert r["k_eff_n_m"] == pytest.approx(779.2, abs=0.1)  # 800 and 3e4 N/m in series
    assert r["loop_gain"] == pytest.approx(0.974, abs=1e-3)  # just below 1: small-gain holds, barely
    assert r["hand_mass_kg"] == pytest.approx(0.28, abs=0.01)  # the exo's Cartesian mass along z at home
    assert r["zeta_free"] > 1.0 and r["zeta_contact"] > 1.0  # the master side is over-damped, free and in contact


def test_hand_mass_is_the_inverse_of_the_operational_space_inertia():
    """Lambda = (J M^-1 J^T)^-1 against an independent route: 1/2 v' Lambda v is the least kinetic energy of
    any joint motion that gives the hand velocity v."""
    from exoframe.exo.model import ExoModel

    arm = ExoModel(339.0, 256.0)
    arm.update(arm.home_q_rad)
    m, j = arm.mass_matrix(arm.home_q_rad), arm.jac_p
    lam = np.linalg.inv(j @ np.linalg.inv(m) @ j.T)
    v = np.array([0.0, 0.0, 1.0])
    # independent: the least-energy dq over J dq = v, as dq = pinv(J) v + N z minimised over z (SVD null space)
    dq_p = np.linalg.pinv(j) @ v
    n = np.linalg.svd(j)[2][3:].T  # (7, 4) null-space basis
    z = np.linalg.solve(n.T @ m @ n, -n.T @ m @ dq_p)
    dq = dq_p + n @ z
    assert np.allclose(j @ dq, v)
    assert 0.5 * dq @ m @ dq == pytest.approx(0.5 * v @ lam @ v, rel=1e-9)
    assert force_loop_numbers()["hand_mass_kg"] == pytest.approx(lam[2, 2], rel=1e-9)


def test_ablation_loop_gain_is_above_one():
    """The 1-DoF ablation (docs/control.md): 2000 N/m servo and 5e4 N/m wall in series, lambda_f 0.5, K_op 400."""
    from exoframe.experiments.ablation import AblationParams

    p = AblationParams()
    r = force_loop_numbers(p.slave_kp_n_per_m, p.wall_stiffness_n_per_m, p.lambda_f, p.scale,
                           p.operator_stiffness_n_per_m, p.operator_damping_n_s_per_m, p.master_mass_kg)
    assert r["loop_gain"] == pytest.approx(2.40, abs=0.01)
    assert np.sqrt((p.operator_stiffness_n_per_m + r["reflected_stiffness_n_m"]) / p.master_mass_kg) / (
        2 * np.pi) == pytest.approx(4.2, abs=0.1)  # the ~4 Hz contact mode, Hz
