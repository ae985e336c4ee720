"""The as-built simulated device differs from the nominal model by the stated perturbation, for any seed, and
the nominal compensation leaves a residual on it (static torque error, sag with the hands off)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from exoframe.exo import as_built as ab
from exoframe.exo.model import ExoModel, load_full_model
from exoframe.identification.poses import envelope_poses

NOMINAL = load_full_model()


@pytest.mark.parametrize("seed", range(0, 200, 7))
def test_every_seed_stays_inside_the_stated_ranges(seed):
    d = ab.AsBuiltDevice.from_seed(seed)
    assert np.all((d.mass_scale >= ab.MASS_SCALE_RANGE[0]) & (d.mass_scale <= ab.MASS_SCALE_RANGE[1]))
    assert np.linalg.norm(d.com_offset_m, axis=1).max() <= ab.COM_OFFSET_MAX_M
    assert np.all((d.cable_kg >= ab.CABLE_KG_RANGE[0]) & (d.cable_kg <= ab.CABLE_KG_RANGE[1]))
    assert np.all((d.cuff_kg >= ab.CUFF_KG_RANGE[0]) & (d.cuff_kg <= ab.CUFF_KG_RANGE[1]))
    c_nom, b_nom = ab.nominal_friction()
    lo, hi = ab.FRICTION_SCALE_RANGE
    assert np.all((d.coulomb_nm >= lo * c_nom) & (d.coulomb_nm <= hi * c_nom))
    assert np.all((d.viscous_nm_s >= lo * b_nom) & (d.viscous_nm_s <= hi * b_nom))


def test_the_device_model_is_the_nominal_one_perturbed_as_stated():
    """Body by body, from the pinocchio model the simulator integrates: mass = nominal x factor (+ the extras
    on the bodies that carry them), centre of mass moved by the stated offset (bodies without extras)."""
    d = ab.AsBuiltDevice.from_seed(11)
    dev = ExoModel(339.0, 256.0, inertias=d.inertias()).full_model
    extras = {}
    for masses, points in ((d.cable_kg, ab.CABLE_POINTS), (d.cuff_kg, ab.CUFF_POINTS)):
        for m, (name, _) in zip(masses, points):
            extras[name] = extras.get(name, 0.0) + m
    for k, name in enumerate(ab.ARM_BODY_JOINTS):
        nom, got = NOMINAL.inertias[NOMINAL.getJointId(name)], dev.inertias[dev.getJointId(name)]
        assert got.mass == pytest.approx(nom.mass * d.mass_scale[k] + extras.get(name, 0.0), rel=1e-12)
        if name not in extras:
            np.testing.assert_allclose(got.lever, np.array(nom.lever) + d.com_offset_m[k], atol=1e-12)
    # the passive scapular bodies and the rest of the model are untouched
    for j in range(1, 7):
        assert dev.inertias[j].isApprox(NOMINAL.inertias[j])
    assert ab.AsBuiltDevice.from_seed(11).mass_scale.tolist() == d.mass_scale.tolist()  # reproducible
    assert ab.AsBuiltDevice.from_seed(12).mass_scale.tolist() != d.mass_scale.tolist()
    with pytest.raises(ValueError, match="non-negative"):
        ab.AsBuiltDevice.from_seed(-1)


def test_nominal_compensation_leaves_a_static_torque_error_on_every_device():
    nom = ExoModel(339.0, 256.0)
    qs = envelope_poses(nom, 20, np.random.default_rng(4))
    for seed in range(10):
        dev = ExoModel(339.0, 256.0, inertias=ab.AsBuiltDevice.from_seed(seed).inertias())
        err = np.array([dev.gravity(q) - nom.gravity(q) for q in qs])
        # independent: pinocchio's RNEA at zero speed and acceleration on the device's own model
        data = dev.model.createData()
        rnea = np.array([pin.rnea(dev.model, data, q, np.zeros(7), np.zeros(7)) for q in qs])
        np.testing.assert_allclose(rnea, [dev.gravity(q) for q in qs], atol=1e-10)
        rms = float(np.sqrt(np.mean(err ** 2)))
        assert rms > 0.05, f"seed {seed}: nominal residual only {rms:.3f} N m"


def test_the_motor_simulator_sags_under_nominal_compensation_and_holds_under_the_true_one():
    """The AIMech motor simulator integrates the device of the seed: the nominal G fed forward (hands off)
    lets the arm sag; the device's own G holds it (its friction does the rest)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[2] / "plugins" / "exoframe-aimech" / "tests"))
    from aimech_helpers import sim_config

    from exoframe_aimech.motor_sim import MotorSimulator

    d = ab.AsBuiltDevice.from_seed(3)
    moved = {}
    for name, model in (("nominal", ExoModel(339.0, 256.0)), ("true", ExoModel(339.0, 256.0, inertias=d.inertias()))):
        sim = MotorSimulator(sim_config(), 0.002, device=d)
        assert [m.coulomb for m in sim.motors] == pytest.approx(d.coulomb_nm.tolist())
        for m in sim.motors:
            m.enabled, m.rs_mode = True, 2
        q0 = np.array([m.q for m in sim.motors])
        for _ in range(1500):  # 3 s
            g = model.gravity(np.array([m.q for m in sim.motors]))
            for m in sim.motors:
                m.cmd = (0.0, 0.0, 0.0, 0.0, g[m.index] * m.joint.direction / m.joint.gear)
            sim._step_all()
        moved[name] = float(np.abs(np.array([m.q for m in sim.motors]) - q0).max())
    assert moved["nominal"] > 0.05  # rad: a sag the operator would feel
    assert moved["true"] < 1e-6


def test_sim_exo_integrates_the_profiles_device_and_the_seed_flag_overrides_it():
    from exoframe.builtin.sim_master import SimExoMaster
    from exoframe.kinds.master import MasterContext
    from exoframe.profile import ProfileError, new_profile, update_profile, with_device_seed

    prof = update_profile(new_profile("op", 339.0, 256.0), device={"seed": 4})
    prof = with_device_seed(prof, 9)  # --device-seed 9
    assert prof.device.seed == 9 and prof.device.device_id() == "aimech-sim/seed-9"
    master = SimExoMaster(SimExoMaster.Config(mode="dynamic"), MasterContext(profile=prof, dt_s=0.002,
                                                                             exo=ExoModel(339.0, 256.0)))
    q = master.arm.home_q_rad.copy()
    true = ExoModel(339.0, 256.0, inertias=ab.AsBuiltDevice.from_seed(9).inertias())
    np.testing.assert_allclose(master.arm.gravity(q), true.gravity(q), atol=1e-12)
    assert np.abs(master.arm.gravity(q) - ExoModel(339.0, 256.0).gravity(q)).max() > 0.05
    np.testing.assert_allclose(master._coulomb, ab.AsBuiltDevice.from_seed(9).coulomb_nm)
    with pytest.raises(ProfileError, match="--device-seed -1"):
        with_device_seed(prof, -1)
