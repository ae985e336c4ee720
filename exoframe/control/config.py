"""``ControlConfig``: the profile's ``[control]`` table, the parameters of eq. (10)-(15).

Validated once, at load, as ``Profile.control``; a strategy's own overrides are merged by
:func:`exoframe.profile.resolve_control_config`.

Matrices (K_f, C_f, M_a, C_a, K_a) may be written in TOML as a scalar (times the identity), a list of three
(a diagonal) or a 3x3 list of rows; they are stored as 3x3 rows. M_a, C_a, K_a must be symmetric positive
definite (that is what makes eq. (12) stable); K_f and C_f symmetric positive semi-definite (zero switches a
term of eq. (10) off). The master gains K_p, K_d of eq. (16) live in the profile's ``[gains]`` section.

The defaults are the parameter set of the 1-DoF ablation (``exoframe experiment ablation``).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Matrix3 = list[list[float]]


def _as_matrix3(v: Any, name: str) -> Matrix3:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: {v!r} is not numeric; give a number, a list of 3 or a 3x3 list of rows")
    if a.ndim == 0:
        a = np.eye(3) * float(a)
    elif a.shape == (3,):
        a = np.diag(a)
    elif a.shape != (3, 3):
        raise ValueError(f"{name}: shape {a.shape} not allowed; give a number, a list of 3 (diagonal) or "
                         "a 3x3 list of rows")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: entries must be finite")
    if not np.allclose(a, a.T, rtol=1e-9, atol=1e-12):
        raise ValueError(f"{name}: must be symmetric, got {a.tolist()}")
    return a.tolist()


def _min_eig(m: Matrix3) -> float:
    return float(np.linalg.eigvalsh(np.asarray(m)).min())


class ControlConfig(BaseModel):
    """Parameters of the force-feedback control law (eq. 10-15); frozen, unknown fields rejected."""

    # NaN and +-inf are refused in every float field (a NaN compares False: it would pass every bound)
    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True, allow_inf_nan=False)

    k_f_n_per_m: Matrix3 = Field(default=[[50.0, 0, 0], [0, 50.0, 0], [0, 0, 50.0]],
                                 description="K_f of eq. (10), desired-force stiffness, N/m (3x3, PSD)")
    c_f_n_s_per_m: Matrix3 = Field(default=[[2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0]],
                                   description="C_f of eq. (10), desired-force damping, N s/m (3x3, PSD)")
    m_a_kg: Matrix3 = Field(default=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]],
                            description="M_a of eq. (12), virtual mass, kg (3x3, positive definite)")
    c_a_n_s_per_m: Matrix3 = Field(default=[[60.0, 0, 0], [0, 60.0, 0], [0, 0, 60.0]],
                                   description="C_a of eq. (12), virtual damping, N s/m (3x3, positive definite)")
    k_a_n_per_m: Matrix3 = Field(default=[[500.0, 0, 0], [0, 500.0, 0], [0, 0, 500.0]],
                                 description="K_a of eq. (12), virtual stiffness, N/m (3x3, positive definite)")
    delta_p_max_m: float = Field(default=0.03, gt=0.0, le=0.5,
                                 description="bound on |dp_ff| of eq. (12), m")
    discretisation: Literal["zoh", "backward-euler"] = Field(
        default="zoh", description="how eq. (12) is discretised at the tick: exact zero-order hold or implicit Euler")
    f_safe_n: float = Field(default=2.0, gt=0.0, description="F_safe of eq. (14), threshold on |F_ref|, N")
    alpha_low: float = Field(default=0.85, ge=0.0, le=1.0,
                             description="alpha of eq. (14) below F_safe (tracking priority), dimensionless")
    alpha_high: float = Field(default=0.25, ge=0.0, le=1.0,
                              description="alpha of eq. (14) at or above F_safe (compliance priority)")
    hysteresis_n: float = Field(default=0.0, ge=0.0,
                                description="hysteresis band below F_safe for leaving the high-force state, N "
                                            "(0 = exactly eq. 14)")
    pinv_sigma_eps: float = Field(default=0.04, gt=0.0,
                                  description="singular value below which J_p,h^+ of eq. (13) is damped, m/rad")
    pinv_lambda_max: float = Field(default=0.04, gt=0.0,
                                   description="damping of J_p,h^+ at a singularity, m/rad")
    desired_force_origin: Literal["engage", "input"] = Field(
        default="engage", description="p_0 of eq. (10): 'engage' latches the master end-effector position at "
                                      "engage (the paper's initial pose); 'input' uses FeedbackInput.p_0_m")

    @field_validator("k_f_n_per_m", "c_f_n_s_per_m", "m_a_kg", "c_a_n_s_per_m", "k_a_n_per_m", mode="before")
    @classmethod
    def _matrix(cls, v: Any, info) -> Matrix3:
        return _as_matrix3(v, info.field_name)

    @field_validator("k_f_n_per_m", "c_f_n_s_per_m")
    @classmethod
    def _psd(cls, v: Matrix3, info) -> Matrix3:
        if _min_eig(v) < -1e-12:
            raise ValueError(f"{info.field_name} must be positive semi-definite; smallest eigenvalue is "
                             f"{_min_eig(v):g}")
        return v

    @field_validator("m_a_kg", "c_a_n_s_per_m", "k_a_n_per_m")
    @classmethod
    def _pd(cls, v: Matrix3, info) -> Matrix3:
        if not _min_eig(v) > 0:
            raise ValueError(f"{info.field_name} must be positive definite (eq. 12 is then stable); smallest "
                             f"eigenvalue is {_min_eig(v):g}, must be > 0")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "ControlConfig":
        if self.alpha_high > self.alpha_low:
            raise ValueError(f"alpha_high ({self.alpha_high}) must be <= alpha_low ({self.alpha_low}): above "
                             "F_safe the reference is to become more compliant, not less")
        if self.hysteresis_n >= self.f_safe_n:
            raise ValueError(f"hysteresis_n ({self.hysteresis_n} N) must be < f_safe_n ({self.f_safe_n} N)")
        return self

    def array(self, name: str) -> np.ndarray:
        """A matrix field as a (3, 3) numpy array."""
        return np.asarray(getattr(self, name), dtype=float)
