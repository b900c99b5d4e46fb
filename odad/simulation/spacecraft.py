"""A spacecraft's orbit and attitude with a magnetometer, a gyro and optional Sun sensor and
star tracker.

Truth: the orbit (the scenario's truth environment, RK4 once per *orbit step* — the
magnetometer period, at most 10 s — see :func:`orbit_step_count`) and the rigid-body attitude
(Euler's equations in principal axes with the gravity-gradient torque of the current orbit
position — the orbit → attitude coupling — RK4 at ``step_s``, the torque evaluated at the start
of each step and held over it: over 0.1 s its direction moves by |ω|Δt, ≈ 0.1° for a 1°/s
tumble).  The magnetometer measures A(q) B_I(r) + bias + noise at orbit steps; the gyro
measures the body rate with Farrenkopf's noise model (the reading is held between samples);
the Sun sensor the body-frame Sun vector (none in eclipse); the star tracker the attitude.

Order within a step k (the same for every estimator): attitude, gyro, Sun sensor (eclipse from
the orbit at the last orbit step), star tracker; then, at orbit steps, the orbit and the
magnetometer.  Errors can be evaluated at orbit steps only (``evaluate_every``), where the
whole truth is current.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odad.dynamics.attitude import gravity_gradient_torque
from odad.dynamics.principal_body import PrincipalAxisRigidBody
from odad.dynamics.quaternion import dcm_to_quat, quat_from_rotvec, quat_multiply, quat_rotate
from odad.dynamics.sun import in_eclipse_cylindrical, sun_direction_eci
from odad.dynamics.torques import magnetic_dipole_torque
from odad.sensors import SampleClock
from odad.sensors.calibration import GyroErrorModel
from odad.sensors.faults import FaultSchedule, FaultSpec
from odad.sensors.gyro import Gyro
from odad.sensors.star_tracker import StarTracker
from odad.sensors.sun_sensor import SunSensor

from .base import Measurements, Sample
from .orbit import MagnetometerSpec, OrbitSpec, OrbitWorld, apply_maneuvers, orbit_columns

DEG = np.pi / 180.0
DEG_H = DEG / 3600.0


@dataclass(frozen=True)
class RigidBodySpec:
    """Principal moments of inertia [kg m²], the initial attitude (``"inertial"`` with
    ``q0``/``rate0``, ``"nadir"``, ``"tumble"``), its per-trial dispersion (1σ per axis, rad and
    rad/s), a constant body torque [N m] and a residual magnetic dipole [A m²] in body axes
    (torque m × B_B, :func:`odad.dynamics.torques.magnetic_dipole_torque`)."""

    inertia: tuple[float, float, float]
    attitude_kind: str = "nadir"
    q0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    rate0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_dispersion: float = 0.0
    rate_dispersion: float = 0.0
    constant_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    residual_dipole_A_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: the aerodynamic torque's box: (edge lengths [m], centre-of-mass offset [m], cd), or None
    aerodynamics: tuple[tuple[float, float, float], tuple[float, float, float], float] | None = None


@dataclass(frozen=True)
class GyroSpec:
    """Farrenkopf gyro: angle random walk [rad/√s], rate (bias) random walk [rad/s/√s], the
    true initial bias 1σ per axis [rad/s] and the sample rate [Hz]."""

    arw: float = 0.15 * DEG / 60.0
    rrw: float = 1.0 * DEG_H / 60.0
    bias_sigma: float = 5.0 * DEG_H
    rate_hz: float = 10.0
    scale_factor: tuple[float, float, float] | None = None  # [-] per axis; None: ideal axes
    misalignment_rad: tuple[float, ...] = (0.0,) * 6  # M's six off-diagonals [rad]

    def sensor(self) -> Gyro:
        """The Farrenkopf gyro (noise and bias: what a filter models)."""
        return Gyro(self.arw, self.rrw, self.bias_sigma, self.rate_hz)

    def truth_sensor(self) -> Gyro | GyroErrorModel:
        """The simulated gyro: :meth:`sensor` behind the scale factor and misalignment, if any."""
        if self.scale_factor is None:
            return self.sensor()
        return GyroErrorModel(self.sensor(), scale_factor=self.scale_factor,
                              misalignment_rad=self.misalignment_rad)


@dataclass(frozen=True)
class SunSensorSpec:
    """Sun sensor: 1σ per axis ⊥ the Sun vector [rad], rate [Hz], half-cone FOV [rad] or None."""

    noise_rad: float
    rate_hz: float = 1.0
    fov_half_angle_rad: float | None = None


@dataclass(frozen=True)
class StarTrackerSpec:
    """Star tracker: 1σ per body axis [rad], rate [Hz], faults on its small-angle error (rad)."""

    noise_rad: float
    rate_hz: float = 1.0
    faults: tuple[FaultSpec, ...] = ()


@dataclass
class SpacecraftTruth:
    """``x`` (B, 6) ECI [m, m/s] (current at orbit steps), ``q`` (B, 4) q_BI, ``w`` (B, 3) body
    rate [rad/s], ``bias`` (B, 3) the gyro's true bias [rad/s], ``mag_bias`` (B, 3) the
    magnetometer's effective bias [T] in body axes at its last sample
    (:attr:`odad.simulation.orbit.OrbitWorld.mag_bias_now`)."""

    x: np.ndarray
    q: np.ndarray
    w: np.ndarray
    bias: np.ndarray
    mag_bias: np.ndarray | None = None

    def columns(self) -> dict[str, np.ndarray]:
        """Named (B,) columns: ECI orbit [km, m/s], q_BI, body rate [°/s], gyro bias [°/h]."""
        return {**orbit_columns(self.x), **{f"q{i + 1}": self.q[:, i] for i in range(4)},
                **{f"rate_deg_s_{a}": self.w[:, i] / DEG for i, a in enumerate("xyz")},
                **{f"bias_deg_h_{a}": self.bias[:, i] / DEG_H for i, a in enumerate("xyz")}}


def nadir_quaternion(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_BI with z_B to nadir, y_B against the orbit normal, x_B ≈ along the velocity; and the
    body rate (0, −n, 0) of a nadir-pointing body (n = |r × v| / |r|²)."""
    r, v = x[..., :3], x[..., 3:]
    z = -r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    y = -h / np.linalg.norm(h, axis=-1, keepdims=True)
    xb = np.cross(y, z)
    A = np.stack([xb, y, z], axis=-2)
    n = np.linalg.norm(h, axis=-1) / np.sum(r * r, axis=-1)
    w = np.zeros(x.shape[:-1] + (3,))
    w[..., 1] = -n
    return dcm_to_quat(A), w


