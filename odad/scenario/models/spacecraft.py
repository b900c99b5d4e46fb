"""The initial error of the estimate and the spacecraft body (inertia, initial attitude)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, Field, model_validator
from pydantic_core import PydanticCustomError

from .._shape import tagged_union
from ..problems import fail
from .common import Block, Float, Vec3

# --------------------------------------------------------------------------- spacecraft


class _AttitudeCommon(Block):
    kind: str
    dispersion_deg: Float = Field(0.0, ge=0, description="Per-trial random rotation, 1-sigma per axis.")
    rate_dispersion_deg_s: Float = Field(0.0, ge=0, description="Per-trial rate spread, 1-sigma per axis.")


class AttitudeInertial(_AttitudeCommon):
    """Inertially fixed (body = ECI rotated by ``quaternion``, scalar last), at rest."""

    kind: Literal["inertial"] = "inertial"
    quaternion: tuple[Float, Float, Float, Float] = (0.0, 0.0, 0.0, 1.0)


class AttitudeNadir(_AttitudeCommon):
    """Body z toward nadir, x along the velocity, rotating once per orbit about −y."""

    kind: Literal["nadir"] = "nadir"


class AttitudeTumble(_AttitudeCommon):
    """Starts aligned with ECI, spinning at ``rate_deg_s`` (body frame)."""

    kind: Literal["tumble"] = "tumble"
    rate_deg_s: Vec3 = (1.0, -0.5, 0.8)


InitialAttitude = tagged_union("kind", AttitudeInertial, AttitudeNadir, AttitudeTumble)


def _inertia(value: Any) -> Any:
    if (
        isinstance(value, list | tuple)
        and len(value) == 3
        and all(not isinstance(v, list | tuple) for v in value)
    ):
        return value
    raise PydanticCustomError("odad_inertia", "must be the 3 principal moments [Jx, Jy, Jz]")


class AerodynamicShape(Block):
    """The spacecraft as a box of flat plates for the truth's aerodynamic torque (Hughes'
    free-molecular flat plates, :func:`odad.dynamics.torques.aerodynamic_force_torque`): the
    torque comes from the centre of mass's offset from the geometric centre.  The density is the
    truth's drag model's (``truth.drag``; the exponential atmosphere when there is no drag)."""

    size_m: Vec3 = Field(
        (0.1, 0.1, 0.3), description="Edge lengths of the box along the body axes, m (3U: 0.1 x 0.1 x 0.3).")
    com_offset_m: Vec3 = Field(
        (0.0, 0.0, 0.02), description="Centre of mass from the geometric centre, body axes, m (the "
        "torque's lever; ~1-3 cm for a CubeSat).")
    cd: Float = Field(2.2, gt=0, description="Drag coefficient of each plate.")

    @model_validator(mode="after")
    def _box(self) -> AerodynamicShape:
        if min(self.size_m) <= 0:
            raise fail((("size_m",), "edge lengths must be > 0", self.size_m))
        return self


class Spacecraft(Block):
    """Rigid body of the attitude truth; gravity-gradient torque couples it to the orbit."""

    inertia_kg_m2: Annotated[tuple[Float, Float, Float], BeforeValidator(_inertia)] = Field(
        (0.055, 0.060, 0.020), description="Principal moments of inertia (body axes), kg m^2."
    )
    initial_attitude: InitialAttitude = AttitudeNadir()
    constant_torque_N_m: Vec3 = (0.0, 0.0, 0.0)
    residual_dipole_A_m2: Vec3 = Field(
        (0.0, 0.0, 0.0), description="Residual magnetic dipole of the spacecraft, body axes, A m^2 "
        "(truth only: torque m x B; ~0.01-0.1 A m^2 for a CubeSat).")
    aerodynamics: AerodynamicShape | None = Field(
        None, description="Aerodynamic torque in the truth (a box of flat plates in free-molecular "
        "flow); null = none.")

    @model_validator(mode="after")
    def _physical(self) -> Spacecraft:
        jx, jy, jz = self.inertia_kg_m2
        if min(jx, jy, jz) <= 0 or jx + jy < jz or jy + jz < jx or jz + jx < jy:
            raise fail(
                (
                    ("inertia_kg_m2",),
                    "moments must be positive and satisfy the triangle inequality",
                    self.inertia_kg_m2,
                )
            )
        return self
