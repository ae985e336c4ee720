"""Per-operator profiles: one TOML file per person, validated by pydantic, saved atomically.

A profile is one person: arm lengths and their rheostat calibration, physiological torque maxima, the
teleoperation scale s and force scale lambda_f, the master gains, which plugins to use with their
configs, and the typed ``control`` and ``safety`` tables, validated here once so consumers read fields
(``profile.safety.jam.stall_time_s``). :func:`load_profile` accepts a path or a name looked up in
:func:`profiles_dir`.
"""

from __future__ import annotations

import math
import os
import stat
import tempfile
import tomllib
from pathlib import Path
from typing import Annotated, Any

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from exoframe.control.config import ControlConfig
from exoframe.exceptions import ConfigError
from exoframe.exo.device_config import DeviceConfig
from exoframe.exo.geometry import FOREARM_RANGE_MM, UPPER_ARM_RANGE_MM
from exoframe.realtime_config import RealtimeConfig
from exoframe.safety.config import SafetyConfig

ENV_PROFILES_DIR = "EXOFRAME_PROFILES_DIR"
#: 50th-percentile adult physiological joint torque maxima, N m, shoulder to wrist (sources: docs/safety.md)
DEFAULT_PHYSIOLOGICAL_MAX_NM = (60.0, 55.0, 35.0, 50.0, 8.0, 9.0, 8.0)
#: the highest physiological maximum a profile may give, N m: the upper end of the healthy-adult ranges in
#: docs/safety.md (a stronger operator's value may be raised to it, never past it)
PHYSIOLOGICAL_CEILING_NM = (75.0, 65.0, 50.0, 75.0, 10.0, 13.0, 11.0)

Vec7 = Annotated[list[float], Field(min_length=7, max_length=7)]


class ProfileError(ConfigError):
    """A profile file that cannot be used; the message names the file, the field and what is allowed."""


class _Strict(BaseModel):
    # NaN and +-inf are refused in every float field (a NaN compares False: it would pass every bound)
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