def orbit_step_count(step_s: float, mag_rate_hz: float) -> int:
    """Simulation steps per orbit step: the magnetometer period, at most 10 s; the magnetometer
    period must be a multiple of it."""
    mag_every = max(1, int(round(1.0 / (mag_rate_hz * step_s))))
    orbit_every = min(mag_every, max(1, int(round(10.0 / step_s))))
    if mag_every % orbit_every:
        raise ValueError("the magnetometer period must be a multiple of the orbit step")
    return orbit_every


def _aerodynamic_torque(shape, orbit_world):
    """The truth's aerodynamic torque (:class:`~odad.dynamics.torques.AerodynamicTorque`) of
    the box ``shape`` = (edge lengths, centre-of-mass offset, cd), with the density of the truth's
    drag model: NRLMSIS when the truth has it, else the exponential atmosphere."""
    from odad.dynamics.gravity import ExponentialDrag
    from odad.dynamics.torques import AerodynamicTorque, FlatPlates

    size, offset, cd = shape
    drag = getattr(orbit_world.dynamics, "drag", None)
    if drag is not None and not isinstance(drag, ExponentialDrag):  # NRLMSIS: density(r, t)
        density = drag.density
    else:
        atmosphere = drag if drag is not None else ExponentialDrag(cd, 1.0, 1.0)

        def density(r, t):
            return atmosphere.density(atmosphere.altitude(r))
    return AerodynamicTorque(FlatPlates.box(size, offset), density, cd)


