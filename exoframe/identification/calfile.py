"""The device calibration file: what ``exoframe calibrate dynamics`` identified, stored with the device.

JSON, validated by pydantic on load. It names the device it belongs to (``device_id``); loading it for
another device, or loading a file that is not valid, raises :class:`CalibrationFileError` whose message is
one line naming the file. The master builds its model from it (:func:`station_exo_model`) when the
profile's ``[device] calibration`` points at one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from exoframe.exceptions import ConfigError
from exoframe.exo.as_built import ARM_BODY_JOINTS

FORMAT = "exoframe-device-calibration"
VERSION = 1


class CalibrationFileError(ConfigError):
    """A device calibration file that cannot be used; the message is one line naming the file."""


class _M(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class BodyParams(_M):
    """One body's identified mass and centre of mass (carrying joint's frame)."""

    mass_kg: float = Field(gt=0.0)
    com_m: list[float] = Field(min_length=3, max_length=3)


class DeviceCalibration(_M):
    """The file's content (all torques N m, speeds rad/s)."""

    format: str = Field(FORMAT, pattern=f"^{FORMAT}$")
    version: int = Field(VERSION, ge=1, le=VERSION)
    device_id: str = Field(min_length=1)
    date: str = Field(min_length=10, description="ISO date-time of the calibration (UTC)")
    upper_arm_mm: float
    forearm_mm: float
    criterion: str = "2-norm condition number of the stacked base regressor"
    condition_number: float = Field(gt=0.0)
    base_parameter_count: int = Field(ge=1)
    bodies: dict[str, BodyParams]
    coulomb_nm: list[float] = Field(min_length=7, max_length=7)
    viscous_nm_s: list[float] = Field(min_length=7, max_length=7)
    train_poses_rad: list[list[float]]
    heldout_poses_rad: list[list[float]]
    heldout_rms_residual_nm: dict[str, float]
    train_rms_residual_nm: float = Field(ge=0.0)

    def inertias(self, nominal_full_model=None) -> dict:
        """{joint: pinocchio.Inertia} for :class:`~exoframe.exo.model.ExoModel` (rotational inertia: nominal,
        scaled with the mass; the static calibration cannot see it)."""
        import pinocchio as pin

        if nominal_full_model is None:
            from exoframe.exo.model import load_full_model

            nominal_full_model = load_full_model()
        out = {}
        for name, b in self.bodies.items():
            nom = nominal_full_model.inertias[nominal_full_model.getJointId(name)]
            out[name] = pin.Inertia(b.mass_kg, np.array(b.com_m), np.array(nom.inertia) * (b.mass_kg / nom.mass))
        return out


def from_result(res) -> DeviceCalibration:
    """The file content of a :class:`~exoframe.identification.procedure.CalibrationResult`."""
    th = res.fit.theta
    bodies = {}
    for k, name in enumerate(ARM_BODY_JOINTS):
        m = float(th[4 * k])
        bodies[name] = BodyParams(mass_kg=m, com_m=[float(x) / m for x in th[4 * k + 1:4 * k + 4]])
    return DeviceCalibration(
        device_id=res.device_id, date=res.date, upper_arm_mm=res.upper_arm_mm, forearm_mm=res.forearm_mm,
        condition_number=res.fit.condition_number, base_parameter_count=res.fit.base.rank, bodies=bodies,
        coulomb_nm=[float(x) for x in res.coulomb_nm], viscous_nm_s=[float(x) for x in res.viscous_nm_s],
        train_poses_rad=np.round(res.train_q, 6).tolist(), heldout_poses_rad=np.round(res.heldout_q, 6).tolist(),
        heldout_rms_residual_nm={k: res.heldout_rms(k) for k in res.heldout_pred},
        train_rms_residual_nm=res.fit.train_rms_nm)


def save_calibration(cal: DeviceCalibration, path) -> Path:
    """Write ``cal`` atomically to ``path`` (JSON); returns the path."""
    from exoframe.profile import atomic_write_text

    text = json.dumps(cal.model_dump(mode="json"), indent=1) + "\n"
    DeviceCalibration.model_validate(json.loads(text))  # what is written reads back
    atomic_write_text(path, text)
    return Path(path)


def load_calibration(path, expected_device_id: str | None = None) -> DeviceCalibration:
    """Read and validate a calibration file; with ``expected_device_id`` a file of another device is refused."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        cal = DeviceCalibration.model_validate(data)
    except FileNotFoundError:
        raise CalibrationFileError(f"{p}: no such device calibration file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CalibrationFileError(f"{p}: not a readable device calibration file ({type(err).__name__}: "
                                   f"{str(err).splitlines()[0]})") from None
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        raise CalibrationFileError(f"{p}: not a valid device calibration file (field '{loc}': {e['msg']}; "
                                   f"{err.error_count()} problem(s))") from None
    if not set(cal.bodies) <= set(ARM_BODY_JOINTS):
        raise CalibrationFileError(f"{p}: unknown bodies {sorted(set(cal.bodies) - set(ARM_BODY_JOINTS))}; "
                                   f"allowed: {', '.join(ARM_BODY_JOINTS)}")
    if expected_device_id is not None and cal.device_id != expected_device_id:
        raise CalibrationFileError(f"{p}: calibration is for device {cal.device_id!r}, not this device "
                                   f"{expected_device_id!r}; calibrate this device (exoframe calibrate dynamics)")
    return cal


def profile_calibration_path(profile, profile_path=None) -> Path | None:
    """The calibration file the profile's ``[device]`` table names (relative to the profile's folder), or None."""
    dev = getattr(profile, "device", None)
    if dev is None or not dev.calibration:
        return None
    p = Path(dev.calibration)
    if not p.is_absolute() and profile_path is not None:
        p = Path(profile_path).parent / p
    return p


def active_model(profile, profile_path=None) -> tuple[str, DeviceCalibration | None]:
    """('nominal', None) or ('identified from <file> (<device>, <date>)', calibration) for ``profile``."""
    path = profile_calibration_path(profile, profile_path)
    if path is None:
        return "nominal (exoframe/exo/mass_properties.py; no device calibration in the profile)", None
    cal = load_calibration(path, profile.device.device_id())
    return f"identified from {path} (device {cal.device_id}, {cal.date})", cal


def station_exo_model(profile, profile_path=None):
    """The controller's :class:`~exoframe.exo.model.ExoModel`: the profile's device calibration when present,
    else the nominal model."""
    from exoframe.exo.model import ExoModel

    _, cal = active_model(profile, profile_path)
    inertias = cal.inertias() if cal is not None else None
    return ExoModel(profile.arm.upper_arm_mm, profile.arm.forearm_mm, inertias=inertias)
