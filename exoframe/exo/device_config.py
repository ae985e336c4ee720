"""The profile's ``[device]`` table: which exoskeleton this operator wears and the calibration it has.

The device, not the operator, owns its calibration: the table names the device (or, for a simulated one, the
seed of its as-built perturbation, :mod:`exoframe.exo.as_built`) and the device calibration file written by
``exoframe calibrate dynamics`` (:mod:`exoframe.identification.calfile`). Without a calibration the
controller uses the nominal model.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class FrictionFeedForward(BaseModel):
    """The optional friction feed-forward of the master law (docs/control.md, next to eq. 16)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    enabled: bool = Field(False, description="add the calibration's Coulomb + viscous friction to the master torque")
    deadband_rad_s: float = Field(0.05, gt=0.0, le=1.0,
                                  description="below this joint speed the term is zero (it never starts a joint "
                                              "moving), rad/s; it ramps in linearly over the next deadband")
    fraction: float = Field(0.8, ge=0.0, le=1.0,
                            description="share of the identified friction compensated (< 1: never more than "
                                        "the device loses)")
    max_nm: float = Field(1.0, gt=0.0, le=5.0, description="bound on the term at any joint, N m")


class DeviceConfig(BaseModel):
    """Which exoskeleton, its simulated as-built seed and its dynamics calibration."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    id: str | None = Field(None, min_length=1, max_length=128,
                           description="the physical device's name (serial number); a simulated device's id is "
                                       "aimech-sim/seed-<seed>")
    seed: int | None = Field(None, ge=0, description="simulated devices: seed of the as-built perturbation "
                                                     "(none: the simulator integrates the nominal model)")
    calibration: str | None = Field(None, min_length=1,
                                    description="device calibration file (exoframe calibrate dynamics writes its "
                                                "absolute path here); a relative path is from the working directory")
    friction_ff: FrictionFeedForward = Field(default_factory=FrictionFeedForward)

    def device_id(self) -> str:
        """The id a calibration file must carry: ``id`` if given, else the simulated device's, else 'nominal'."""
        if self.id:
            return self.id
        if self.seed is not None:
            return f"aimech-sim/seed-{self.seed}"
        return "nominal"

    def as_built(self):
        """The simulated device (:class:`~exoframe.exo.as_built.AsBuiltDevice`) of ``seed``, or None."""
        if self.seed is None:
            return None
        from exoframe.exo.as_built import AsBuiltDevice

        return AsBuiltDevice.from_seed(self.seed)