class SpacecraftWorld:
    """Orbit, attitude and the attitude sensors of one spacecraft (module docstring)."""

    def __init__(self, orbit: OrbitSpec, magnetometer: MagnetometerSpec, body: RigidBodySpec,
                 step_s: float, gyro: GyroSpec | None = None, sun: SunSensorSpec | None = None,
                 star: StarTrackerSpec | None = None):
        self.orbit_world = OrbitWorld(orbit, magnetometer, step_s)
        self.body_spec, self.step_s = body, float(step_s)
        self.epoch = orbit.epoch
        self.evaluate_every = orbit_step_count(step_s, magnetometer.rate_hz)
        self.dt_orbit = self.evaluate_every * self.step_s
        self.body = PrincipalAxisRigidBody(body.inertia)
        self.inertia = np.diag(body.inertia)
        self.constant_torque = np.asarray(body.constant_torque, dtype=float)
        self.dipole = np.asarray(body.residual_dipole_A_m2, dtype=float)
        self.has_dipole = bool(np.any(self.dipole != 0.0))
        self.aero = (None if body.aerodynamics is None
                     else _aerodynamic_torque(body.aerodynamics, self.orbit_world))
        # a gyroless spacecraft still carries the default bias draw (nothing reads it)
        self.gyro_spec = gyro if gyro is not None else GyroSpec()
        self.gyro = gyro.truth_sensor() if gyro is not None else None
        self.gyro_clock = SampleClock(gyro.rate_hz, step_s) if gyro is not None else None
        self.mag_clock = self.orbit_world.clock
        self.sun_spec, self.star_spec = sun, star
        self.sun = None if sun is None else SunSensor(sun.noise_rad, sun.rate_hz, sun.fov_half_angle_rad)
        self.sun_clock = None if sun is None else SampleClock(sun.rate_hz, step_s)
        self.star = None if star is None else StarTracker(star.noise_rad, star.rate_hz)
        self.star_clock = None if star is None else SampleClock(star.rate_hz, step_s)

    @property
    def truth(self) -> SpacecraftTruth:
        return self._truth

    def start(self, streams) -> Measurements:
        b = self.body_spec
        self.orbit_world.start(streams)
        x = self.orbit_world.truth.x
        B = len(x)
        if b.attitude_kind == "nadir":
            q, w = nadir_quaternion(x)
        else:
            q = np.broadcast_to(np.asarray(b.q0, dtype=float), (B, 4)).copy()
            w = np.broadcast_to(np.asarray(b.rate0, dtype=float), (B, 3)).copy()
        tilt = quat_from_rotvec(streams.normal("attitude.dispersion", (3,)) * b.attitude_dispersion)
        q = quat_multiply(tilt, q)
        w = w + streams.normal("attitude.rate_dispersion", (3,)) * b.rate_dispersion
        bias = streams.normal("sensors.gyro.bias", (3,)) * self.gyro_spec.bias_sigma
        self._truth = SpacecraftTruth(x, q, w, bias, self.orbit_world.mag_bias_now)
        if self.has_dipole:  # the true field (ECI) at the last orbit step, for the dipole torque
            self._B_I = self.orbit_world.field_eci(x[:, :3], 0.0)
        if self.aero is not None:  # density and relative wind at the last orbit step, for the aero torque
            self._wind = self.aero.wind(x[:, :3], x[:, 3:6], 0.0)
        self._gyro_v = streams.normal_stream("sensors.gyro.arw", 3)
        self._gyro_u = streams.normal_stream("sensors.gyro.rrw", 3)
        self._sun_noise = streams.normal_stream("sensors.sun_sensor", 3)
        self._star_noise = streams.normal_stream("sensors.star_tracker", 3)
        st = self.star_spec
        self._star_faults = FaultSchedule(st.faults if st else (), st.noise_rad if st else 0.0, 3, streams)
        sensed = self.gyro.sensed_rate(w) if isinstance(self.gyro, GyroErrorModel) else w
        self._omega = sensed + bias  # the first reading: no noise yet (before step 1)
        return {"gyro": Sample(self._omega)}

    def step(self, k: int, t: float) -> Measurements:
        tr, dt = self._truth, self.step_s
        x, q, w, bias = tr.x, tr.q, tr.w, tr.bias
        w_prev = w
        tau = gravity_gradient_torque(x[:, :3], q, self.inertia) + self.constant_torque
        if self.has_dipole:  # m × A(q) B_I, the field held from the last orbit step (≤ 10 s)
            tau = tau + magnetic_dipole_torque(self.dipole, quat_rotate(q, self._B_I))
        if self.aero is not None:  # in the wind of the last orbit step (≤ 10 s)
            tau = tau + self.aero.torque_in_wind(q, *self._wind)
        q, w = self.body.step(q, w, dt, tau)
        if self.gyro_clock is not None and self.gyro_clock.due(k):  # Farrenkopf, mean true rate
            self._omega, bias = self.gyro.measure(0.5 * (w_prev + w), bias, self._gyro_v.next(),
                                                  self._gyro_u.next())
        data: Measurements = {"gyro": Sample(self._omega)}
        if self.sun is not None and self.sun_clock.due(k):
            s_I = sun_direction_eci(self.epoch, t)
            b, seen = self.sun.measure(q, s_I, in_eclipse_cylindrical(x[:, :3], s_I), self._sun_noise.next())
            data["sun_sensor"] = Sample(b, seen, s_I)
        if self.star is not None and self.star_clock.due(k):
            n = self._star_noise.next()
            seen = None
            if self._star_faults:  # the faults act on the small-angle error δq(v) ⊗ q_true
                v, seen = self._star_faults.apply(t, np.zeros((len(q), 3)), np.zeros(3), n)
                q_meas = quat_multiply(quat_from_rotvec(v), q)
            else:
                q_meas = self.star.measure(q, n)
            data["star_tracker"] = Sample(q_meas, seen)
        if k % self.evaluate_every == 0:
            x = self.orbit_world.dynamics.step(x, self.dt_orbit, t - self.dt_orbit)
            if self.orbit_world.orbit.maneuvers:
                x = apply_maneuvers(self.orbit_world.orbit, x, t - self.dt_orbit, t)
            B_I = None
            if self.has_dipole:
                B_I = self._B_I = self.orbit_world.field_eci(x[:, :3], t)
            if self.aero is not None:
                self._wind = self.aero.wind(x[:, :3], x[:, 3:6], t)
            if self.mag_clock.due(k):  # magnetometer samples fall on orbit steps
                if B_I is None:
                    B_I = self.orbit_world.field_eci(x[:, :3], t)
                data["magnetometer"] = self.orbit_world.sample_magnetometer(quat_rotate(q, B_I), t)
        self._truth = SpacecraftTruth(x, q, w, bias, self.orbit_world.mag_bias_now)
        return data
