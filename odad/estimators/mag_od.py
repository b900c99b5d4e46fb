"""M1 — magnetometer-only orbit determination (attitude-independent, from |B|).

Filter: state x = [r (m), v (m/s)] ECI, its own gravity and field model
(:class:`~odad.dynamics.environment.Environment`), EKF or UKF, measurement |z| of the
magnetometer reading against |B_model(r̂)| (:class:`odad.sensors.FieldMagnitudeModel`);
optionally the innovation-based robust update (:mod:`odad.filters.adaptive`).  It consumes an
:class:`odad.simulation.OrbitWorld`'s magnetometer samples.

References: Psiaki, Huang & Fox (1993), "Ground tests of magnetometer-based autonomous
navigation (MAGNAV) for low-Earth-orbiting spacecraft", JGCD 16(1); Shorshi &
Bar-Itzhack (1995), "Satellite autonomous navigation based on magnetic field
measurements", JGCD 18(4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odad.dynamics.elements import rtn_matrix
from odad.dynamics.environment import Environment
from odad.dynamics.geomag import decimal_year
from odad.dynamics.timeframes import EarthRotation
from odad.filters import ExtendedKalmanFilter, GaussianState, SchmidtKalmanFilter, UnscentedKalmanFilter
from odad.filters.adaptive import adaptive_from_config
from odad.filters.sigma_points import UnscentedParams
from odad.sensors import FieldMagnitudeModel
from odad.simulation.orbit import orbit_columns

from .base import ErrorGroup
from .orbit_models import OrbitProcessModel

ORBIT_GROUPS = (
    ErrorGroup("pos", "km", ("r", "t", "n"), 1e-3, 0, "RTN"),
    ErrorGroup("vel", "m_s", ("r", "t", "n"), 1.0, 3, "RTN"),
)


@dataclass(frozen=True)
class OrbitSigmas:
    """1σ per axis of an orbit state: position [m], velocity [m/s]."""

    position_m: float
    velocity_m_s: float

    def vector(self) -> np.ndarray:
        return np.array([self.position_m] * 3 + [self.velocity_m_s] * 3)


@dataclass(frozen=True)
class OrbitFilterConfig:
    """The |B| orbit filter, SI units.

    ``kind`` ``"ekf" | "ukf"``; ``epoch`` (UTC datetime) of the filter's field model and Earth
    rotation; ``environment`` the filter's own model; ``mag_noise_T`` the 1σ of |B| it
    assumes; ``accel_noise_m_s2_per_rthz`` √PSD of its white-acceleration process noise;
    ``initial_error`` the 1σ of the per-trial initial error (drawn from the trial's
    ``"initial_error"`` stream), ``initial_sigma`` its initial covariance; ``unscented`` the
    UKF's sigma-point parameters; ``adaptive`` the robust update ``{method, alpha, window}``
    or None (nominal filter); ``mag_bias_sigma_T`` the prior 1σ [T] of three magnetometer-bias
    states (None: no bias states), ``mag_bias_random_walk_T_per_rts`` their random walk [T/√s]
    and ``mag_bias_tau_s`` a Gauss–Markov time constant [s] (None: a random walk);
    ``consider`` error-state indices the EKF carries as consider
    states (a :class:`~odad.filters.SchmidtKalmanFilter`; ``ekf`` only).
    """

    kind: str
    epoch: object
    step_s: float
    environment: Environment
    mag_noise_T: float
    accel_noise_m_s2_per_rthz: float
    initial_error: OrbitSigmas
    initial_sigma: OrbitSigmas
    unscented: UnscentedParams | None = None
    adaptive: dict | None = None
    mag_bias_sigma_T: float | None = None
    mag_bias_random_walk_T_per_rts: float = 0.0
    mag_bias_tau_s: float | None = None
    consider: tuple[int, ...] = ()


BIAS_GROUP = ErrorGroup("mag_bias", "nT", ("x", "y", "z"), 1e9, 6, "body")


class BiasAugmentedProcess:
    """The state [r, v, b]: the orbit by ``orbit`` (an :class:`OrbitProcessModel`), the
    magnetometer bias b [T] a random walk of ``random_walk`` [T/√s] per axis — or with
    ``tau_s`` a first-order Gauss–Markov process, b⁺ = φ b, φ = exp(−Δt/τ), Q_b = q τ/2 (1 − φ²)
    (as :class:`~odad.estimators.attitude_models.MagBiasPropagation`)."""

    def __init__(self, orbit: OrbitProcessModel, random_walk_T_per_rts: float, tau_s: float | None = None):
        self.orbit, self.q_b = orbit, float(random_walk_T_per_rts) ** 2
        self.dynamics = orbit.dynamics
        self.tau = tau_s

    def _phi_qb(self, dt: float) -> tuple[float, float]:
        import math

        if self.tau is None:
            return 1.0, self.q_b * dt
        return math.exp(-dt / self.tau), self.q_b * self.tau / 2.0 * -math.expm1(-2.0 * dt / self.tau)

    def propagate(self, x: np.ndarray, t: float, dt: float) -> np.ndarray:
        out = x.copy()
        out[..., :6] = self.orbit.propagate(x[..., :6], t, dt)
        if self.tau is not None:
            out[..., 6:] = self._phi_qb(dt)[0] * x[..., 6:]
        return out

    def propagate_with_stm(self, x: np.ndarray, t: float, dt: float):
        x6, Phi6 = self.orbit.propagate_with_stm(x[..., :6], t, dt)
        out = x.copy()
        out[..., :6] = x6
        phi = self._phi_qb(dt)[0]
        if self.tau is not None:
            out[..., 6:] = phi * x[..., 6:]
        Phi = np.zeros(x.shape[:-1] + (9, 9))
        Phi[..., :6, :6] = Phi6
        Phi[..., 6:, 6:] = phi * np.eye(3)
        return out, Phi

    def process_noise(self, x: np.ndarray, t: float, dt: float) -> np.ndarray:
        Q = np.zeros((9, 9))
        Q[:6, :6] = self.orbit.process_noise(x[..., :6], t, dt)
        Q[6:, 6:] = (self.q_b * dt if self.tau is None else self._phi_qb(dt)[1]) * np.eye(3)
        return Q


class BiasedMagnitudeModel:
    """h(x) = |B_I(r) + b| for the state [r, v, b] (ECI = body axes, as the orbit world):
    ∂h/∂r = uᵀ Rᵀ G_E R, ∂h/∂b = uᵀ with u = (B_I + b)/h (G_E the field's gradient in ECEF)."""

    def __init__(self, field, earth_rotation, sigma_T: float):
        self.field, self.earth = field, earth_rotation
        self.R = np.array([[float(sigma_T) ** 2]])

    def _field(self, x, t):
        from odad.dynamics.timeframes import rotate

        Rm = self.earth.eci_to_ecef(t)
        B_E, G_E = self.field.field_and_gradient_ecef(rotate(Rm, x[..., :3]))
        return rotate(Rm.T, B_E) + x[..., 6:9], Rm.T @ G_E @ Rm

    def predict(self, x: np.ndarray, t: float) -> np.ndarray:
        Bb, _ = self._field(x, t)
        return np.linalg.norm(Bb, axis=-1, keepdims=True)

    def predict_and_jacobian(self, x: np.ndarray, t: float):
        Bb, G_I = self._field(x, t)
        h = np.linalg.norm(Bb, axis=-1, keepdims=True)
        u = Bb / h
        H = np.zeros(x.shape[:-1] + (1, 9))
        H[..., 0, :3] = np.einsum("...i,...ij->...j", u, G_I)
        H[..., 0, 6:9] = u
        return h, H

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.R


class MagOrbitFilter:
    """The |B| orbit filter of M1 as a sequential estimator (module docstring)."""

    groups = ORBIT_GROUPS
    state_dim = 6

    def __init__(self, cfg: OrbitFilterConfig):
        self.cfg = cfg
        self.earth = EarthRotation(cfg.epoch)
        self.field = cfg.environment.field(decimal_year(cfg.epoch))
        self.process = OrbitProcessModel(cfg.environment.dynamics(), cfg.accel_noise_m_s2_per_rthz)
        self.meas = FieldMagnitudeModel(self.field, self.earth, cfg.mag_noise_T)
        if cfg.consider and cfg.kind != "ekf":
            raise ValueError("consider states need the EKF (kind 'ekf')")
        if cfg.kind == "ekf":
            self.filter = SchmidtKalmanFilter(cfg.consider) if cfg.consider else ExtendedKalmanFilter()
        elif cfg.kind == "ukf":
            self.filter = UnscentedKalmanFilter((cfg.unscented or UnscentedParams()).sigma_points(6))
        else:
            raise ValueError(f"unknown orbit filter kind {cfg.kind!r}; expected 'ekf' or 'ukf'")
        self.robust = adaptive_from_config(cfg.adaptive)
        self.bias = cfg.mag_bias_sigma_T is not None
        if self.bias:  # three magnetometer-bias states after the orbit
            if cfg.kind != "ekf":
                raise ValueError("magnetometer-bias states need the EKF (kind 'ekf')")
            self.process = BiasAugmentedProcess(self.process, cfg.mag_bias_random_walk_T_per_rts,
                                                cfg.mag_bias_tau_s)
            self.meas = BiasedMagnitudeModel(self.field, self.earth, cfg.mag_noise_T)
            self.groups, self.state_dim = ORBIT_GROUPS + (BIAS_GROUP,), 9
        self.P0 = np.diag(self.prior_sigma() ** 2)

    def prior_sigma(self) -> np.ndarray:
        """The 1σ of the initial covariance :meth:`start` gives every trial, ``(6,)``: position
        [m] ×3, velocity [m/s] ×3 (and the magnetometer bias [T] ×3 with bias states)."""
        s = self.cfg.initial_sigma.vector()
        return np.concatenate([s, [self.cfg.mag_bias_sigma_T] * 3]) if self.bias else s

    def observability_problem(self, world, duration_s: float | None = None, *, rtn: bool = True):
        """This filter's models along the nominal truth of ``world`` (an
        :class:`~odad.simulation.OrbitWorld`) over its first ``duration_s`` seconds, as an
        :class:`~odad.estimators.observability_models.MagODProblem` (orbit states on the RTN
        axes of each window start with ``rtn``)."""
        from .observability_models import mag_od_problem

        if self.bias:
            raise NotImplementedError("the observability analysis of the magnetometer-bias states is "
                                      "not implemented; run it without filter.mag_bias")
        return mag_od_problem(world, self, duration_s, rtn=rtn)

    # ------------------------------------------------------------------ the trial
    def start(self, truth, data, streams) -> None:
        x_true = truth.x
        B = len(x_true)
        self.d0 = streams.normal("initial_error", (6,)) * self.cfg.initial_error.vector()
        x0 = x_true + self.d0
        if self.bias:  # the bias estimate starts at zero
            x0 = np.concatenate([x0, np.zeros((B, 3))], axis=1)
        n = self.state_dim
        self.state = GaussianState(x0, np.broadcast_to(self.P0, (B, n, n)).copy())
        self.adapt = self.robust.init(B, 1) if self.robust else None
        self.detections = np.zeros(B, dtype=np.int64)
        self.innovations: dict = {}

    def step(self, k: int, t: float, data) -> None:
        dt = self.cfg.step_s
        self.state = self.filter.predict(self.state, self.process, t - dt, dt)
        self.innovations = {}
        sample = data.get("magnetometer")
        if sample is None or not sample.any():
            return
        zmag = np.linalg.norm(sample.z, axis=-1, keepdims=True)
        if self.robust is None:
            self.state, inn = self.filter.update(self.state, zmag, self.meas, t, active=sample.available)
        else:
            r = self.robust.update(self.filter, self.state, zmag, self.meas, t, self.adapt,
                                   active=sample.available)
            self.state, inn, self.adapt = r.state, r.innovation, r.adapt
            self.detections += r.detected
        self.innovations = {"mag_magnitude": inn}

    # ------------------------------------------------------------------ what the loop reads
    def error(self, truth) -> np.ndarray:
        if self.bias:
            x = self.state.x
            return np.concatenate([x[:, :6] - truth.x, x[:, 6:] - truth.mag_bias], axis=1)
        return self.state.x - truth.x

    def covariance(self) -> np.ndarray:
        return self.state.P

    def frames(self, truth) -> dict[str, np.ndarray]:
        M = rtn_matrix(truth.x)
        return {"pos": M, "vel": M}  # the bias: in its own (body = ECI) axes

    def take_not_positive_definite(self) -> np.ndarray | None:
        ok = getattr(self.filter, "ok", None)
        return None if ok is None else ~ok

    def freeze(self, mask: np.ndarray, truth) -> None:
        self.state.x[mask, :6] = truth.x[mask]
        if self.bias:
            self.state.x[mask, 6:] = truth.mag_bias[mask]
        self.state.P[mask] = self.P0

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        cols = {}
        if self.robust is not None:
            cols["fault_detections"] = self.detections
        cols["init_pos_err_km"] = np.linalg.norm(self.d0[:, :3], axis=1) * 1e-3
        cols["init_vel_err_m_s"] = np.linalg.norm(self.d0[:, 3:], axis=1)
        return cols

    def state_columns(self) -> dict[str, np.ndarray]:
        """The estimate for the per-step record (ECI, km and m/s)."""
        return {f"est_{n}": v for n, v in orbit_columns(self.state.x).items()}

    #: innovation streams for the per-step record: name → (unit, scale from SI)
    innovation_units = {"mag_magnitude": ("nT", 1e9)}
