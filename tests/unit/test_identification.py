"""The gravity identification's maths against independent computations, the friction fit, and the device
calibration file (round trip, refusals)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from exoframe.exo.as_built import AsBuiltDevice
from exoframe.exo.model import ExoModel
from exoframe.identification import calfile
from exoframe.identification.base_params import base_set, condition_number
from exoframe.identification.friction_fit import fit_coulomb_viscous, half_difference
from exoframe.identification.poses import envelope_poses, in_envelope
from exoframe.identification.procedure import CalibrationError, Plan, identify, prepare, structural_base
from exoframe.identification.regressor import StaticRegressor, inertias_from_parameters, parameters_of


@pytest.fixture(scope="module")
def models():
    nom = ExoModel(339.0, 256.0)
    dev = AsBuiltDevice.from_seed(5)
    true = ExoModel(339.0, 256.0, inertias=dev.inertias())
    reg = StaticRegressor(nom)
    return nom, dev, true, reg, structural_base(nom, reg)


def test_regressor_times_true_parameters_is_pinocchios_gravity(models):
    """Y(q) theta_true against computeGeneralizedGravity and RNEA(q, 0, 0) on the device's own 7-DOF model
    (a different pinocchio model: reduced, the sliders merged), at random poses over the whole range."""
    nom, _, true, reg, _ = models
    theta = parameters_of(true.full_model)
    data = true.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(nom.q_min_rad, nom.q_max_rad)
        g = pin.computeGeneralizedGravity(true.model, data, q)
        np.testing.assert_allclose(reg.at(q) @ theta, g, atol=1e-10)
        np.testing.assert_allclose(reg.at(q) @ theta, pin.rnea(true.model, data, q, np.zeros(7), np.zeros(7)),
                                   atol=1e-10)


def test_base_set_reproduces_every_torque_and_is_smaller(models):
    nom, _, true, reg, base = models
    qs = envelope_poses(nom, 30, np.random.default_rng(1))
    w = reg.stack(qs)
    assert 0 < base.rank < 36
    for theta in (parameters_of(true.full_model), np.random.default_rng(2).normal(size=36)):
        np.testing.assert_allclose(base.columns(w) @ base.project(theta), w @ theta, atol=1e-9)
    assert condition_number(base.columns(w)) < 100.0
    assert base_set(w).rank == base.rank


def test_exact_data_identifies_the_device_and_the_lifted_model_is_its_gravity(models):
    nom, _, true, reg, base = models
    pr = prepare(nom, Plan(n_train=14, n_heldout=20))
    theta_true = parameters_of(true.full_model)
    ys = np.array([reg.at(q) for q in pr.train])
    fit = identify(reg, base, ys, ys @ theta_true, parameters_of(nom.full_model))
    ident = ExoModel(339.0, 256.0, inertias=inertias_from_parameters(fit.theta, nom.full_model))
    for q in pr.heldout:
        np.testing.assert_allclose(ident.gravity(q), true.gravity(q), atol=1e-8)
        ident.update(q.copy())  # the compiled per-tick pass the master uses
        np.testing.assert_allclose(ident.gravity_nm, true.gravity(q), atol=1e-8)
    assert all(in_envelope(nom, q) for q in pr.train)
    assert pr.condition_number < Plan().max_condition_number


def test_a_degenerate_pose_set_is_refused_with_its_condition_number(models):
    nom = models[0]
    q = nom.home_q_rad.copy()
    with pytest.raises(CalibrationError, match=r"condition number is (inf|[0-9.e+]+)") as err:
        prepare(nom, Plan(), poses=np.repeat(q[None], 14, axis=0))
    assert "allowed at most 100" in str(err.value)


def test_friction_from_sweeps_there_and_back():
    """Synthetic sweeps of a joint with gravity 3 sin(q): tau = G(q) +- (c + b v); the half difference takes
    the gravity out and two speeds give c and b."""
    c, b = 0.21, 0.07
    pts = []
    for v in (0.15, 0.3):
        q = np.linspace(-0.1, 0.1, 200)
        fwd = np.column_stack([q, np.full_like(q, v), 3 * np.sin(q) + c + b * v])
        bwd = np.column_stack([q[::-1] + 1e-4, np.full_like(q, -v), 3 * np.sin(q[::-1] + 1e-4) - c - b * v])
        d, s = half_difference(fwd, bwd)
        pts.append((s, d))
    cc, bb = fit_coulomb_viscous(*zip(*pts))
    assert cc == pytest.approx(c, rel=1e-3) and bb == pytest.approx(b, rel=1e-2)


def _calibration(device_id="aimech-sim/seed-5"):
    dev = AsBuiltDevice.from_seed(5)
    th = parameters_of(ExoModel(339.0, 256.0, inertias=dev.inertias()).full_model)
    bodies = {}
    from exoframe.exo.as_built import ARM_BODY_JOINTS

    for k, name in enumerate(ARM_BODY_JOINTS):
        bodies[name] = calfile.BodyParams(mass_kg=th[4 * k], com_m=list(th[4 * k + 1:4 * k + 4] / th[4 * k]))
    return calfile.DeviceCalibration(
        device_id=device_id, date="2026-12-25T00:00:00+00:00", upper_arm_mm=339.0, forearm_mm=256.0,
        condition_number=5.0, base_parameter_count=14, bodies=bodies, coulomb_nm=list(dev.coulomb_nm),
        viscous_nm_s=list(dev.viscous_nm_s), train_poses_rad=[[0.0] * 7], heldout_poses_rad=[[0.0] * 7],
        heldout_rms_residual_nm={"nominal": 0.2, "identified": 0.01}, train_rms_residual_nm=0.01)


def test_calibration_file_round_trips_and_the_station_model_is_the_device(tmp_path):
    from exoframe.profile import profile_from_dict

    cal = _calibration()
    path = calfile.save_calibration(cal, tmp_path / "cal.json")
    back = calfile.load_calibration(path, "aimech-sim/seed-5")
    assert back == cal
    prof = profile_from_dict({"name": "op", "arm": {"upper_arm_mm": 339.0, "forearm_mm": 256.0},
                              "device": {"seed": 5, "calibration": str(path)}})
    exo = calfile.station_exo_model(prof)
    true = ExoModel(339.0, 256.0, inertias=AsBuiltDevice.from_seed(5).inertias())
    q = exo.home_q_rad.copy()
    exo.update(q)
    np.testing.assert_allclose(exo.gravity_nm, true.gravity(q), atol=1e-9)
    assert calfile.active_model(prof)[0].startswith("identified from")
    nominal = profile_from_dict({"name": "op", "arm": {"upper_arm_mm": 339.0, "forearm_mm": 256.0}})
    assert calfile.active_model(nominal)[0].startswith("nominal")


def test_a_calibration_for_another_device_is_refused_by_name(tmp_path):
    path = calfile.save_calibration(_calibration("aimech-sim/seed-5"), tmp_path / "cal.json")
    with pytest.raises(calfile.CalibrationFileError, match=r"for device 'aimech-sim/seed-5', not this device "
                                                          r"'aimech-sim/seed-6'"):
        calfile.load_calibration(path, "aimech-sim/seed-6")


@pytest.mark.parametrize("damage", ["truncate", "field", "binary"])
def test_a_corrupted_calibration_gives_one_line_naming_the_file(tmp_path, damage):
    path = calfile.save_calibration(_calibration(), tmp_path / "cal.json")
    text = path.read_text()
    if damage == "truncate":
        path.write_text(text[: len(text) // 2])
    elif damage == "field":
        data = json.loads(text)
        data["coulomb_nm"] = [0.1] * 3
        path.write_text(json.dumps(data))
    else:
        path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(calfile.CalibrationFileError) as err:
        calfile.load_calibration(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and "\n" not in msg


def test_profile_show_names_the_active_model(tmp_path, capsys):
    from exoframe.cli.main import main
    from exoframe.profile import new_profile, save_profile, update_profile

    cal = calfile.save_calibration(_calibration(), tmp_path / "cal.json")
    prof = update_profile(new_profile("op", 339.0, 256.0), device={"seed": 5, "calibration": str(cal)})
    save_profile(prof, tmp_path / "op.toml")
    assert main(["profile", "show", str(tmp_path / "op.toml")]) == 0
    assert f"# dynamics model: identified from {cal}" in capsys.readouterr().out
    save_profile(update_profile(prof, device={"seed": 6, "calibration": str(cal)}), tmp_path / "op.toml")
    assert main(["profile", "show", str(tmp_path / "op.toml")]) == 0
    assert "UNUSABLE calibration" in capsys.readouterr().out