def _check_finite_tree(value: Any, where: str = "") -> None:
    """Raise ValueError naming the first NaN / inf float in a free-form TOML table (nested dicts and lists)."""
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where or 'value'}: {value!r} is not a finite number; allowed: finite numbers only")
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_finite_tree(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite_tree(v, f"{where}[{i}]" if where else f"[{i}]")


class SegmentCalibration(_Strict):
    """A sliding-rheostat fit L = slope * V + intercept for one arm segment (paper Fig. 10a)."""

    slope_mm_per_v: float = Field(description="fit slope, mm/V")
    intercept_mm: float = Field(description="fit intercept, mm")
    r2: float = Field(ge=0.0, le=1.0, description="coefficient of determination")
    ssr_mm2: float = Field(ge=0.0, description="sum of squared residuals, mm^2")
    max_residual_mm: float = Field(ge=0.0, description="largest |residual|, mm")
    n: int = Field(ge=2, description="number of (V, L) points")
    date: str = Field(description="ISO date of the calibration")


class ArmConfig(_Strict):
    """The operator's measured segment lengths and the rheostat calibrations behind them."""

    upper_arm_mm: float = Field(description=f"shoulder-elbow length, mm, "
                                            f"{UPPER_ARM_RANGE_MM[0]:g}-{UPPER_ARM_RANGE_MM[1]:g}")
    forearm_mm: float = Field(description=f"elbow-wrist length, mm, {FOREARM_RANGE_MM[0]:g}-{FOREARM_RANGE_MM[1]:g}")
    upper_calibration: SegmentCalibration | None = None
    forearm_calibration: SegmentCalibration | None = None
    calibration_history: list[dict[str, Any]] = Field(default_factory=list,
                                                      description="earlier fits, newest last")

    @field_validator("calibration_history")
    @classmethod
    def _history_finite(cls, v: list[dict[str, Any]]) -> list[dict[str, Any]]:
        _check_finite_tree(v)
        return v

    @field_validator("upper_arm_mm")
    @classmethod
    def _upper_in_range(cls, v: float) -> float:
        lo, hi = UPPER_ARM_RANGE_MM
        if not lo <= v <= hi:
            raise ValueError(f"{v} mm is outside the mechanism's adjustable range {lo:g}-{hi:g} mm")
        return v

    @field_validator("forearm_mm")
    @classmethod
    def _forearm_in_range(cls, v: float) -> float:
        lo, hi = FOREARM_RANGE_MM
        if not lo <= v <= hi:
            raise ValueError(f"{v} mm is outside the mechanism's adjustable range {lo:g}-{hi:g} mm")
        return v


class LimitsConfig(_Strict):
    """Operator-side limits. The session enforces 80 % of these (and never more than the motor's peak)."""

    physiological_max_nm: Vec7 = Field(default=list(DEFAULT_PHYSIOLOGICAL_MAX_NM),
                                       description="per-joint physiological torque maximum, N m")

    @field_validator("physiological_max_nm")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        # the enforced bound is min(0.8 x this, the motor's peak): a profile can never lift it past the motor;
        # the value itself is at most the strongest healthy adults' (docs/safety.md)
        for i, (x, ceiling) in enumerate(zip(v, PHYSIOLOGICAL_CEILING_NM)):
            if not (x > 0 and x <= ceiling):
                raise ValueError(f"joint {i}: {x} N m; allowed: a physiological maximum > 0 and <= {ceiling:g} N m "
                                 f"(the ceilings, shoulder to wrist: {list(PHYSIOLOGICAL_CEILING_NM)} N m, "
                                 "docs/safety.md)")
        return v


class TeleopConfig(_Strict):
    """Master–slave scaling (eq. 5 and 7)."""

    scale: float = Field(default=1.0, gt=0.0, le=10.0, description="position scale factor s, dimensionless")
    lambda_f: float = Field(default=0.5, ge=0.0, le=10.0, description="force scale lambda_f, dimensionless")
    master_to_slave_rpy_rad: list[float] = Field(
        default=[0.0, 0.0, 0.0], min_length=3, max_length=3,
        description="rotation of the exoskeleton base frame into the slave base frame (roll, pitch, yaw), rad; "
                    "the default of every pose mapping (motion is rotated by it, F_ext back by its inverse)")
    command_filter_tau_s: float = Field(
        default=0.0, ge=0.0, le=0.05,
        description="time constant of each of the two first-order stages that low-pass the hand pose the master "
                    "sends (exoframe.control.command_filter: the joint encoders' quantisation jitter), s; lag "
                    "2 (1 - a) / a ticks, a = 1 - exp(-dt / tau) (6.17 ms at 4 ms and 500 Hz), gain "
                    "1 / (1 + (2 pi f tau)^2) (0.94 at 10 Hz); 0 (the default): off. Measured on the stability "
                    "grid in docs/control.md (4 ms: 29 of 48 bounce cases hold against 25, but 4 extra reflex "
                    "trips and C2/C3's sustained press 17-18 % lower), so it is opt-in")


class GainsConfig(_Strict):
    """Master impedance gains of eq. (9)/(16): diagonal K_p and K_d."""

    kp_nm_per_rad: Vec7 = Field(default=[30.0, 30.0, 20.0, 20.0, 4.0, 4.0, 4.0],
                                description="diagonal of K_p, N m/rad (each finite and > 0: positive definite)")
    kd_nm_s_per_rad: Vec7 = Field(default=[1.0, 1.0, 0.6, 0.6, 0.1, 0.1, 0.1],
                                  description="diagonal of K_d, N m s/rad (each finite and > 0: positive definite)")

    @field_validator("kp_nm_per_rad", "kd_nm_s_per_rad")
    @classmethod
    def _positive_definite(cls, v: list[float]) -> list[float]:
        for i, x in enumerate(v):
            if not x > 0:
                raise ValueError(f"joint {i}: {x}; a diagonal gain matrix is positive definite only if every "
                                 "entry is > 0")
        return v

    @model_validator(mode="after")
    def _stable(self):
        # the sampled law's stability region on the lightest worn joint (exoframe.safety.gain_bounds)
        from exoframe.safety.gain_bounds import PROFILE_RATE_HZ, gain_errors

        errors = gain_errors(self.kp_nm_per_rad, self.kd_nm_s_per_rad, PROFILE_RATE_HZ)
        if errors:
            raise ValueError("; ".join(errors))
        return self


class PluginChoice(_Strict):
    """Which plugin of one kind to use, and its config table (validated by the plugin's own ``Config``)."""

    name: str = Field(min_length=1, description="entry-point name, see `exoframe plugins`")
    config: dict[str, Any] = Field(default_factory=dict)

    @field_validator("config")
    @classmethod
    def _config_finite(cls, v: dict[str, Any]) -> dict[str, Any]:
        _check_finite_tree(v)  # the plugin's own Config validates the rest
        return v


class PluginsConfig(_Strict):
    """The plugin of each kind this operator's sessions use."""

    master: PluginChoice = PluginChoice(name="sim-exo")
    slave: PluginChoice = PluginChoice(name="pybullet")
    mapping: PluginChoice = PluginChoice(name="scaled-pose")
    feedback: PluginChoice = PluginChoice(name="none")


class Profile(_Strict):
    """One operator. Sections other than these are rejected (typos never pass silently)."""

    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$",
                      description="operator id: letters, digits, '_', '.', '-'")
    arm: ArmConfig
    limits: LimitsConfig = LimitsConfig()
    teleop: TeleopConfig = TeleopConfig()
    gains: GainsConfig = GainsConfig()
    plugins: PluginsConfig = PluginsConfig()
    #: the subsystem tables, typed and validated here at load (an absent table gives the documented defaults)
    control: ControlConfig = Field(default_factory=ControlConfig,
                                   description="control-law parameters of eq. (10)-(15), see exoframe.control.config")
    safety: SafetyConfig = Field(default_factory=SafetyConfig,
                                 description="safety thresholds, see exoframe.safety.config")
    #: the exoskeleton worn: its id or simulated seed, and its dynamics calibration (exoframe.exo.device_config)
    device: DeviceConfig = Field(default_factory=DeviceConfig)
    realtime: RealtimeConfig = Field(default_factory=RealtimeConfig,
                                     description="scheduling, CPU placement, mlock, gc: exoframe.realtime_config")
    #: free-form: the slave plugin validates it
    scene: dict[str, Any] = Field(default_factory=dict, description="slave scene: obstacles, see the slave plugin")

    @field_validator("scene")
    @classmethod
    def _scene_finite(cls, v: dict[str, Any]) -> dict[str, Any]:
        _check_finite_tree(v)
        return v


