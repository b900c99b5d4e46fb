"""Two satellites (``formation``) and the deputy's camera seeing beacons on the chief (``vision``)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from .._shape import keyed_union
from ..problems import NO_VALUE, fail
from .common import Block, Float, Int, Vec3
from .sensors import Sensors
from .spacecraft import _inertia

# --------------------------------------------------------------------------- formation


class FormationAttitude(Block):
    """Initial attitude of a formation member: held facing the other satellite in the chief's
    LVLH frame (body +z toward it, body x as close to radial as that allows), rotating with
    the LVLH frame; then free rigid-body motion under gravity gradient."""

    dispersion_deg: Float = Field(0.0, ge=0, description="Per-trial random rotation, 1-sigma per axis.")
    rate_dispersion_deg_s: Float = Field(0.0, ge=0, description="Per-trial rate spread, 1-sigma per axis.")
    control: Literal["free", "facing"] = Field(
        "free", description="free: rigid-body motion under gravity gradient (over an orbit the camera loses "
        "the beacons); facing: an ideal attitude controller keeps the satellite facing the other, offset "
        "by its per-trial dispersion rotation (rate_dispersion_deg_s unused), at whatever body rate that "
        "takes (its gyro measures it).")


class _FormationMember(Block):
    inertia_kg_m2: Annotated[tuple[Float, Float, Float], BeforeValidator(_inertia)] = Field(
        (0.2, 0.22, 0.18), description="Principal moments of inertia (body axes), kg m^2."
    )
    attitude: FormationAttitude = FormationAttitude()
    sensors: Sensors | None = Field(
        None, description="This satellite's own attitude sensors (magnetometer, gyro, optional Sun sensor / "
        "star tracker), used by the formation absolute-state filters (formation-*); faults on them name "
        "the satellite, e.g. sensor: deputy.magnetometer.")

    @model_validator(mode="after")
    def _physical(self):
        jx, jy, jz = self.inertia_kg_m2
        if min(jx, jy, jz) <= 0 or jx + jy < jz or jy + jz < jx or jz + jx < jy:
            raise fail(
                (("inertia_kg_m2",), "moments must be positive and satisfy the triangle inequality",
                 self.inertia_kg_m2)
            )
        return self


class FormationChief(_FormationMember):
    """The chief: its orbit is the scenario's top-level ``orbit``; the beacons are on it."""


class HillState(Block):
    """Deputy centre of mass relative to the chief's, chief LVLH (Hill) axes: x radial,
    y along-track, z orbit normal."""

    position_m: Vec3
    velocity_m_s: Vec3 = (0.0, 0.0, 0.0)


class FormationDeputy(_FormationMember):
    """The deputy (it carries the camera); its initial state is ``formation.range_m`` or an
    explicit ``hill`` state."""

    hill: HillState | None = None


class RelativePositionSensor(Block):
    """A relative-position sensor (the relative-only filter's measurement, issue 11): the
    deputy's position minus the chief's in ECI axes (attitude taken as known), white noise of
    ``noise_m`` per axis."""

    noise_m: Float = Field(gt=0, description="1-sigma per axis, m (the camera's at 20 m: ~0.01).")
    rate_hz: Float = Field(gt=0, description="Sample rate, at most the simulation rate 1/step_s.")


class Formation(Block):
    """Two satellites: the chief (top-level ``orbit``, beacons) and the deputy (camera).

    Give ``range_m`` (with ``separation``: the deputy trails the chief along-track by this
    distance, at rest in the Hill frame -- the shorthand a sweep varies -- or the radial 2:1
    ellipse / cross-track oscillation of this amplitude) or ``deputy.hill``."""

    range_m: Float | None = Field(None, gt=0, description="Nominal separation, deputy behind the chief.")
    separation: Literal["along-track", "radial", "cross-track"] = Field(
        "along-track", description="Geometry of range_m: along-track (leader-follower, at rest in the Hill "
        "frame), radial (the drift-free 2:1 relative ellipse of radial amplitude range_m, radial at the "
        "epoch) or cross-track (at rest range_m out of plane: z = range_m cos(nt), passing through zero "
        "separation twice per orbit).")
    relative_position: RelativePositionSensor | None = Field(
        None, description="Relative-position sensor (ECI axes) of formation-relative-only.")
    chief: FormationChief = FormationChief()
    deputy: FormationDeputy = FormationDeputy()

    @model_validator(mode="after")
    def _one_state(self):
        hill = self.deputy.hill
        if (self.range_m is None) == (hill is None):
            got = "both" if hill is not None else "neither"
            raise fail(((), f"give exactly one of 'range_m' or 'deputy.hill' (got {got})", NO_VALUE))
        if hill is not None and "separation" in self.model_fields_set:
            raise fail((("separation",), "applies to range_m only; deputy.hill gives the state itself",
                        self.separation))
        if hill is not None and sum(c * c for c in hill.position_m) <= 0.0:
            raise fail((("deputy", "hill", "position_m"), "must not be zero (the satellites would coincide)",
                        hill.position_m))
        return self

    def hill_state(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(position [m], velocity [m/s]) of the deputy relative to the chief, Hill axes, of
        ``deputy.hill`` or the along-track ``range_m`` (the other ``separation`` geometries need
        the chief's mean motion: :func:`odad.dynamics.relative_geometry.hill_initial_state`)."""
        if self.deputy.hill is None and self.separation != "along-track":
            raise ValueError("the radial and cross-track separations need the mean motion: "
                             "odad.dynamics.relative_geometry.hill_initial_state")
        if self.deputy.hill is not None:
            return tuple(self.deputy.hill.position_m), tuple(self.deputy.hill.velocity_m_s)
        return (0.0, -float(self.range_m), 0.0), (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- vision


class BeaconLayout(Block):
    """A generated layout on the chief (chief body axes, metres from its centre of mass)."""

    count: Int = Field(ge=1, description="Number of beacons.")
    layout: Literal["ring", "cross", "tetrahedron", "random"] = "ring"
    size_m: Float = Field(1.0, gt=0, description="Ring radius / arm length / circumradius / cube side.")
    # tetrahedron: 3-D from 4 beacons (apex toward +z, the deputy); fewer are its first vertices
    seed: Int = Field(0, ge=0, description="Seed of the 'random' layout.")


class BeaconList(Block):
    """Explicit beacon positions, chief body axes [m]."""

    positions_m: list[Vec3] = Field(min_length=1)


Beacons = keyed_union({"count": BeaconLayout, "positions_m": BeaconList})


class Camera(Block):
    """The deputy's camera.  Noise: exactly one of ``noise_urad``, ``noise_arcsec`` or
    ``noise_fov_fraction`` (1-sigma per axis as a fraction of the full field of view)."""

    offset_m: Vec3 = Field(
        (0.0, 0.0, 0.0), description="Optical centre relative to the deputy CoM, deputy axes."
    )
    boresight: Vec3 = Field((0.0, 0.0, 1.0), description="Boresight, deputy axes.")
    fov_deg: Float = Field(90.0, gt=0, le=360, description="Full cone angle of the field of view.")
    noise_urad: Float | None = Field(None, gt=0)
    noise_arcsec: Float | None = Field(None, gt=0)
    noise_fov_fraction: Float | None = Field(None, gt=0, lt=1)
    rate_hz: Float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _checks(self):
        names = ("noise_urad", "noise_arcsec", "noise_fov_fraction")
        given = [n for n in names if getattr(self, n) is not None]
        if len(given) != 1:
            raise fail(((), "give exactly one of 'noise_urad', 'noise_arcsec' or 'noise_fov_fraction' "
                            f"(got {', '.join(map(repr, given)) or 'none'})", NO_VALUE))
        if sum(c * c for c in self.boresight) <= 0.0:
            raise fail((("boresight",), "must not be the zero vector", self.boresight))
        return self

    def noise_rad(self) -> float:
        if self.noise_urad is not None:
            return self.noise_urad * 1e-6
        if self.noise_arcsec is not None:
            return math.radians(self.noise_arcsec / 3600.0)
        return self.noise_fov_fraction * math.radians(self.fov_deg)


class Vision(Block):
    """Beacons on the chief's +z face (hidden from behind it) and the deputy's camera."""

    beacons: Beacons
    camera: Camera