# ------------------------------------------------------------------------------------------------------
def profiles_dir(override: str | os.PathLike | None = None) -> Path:
    """Where named profiles live: ``override``, else ``$EXOFRAME_PROFILES_DIR``, else the user config dir."""
    if override:
        return Path(override)
    env = os.environ.get(ENV_PROFILES_DIR)
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_config_dir("exoframe")) / "profiles"


#: the example profiles shipped inside the package (package data; in a clone, the repository's ``profiles/``)
SHIPPED_PROFILES_DIR = Path(__file__).resolve().parent / "profiles"


def shipped_profiles() -> list[Path]:
    """The example profiles that ship with exoframe (``demo``, ``aimech-sim``, ...), sorted by name."""
    return sorted(SHIPPED_PROFILES_DIR.glob("*.toml")) if SHIPPED_PROFILES_DIR.is_dir() else []


def resolve_profile_path(name_or_path: str | os.PathLike, directory: str | os.PathLike | None = None,
                         shipped: bool = True) -> Path:
    """Where ``--profile`` points. The lookup order:

    1. a path (it ends in ``.toml``, holds a path separator or names an existing file): as given;
    2. a name: ``<profiles_dir>/<name>.toml`` (``--profiles-dir``, ``$EXOFRAME_PROFILES_DIR``, the user
       config dir) when that file exists;
    3. else, with ``shipped``, the example of that name shipped in the package (``demo``, ``aimech-sim``);
    4. else ``<profiles_dir>/<name>.toml`` (which a loader then reports missing).

    ``shipped=False`` is for writers: a shipped example is never the file a calibration is saved into.
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or os.sep in str(name_or_path):
        return p
    own = profiles_dir(directory) / f"{name_or_path}.toml"
    example = SHIPPED_PROFILES_DIR / f"{name_or_path}.toml"
    if shipped and not own.is_file() and example.is_file():
        return example
    return own


def format_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem: ``source: field 'a.b': message (got: value)``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (not allowed here; check the spelling)"
        got = e.get("input")
        shown = "" if isinstance(got, dict) or e["type"] == "missing" else f" (got: {got!r})"
        lines.append(f"{source}: field '{loc}': {msg}{shown}")
    return "\n".join(lines)


def profile_from_dict(data: dict, source: str = "<profile>") -> Profile:
    """Validate a parsed profile table, raising :class:`ProfileError` with field-level messages."""
    try:
        return Profile.model_validate(data)
    except ValidationError as err:
        raise ProfileError(format_validation_error(source, err)) from None


#: the largest profile file read, bytes (1 MiB: a profile is a few kB; a larger file is not one)
MAX_PROFILE_BYTES = 1 << 20


def _file_kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def load_profile(name_or_path: str | os.PathLike, directory: str | os.PathLike | None = None) -> Profile:
    """Load and validate a profile by path or by name. Never writes to the file.

    Only a regular file (a symlink is followed to its target) of at most :data:`MAX_PROFILE_BYTES` is read."""
    path = resolve_profile_path(name_or_path, directory)
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is None:
        where = path.parent
        known = sorted(p.stem for p in where.glob("*.toml")) if where.is_dir() else []
        examples = ", ".join(p.stem for p in shipped_profiles()) or "(none)"
        raise ProfileError(f"{path}: no such profile file; profiles in {where}: {', '.join(known) or '(none)'}; "
                           f"shipped examples (by name, e.g. --profile demo): {examples}")
    if not stat.S_ISREG(st.st_mode):
        raise ProfileError(f"{path}: is {_file_kind(st.st_mode)}, not a profile file; give a regular TOML file")
    if st.st_size > MAX_PROFILE_BYTES:
        raise ProfileError(f"{path}: {st.st_size} bytes; a profile file is at most {MAX_PROFILE_BYTES} bytes (1 MiB)")
    with open(path, "rb") as f:
        raw = f.read(MAX_PROFILE_BYTES + 1)
    if len(raw) > MAX_PROFILE_BYTES:  # it grew while being read
        raise ProfileError(f"{path}: more than {MAX_PROFILE_BYTES} bytes; a profile file is at most 1 MiB")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ProfileError(f"{path}: not valid TOML: {err}") from None
    return profile_from_dict(data, str(path))


def profile_to_toml(profile: Profile) -> str:
    """Serialise a profile to TOML text (None fields dropped: TOML has no null).

    The ``safety`` and ``control`` tables keep only the values that differ from the documented defaults:
    what the file states is what this operator changed, and the rest follows the defaults when they change.
    Reading the text back gives an equal profile.
    """
    data = profile.model_dump(mode="json", exclude_none=True)
    for table in ("safety", "control", "device"):
        data[table] = getattr(profile, table).model_dump(mode="json", exclude_none=True, exclude_defaults=True)
    return tomli_w.dumps(data)


def _new_file_mode(path: Path) -> int:
    """The mode the written file gets: an existing file's own (it keeps what the user gave it), else what the
    umask leaves of 0666 (as ``open()`` would create it)."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically: temp file in the same directory, fsync, rename.

    A crash at any point leaves either the old file or the new one, never a torn mix. The file keeps the mode
    of the file it replaces (a new one follows the umask, as ``open()``). A symlink is written through: its
    target is replaced (in the target's directory) and the link stays a link, so a profile kept elsewhere and
    linked in (a dotfiles repository) is the file that changes.
    """
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = _new_file_mode(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename itself durable
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def save_profile(profile: Profile, path: str | os.PathLike) -> Path:
    """Validate then atomically write ``profile`` to ``path``; returns the path."""
    text = profile_to_toml(profile)
    # re-parse what we are about to write: a profile that cannot be read back is never written
    profile_from_dict(tomllib.loads(text), str(path))
    atomic_write_text(path, text)
    return Path(path)


def new_profile(name: str, upper_arm_mm: float = 330.0, forearm_mm: float = 255.0) -> Profile:
    """A profile with default limits, gains and plugins for a new operator."""
    return profile_from_dict({"name": name, "arm": {"upper_arm_mm": upper_arm_mm, "forearm_mm": forearm_mm}},
                             f"<new profile {name}>")


def update_profile(profile: Profile, **changes: Any) -> Profile:
    """A validated copy of ``profile`` with top-level sections replaced (frozen models are never mutated)."""
    data = profile.model_dump(mode="json")
    data.update(changes)
    return profile_from_dict(data, f"<profile {profile.name}>")


def resolve_control_config(profile: Profile | None, overrides: dict | None = None,
                           source: str = "feedback config: control") -> ControlConfig:
    """The profile's ``control`` table (defaults without a profile) with a strategy's own overrides applied.

    Raises :class:`ProfileError` naming ``source`` and the field when the merged table does not validate.
    """
    base = profile.control if profile is not None else ControlConfig()
    if not overrides:
        return base
    merged = base.model_dump()
    merged.update(overrides)
    try:
        return ControlConfig.model_validate(merged)
    except ValidationError as err:
        raise ProfileError(format_validation_error(source, err)) from None


def with_device_seed(profile, seed: int):
    """``profile`` with its simulated device's seed replaced (``--device-seed``); a negative seed is a
    ProfileError naming the flag."""
    if seed < 0:
        raise ProfileError(f"--device-seed {seed}: allowed a non-negative integer")
    return update_profile(profile, device={**profile.device.model_dump(mode="json"), "seed": int(seed)})
