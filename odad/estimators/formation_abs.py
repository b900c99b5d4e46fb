r"""Formation absolute orbit and attitude with the relative measurement (methods M12–M13).

Two satellites, each with its own magnetometer and gyro (optional Sun sensor / star tracker),
and the deputy's camera seeing beacons on the chief.  The estimators consume an
:class:`odad.simulation.FormationWorld` built with a
:class:`~odad.simulation.formation.FormationSensorsSpec`: the measurements ``chief.gyro``,
``chief.magnetometer``, …, ``deputy.…`` and ``camera`` of one simulated stream per trial, so
every kind below sees the same data on a seed (paired comparisons).

Error state (24), the same for every kind: per satellite s ∈ (chief, deputy) the parallel
filter's ``[δr (3, m, ECI), δv (3, m/s, ECI), δθ (3, rad, body axes of the estimate), δβ (3,
rad/s, body)]`` with ``q_true = δq(δθ) ⊗ q̂`` — but reported (and run, in the centralised
filter) in the coordinates ``u = T e``: the chief's 12, then the deputy's position and velocity
as their differences from the chief's (the ECI baseline ``r_D − r_C`` and its rate), then the
deputy's attitude and bias (:func:`to_u`, :func:`from_u`).  In absolute coordinates the
covariance of a coupled formation — km absolute, cm relative, a correlation of 1 − 10⁻¹² —
loses positive definiteness to rounding within a few line-of-sight updates (measured); in ``u``
the tight directions are blocks of their own.  The groups: ``chief_pos`` [km, RTN of the chief's
true orbit], ``chief_vel`` [m/s, RTN], ``chief_att`` [deg, chief body], ``chief_bias`` [deg/h,
chief body], ``rel_pos`` [m, the baseline's error in the chief's RTN], ``rel_vel`` [m/s, RTN],
``deputy_att`` [deg, deputy body], ``deputy_bias`` [deg/h, deputy body]; so ``runs.parquet`` has
``chief_pos_rms_km``, ``chief_att_rms_deg``, ``chief_bias_rms_deg_h``, ``deputy_att_rms_deg``,
``deputy_bias_rms_deg_h``, ``rel_pos_rms_m``; beside them, from :meth:`_FormationScoring.score`,
``deputy_pos_rms_km`` and ``deputy_vel_rms_m_s`` (absolute, ECI), ``rel_rho_rms_m`` (the implied
``ρ̂ = A(q̂_D)(r̂_C − r̂_D)`` against the true ρ, deputy axes — the camera's quantity),
``rel_att_rms_deg`` (the implied ``q̂_DC = q̂_D ⊗ q̂_C*``) and each satellite's mean NEES of its
12 absolute states (``chief_nees_mean``, ``deputy_nees_mean``) beside the overall ``nees_mean``
(24 states); the same as time series in ``timeseries.parquet`` (``extra_series``).

Kinds
-----
* ``formation-standalone`` (:class:`FormationStandaloneFilter`): each satellite its own
  parallel magnetometer + gyro multiplicative EKF (:class:`~odad.estimators.mag_gyro.MagGyroFilter`,
  mode ``parallel``); the camera unused.  The cross-covariance of the two is zero.
* ``formation-centralised`` (:class:`FormationCentralisedFilter`): one multiplicative EKF over
  the 24 states: both satellites' propagations (block-diagonal Φ: each the parallel filter's),
  both magnetometers (each the parallel filter's body-field model,
  :class:`~odad.estimators.attitude_models.BodyFieldJointModel`, in its satellite's columns)
  and the lines of sight of every camera frame through :class:`AbsoluteLineOfSight`, which
  depends on both orbits and both attitudes.  Both kinds start from the same per-trial initial
  errors (each satellite's parallel filter draws them from streams named after it).

The line-of-sight model (:class:`AbsoluteLineOfSight`)
-----------------------------------------------------
The camera measures beacons through the relative pose ``ρ = A_D (r_C − r_D)`` (chief CoM −
deputy CoM, deputy axes) and ``q_DC = q_D ⊗ q_C*`` (:mod:`odad.sensors.beacon_camera`).  With
the multiplicative errors of both attitudes, ``A_D = (I − [δθ_D×]) Â_D`` and
``A_DC = (I − [δθ_D×]) Â_DC (I + [δθ_C×])``, so to first order

    δρ = Â_D (δr_C − δr_D) + [ρ̂×] δθ_D,        δθ_DC = δθ_D − Â_DC δθ_C,

and the Jacobian of a frame is ``H = H_pose J`` with ``H_pose`` the relative filter's
(:class:`~odad.estimators.relnav.LineOfSightFrame`: the tangent-plane projection of each
visible beacon's unit vector, ``R = σ² I₂`` per beacon) and ``J`` (6 × 24) the matrix of these
two lines (checked against finite differences in the tests).

Expected gain of the relative measurement (stated before it was measured)
--------------------------------------------------------------------------
The field-model error (IGRF to degree 13 in the truth against degree 10 in the filter, plus
J3–J4 against J2 in the gravity) varies over the length scale of its shortest wavelength,
``~ 2π R / 13 ≈ 3000 km``: at 20 m apart the two satellites' model errors differ by a fraction
``~ 20 m / 3000 km ≈ 10⁻⁵`` — correlation 1 to ten digits.  The camera fixes the relative pose
to ``~ 20 m · 785 µrad / √(4 beacons) ≈ 1 cm`` and ``~ 0.05°``, far below the absolute errors,
so in the centralised filter it ties the two absolute states together: the two satellites become
one rigid body with two magnetometers and two gyros.  That body's absolute error has two parts:

- the part due to white sensor noise (magnetometer noise, gyro angle and rate random walks),
  independent between the satellites — averaging two independent sensors divides its variance
  by 2;
- the part due to the field- and gravity-model errors, the same at both satellites — the
  relative measurement cannot see it, and averaging does not reduce it.

Write the standalone filter's error variance of a satellite as ``σ²_noise + σ²_model``:
``σ²_noise`` is what its own covariance P claims (it models white noise only, no model error)
and ``σ²_model`` is the rest of its Monte-Carlo mean square.  The centralised filter's is then
``σ²_noise / 2 + σ²_model``, so the predicted ratio of RMS errors (centralised / standalone)

    ratio ≈ √((σ²_model + σ²_noise / 2) / (σ²_model + σ²_noise)),

between 1/√2 ≈ 0.71 (noise-dominated) and 1 (model-dominated).  For the attitude the white
noise dominates (a 100 nT magnetometer noise against ~10–30 nT of degree-11–13 field) and a
gain close to the √2 is expected, largest where the magnetometer is the attitude's only
reference; for the position, which magnetometer-only orbit determination knows only to the
field model's km-level systematic error, a ratio close to 1 (a few per cent gain) is expected.
The relative state implied by the two standalone filters keeps their independent white-noise
errors (metres to km, and a fraction of a degree) — the centralised filter's relative state is
the camera's (cm, hundredths of a degree): the large gain is in the relative state, not in the
absolute one.

The numbers of the prediction, from the standalone campaign alone (bundled scenario with the
attitudes held facing, 20 trials, 2 orbits at 1 s steps, steady state the last orbit;
``benchmarks/formation_gain.py --predict``), written down before the centralised campaign was
run: the filter's own variance is 56 % of the chief's position mean square (RMS 2.90 km, 1σ
2.17 km), 86 % / 79 % of the chief's / deputy's attitude (0.137° / 0.143° RMS) and all of the
gyro biases' (0.91 / 0.90 °/h), so the predicted ratios are 0.85 for the position, 0.75–0.78 for
the attitudes and 0.71 for the biases.  Caveats that make the gain smaller: the camera ties the
deputy's *attitude* to the chief's only to the relative attitude's accuracy (a frame gives ~1°
at 20 m with 4 beacons on a 1 m tetrahedron; filtered, 0.05–0.1°, not small against 0.13°: with
a tie of τ the white-noise ratio is √((σ² + τ²) / (2σ² + τ²)), 0.73–0.79 instead of 0.71), and
the coupling starts only after 1500 s.  (The
measured numbers, paired trials, are in the README's formation section.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odad.analysis.errors import nees
from odad.analysis.pose_solver import linear_pose, solve_pose
from odad.dynamics.elements import rtn_matrix
from odad.dynamics.quaternion import (
    attitude_error_vector,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_dcm,
    skew,
)
from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.linalg import symmetrize
from odad.sensors.beacon_camera import BeaconCamera
from odad.simulation.formation import CameraSpec

from .attitude_models import OrbitAttitudeState
from .base import ErrorGroup
from .mag_gyro import AttitudeFilterConfig, MagGyroFilter
from .relnav import POSE_IDX, SNAPSHOT_TOL, LineOfSightFrame

__all__ = [
    "AbsoluteLineOfSight",
    "FormationConfig",
    "FormationCentralisedFilter",
    "FormationStandaloneFilter",
    "FormationTwoStepFilter",
    "FormationFederatedFilter",
    "GROUPS",
    "MEMBERS",
    "formation_state_add",
    "formation_state_sub",
    "relative_pose",
]

DEG = np.pi / 180.0
DEG_H = DEG / 3600.0
MEMBERS = ("chief", "deputy")
N1 = 12  # error states per satellite
X1 = 13  # state elements per satellite: r, v, q, β


GROUPS = (
    ErrorGroup("chief_pos", "km", ("r", "t", "n"), 1e-3, 0, "RTN"),
    ErrorGroup("chief_vel", "m_s", ("r", "t", "n"), 1.0, 3, "RTN"),
    ErrorGroup("chief_att", "deg", ("x", "y", "z"), 1.0 / DEG, 6, "body"),
    ErrorGroup("chief_bias", "deg_h", ("x", "y", "z"), 1.0 / DEG_H, 9, "body"),
    ErrorGroup("rel_pos", "m", ("r", "t", "n"), 1.0, 12, "RTN"),
    ErrorGroup("rel_vel", "m_s", ("r", "t", "n"), 1.0, 15, "RTN"),
    ErrorGroup("deputy_att", "deg", ("x", "y", "z"), 1.0 / DEG, 18, "body"),
    ErrorGroup("deputy_bias", "deg_h", ("x", "y", "z"), 1.0 / DEG_H, 21, "body"),
)
#: the trial loop's divergence bounds act on both satellites
POSITION_GROUPS = ("chief_pos", "rel_pos")
ATTITUDE_GROUPS = ("chief_att", "deputy_att")
#: absolute errors [e_C, e_D] (24) → the reported coordinates u = T e (module docstring)
T_U = np.eye(2 * N1)
T_U[N1 : N1 + 6, 0:6] = -np.eye(6)
T_ABS = np.linalg.inv(T_U)  # exact: identity blocks and ±1


def to_u(e_abs: np.ndarray) -> np.ndarray:
    """u = T e (…, 24): the deputy's position and velocity as their differences from the chief's."""
    u = e_abs.copy()
    u[..., N1 : N1 + 6] -= e_abs[..., 0:6]
    return u


def from_u(u: np.ndarray) -> np.ndarray:
    """e = T⁻¹ u (…, 24)."""
    e = u.copy()
    e[..., N1 : N1 + 6] += u[..., 0:6]
    return e


def _add_u(x: np.ndarray, du: np.ndarray) -> np.ndarray:
    """x ⊕ T⁻¹ δu: the EKF's ``state_add`` in the reported coordinates."""
    return formation_state_add(x, from_u(du))


def formation_state_add(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """x ⊕ δx for the 26-element state [chief r, v, q, β, deputy r, v, q, β] and its 24-element
    error: each satellite's :data:`~odad.estimators.attitude_models.OrbitAttitudeState`."""
    out = np.empty(np.broadcast_shapes(x.shape[:-1], dx.shape[:-1]) + x.shape[-1:])
    out[..., :X1] = OrbitAttitudeState.add(x[..., :X1], dx[..., :N1])
    out[..., X1:] = OrbitAttitudeState.add(x[..., X1:], dx[..., N1:])
    return out


def formation_state_sub(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x ⊖ y (…, 24): the error that takes the state ``y`` to ``x``, satellite by satellite."""
    return np.concatenate([OrbitAttitudeState.sub(x[..., :X1], y[..., :X1]),
                           OrbitAttitudeState.sub(x[..., X1:], y[..., X1:])], axis=-1)


def formation_error(x: np.ndarray, truth) -> np.ndarray:
    """The 24-state error (coordinates u) of formation states ``x`` (B, 26) against the truth's
    two satellites (:meth:`truth.member`)."""
    out = []
    for i, m in enumerate(MEMBERS):
        tr, o = truth.member(m), i * X1
        out += [x[:, o : o + 6] - tr.x, attitude_error_vector(tr.q, x[:, o + 6 : o + 10]),
                x[:, o + 10 : o + 13] - tr.bias]
    return to_u(np.concatenate(out, axis=1))


def relative_pose(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The relative pose implied by the absolute states ``x`` (…, 26): ``ρ = A(q_D)(r_C − r_D)``
    [m, deputy axes] and ``q_DC = q_D ⊗ q_C*``."""
    qc, qd = x[..., 6:10], x[..., X1 + 6 : X1 + 10]
    rho = quat_rotate(qd, x[..., 0:3] - x[..., X1 : X1 + 3])
    return rho, quat_normalize(quat_multiply(qd, quat_conjugate(qc)))


class _Streams:
    """The trial streams with every name prefixed (``chief.initial_error``, …): each satellite's
    filter draws its own numbers, the same in every kind."""

    def __init__(self, streams, prefix: str):
        self.streams, self.prefix = streams, prefix
        self.trials, self.seed = streams.trials, streams.seed

    def normal(self, name, shape):
        return self.streams.normal(self.prefix + name, shape)

    def uniform(self, name, shape):
        return self.streams.uniform(self.prefix + name, shape)

    def normal_stream(self, name, dim):
        return self.streams.normal_stream(self.prefix + name, dim)

    def uniform_stream(self, name, dim):
        return self.streams.uniform_stream(self.prefix + name, dim)


def member_data(data, member: str) -> dict:
    """A satellite's own measurements of a step, under the names a single spacecraft's
    filter reads (``chief.magnetometer`` → ``magnetometer``)."""
    p = member + "."
    return {k[len(p):]: v for k, v in data.items() if k.startswith(p)}


@dataclass(frozen=True)
class FormationConfig:
    """A formation absolute-state filter, SI units: ``members`` each satellite's parallel
    magnetometer + gyro filter (mode ``parallel``; ``orbit_every`` 1); ``camera`` the camera as
    the filter models it (offset zero when the filter does not model it; the centralised filter
    only); ``output_every`` the steps between output rows (the per-satellite NEES is averaged
    over the output times of the steady-state window, as the overall one); ``nominal_pose``
    (ρ (1, 3) [m], q_DC (1, 4)) of the undispersed geometry, the start of the first frame's
    single-frame solution where the closed-form one fails; ``init_iterations`` the Gauss–Newton
    iterations of the relative initialisation (:meth:`FormationCentralisedFilter.start`) and
    ``relative_velocity_sigma`` [m/s] its prior 1σ per axis of the relative velocity about rest
    in the chief's orbit frame; ``couple_attitude_sigma`` [rad] the attitude 1σ (every axis of
    both satellites) below which, and ``couple_after_s`` [s] the time after which, a trial's
    satellites are coupled by the camera; federated: ``beta`` the information-sharing factors of
    the chief's, the deputy's and the relative local filter (Σ = 1), ``reset`` ``"fusion-reset"``
    or ``"none"``, ``fusion_every`` steps between fusions, ``isolation`` (window W of updates,
    probability p) of the fault test, or None; two-step: ``pseudo_every`` steps between the
    relative filter's pseudo-measurements."""

    kind: str
    chief: AttitudeFilterConfig
    deputy: AttitudeFilterConfig
    output_every: int
    camera: CameraSpec | None = None
    nominal_pose: tuple | None = None
    init_iterations: int = 8
    beta: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)
    reset: str = "fusion-reset"
    fusion_every: int = 1
    isolation: tuple[int, float] | None = (30, 0.99999)
    pseudo_every: int = 60
    relative_velocity_sigma: float = 0.05
    couple_attitude_sigma: float = 1.0 * DEG
    couple_after_s: float = 1500.0


class AbsoluteLineOfSight:
    """One camera frame as a measurement of the 26-element absolute state (module docstring).

    ``camera`` the filter's :class:`~odad.sensors.beacon_camera.BeaconCamera`, ``beacons``
    (N, 3) chief axes [m], ``y`` (B, N, 3) measured unit vectors, ``mask`` (B, N) seen.  Call
    :meth:`linearise_at` first: it fixes the tangent bases at the prior and returns ``z``
    (B, 2N).
    """

    def __init__(self, camera: BeaconCamera, beacons: np.ndarray, y: np.ndarray, mask: np.ndarray):
        self.frame = LineOfSightFrame(camera, beacons, y, mask)

    @staticmethod
    def _relative(x: np.ndarray) -> np.ndarray:
        rho, q = relative_pose(x)
        xr = np.zeros(x.shape[:-1] + (13,))
        xr[..., :3], xr[..., 6:10] = rho, q
        return xr

    @staticmethod
    def pose_jacobian(x: np.ndarray) -> np.ndarray:
        """J = ∂[δρ, δθ_DC]/∂δx (B, 6, 24) at the states ``x`` (module docstring)."""
        rho, q_dc = relative_pose(x)
        A_d = quat_to_dcm(x[..., X1 + 6 : X1 + 10])
        J = np.zeros(x.shape[:-1] + (6, 2 * N1))
        J[..., 0:3, 0:3] = A_d
        J[..., 0:3, N1 : N1 + 3] = -A_d
        J[..., 0:3, N1 + 6 : N1 + 9] = skew(rho)
        J[..., 3:6, 6:9] = -quat_to_dcm(q_dc)
        J[..., 3:6, N1 + 6 : N1 + 9] = np.eye(3)
        return J

    def linearise_at(self, x: np.ndarray) -> np.ndarray:
        return self.frame.linearise_at(self._relative(x))

    def predict(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.frame.predict(self._relative(x), t)

    def predict_and_jacobian(self, x: np.ndarray, t: float):
        zhat, H12 = self.frame.predict_and_jacobian(self._relative(x), t)
        Hp = np.concatenate([H12[..., 0:3], H12[..., 6:9]], axis=-1)  # (B, 2N, 6) pose columns
        return zhat, Hp @ self.pose_jacobian(x)

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.frame.noise_covariance(x, t)


def _initial_pose_model(x: np.ndarray, q_s: np.ndarray):
    """The relative initialisation's pseudo-measurement (:class:`FormationCentralisedFilter`) at
    the states ``x`` (B, 26): ``h = [ρ, err(q_s, q_DC), v_D − v_C − ω × (r_D − r_C)]`` (B, 9) —
    the relative pose and the relative velocity of a formation at rest in the chief's orbit
    frame (ω = r_C × v_C / |r_C|², held fixed) — and its Jacobian (B, 9, 24)."""
    rho, q = relative_pose(x)
    r_c, v_c, r_d, v_d = x[:, 0:3], x[:, 3:6], x[:, X1 : X1 + 3], x[:, X1 + 3 : X1 + 6]
    w = np.cross(r_c, v_c) / np.sum(r_c * r_c, axis=1, keepdims=True)
    h = np.concatenate([rho, attitude_error_vector(q_s, q), v_d - v_c - np.cross(w, r_d - r_c)], axis=1)
    H = np.zeros((len(x), 9, 2 * N1))
    H[:, :6] = AbsoluteLineOfSight.pose_jacobian(x)
    W = skew(w)
    H[:, 6:, 3:6], H[:, 6:, N1 + 3 : N1 + 6] = -np.eye(3), np.eye(3)
    H[:, 6:, 0:3], H[:, 6:, N1 : N1 + 3] = W, -W
    return h, H


def single_frame_pose(camera: BeaconCamera, beacons: np.ndarray, nominal_pose, cam, idx: np.ndarray,
                      q_est: np.ndarray):
    """The single-frame pose of the trials ``idx`` of the camera sample ``cam``: the closed-form
    solution (:func:`~odad.analysis.pose_solver.linear_pose`; where it fails, the nominal ρ of
    ``nominal_pose`` and the relative attitude ``q_est`` (len(idx), 4)) refined by
    :func:`~odad.analysis.pose_solver.solve_pose`.  Returns the solution and its mask of trials
    that converged, observable, with a finite covariance."""
    y, seen = cam.z[idx], None if cam.available is None else cam.available[idx]
    rho_l, q_l, ok_l = linear_pose(camera, y, beacons, seen)
    rho_n, _ = (np.asarray(a, dtype=float) for a in nominal_pose)
    rho0 = np.where(ok_l[:, None], rho_l, rho_n)
    q0 = np.where(ok_l[:, None], q_l, q_est)
    with np.errstate(invalid="ignore", over="ignore"):
        sol = solve_pose(camera, y, beacons, rho0, q0, seen, tol=SNAPSHOT_TOL)
    good = sol.converged & sol.observable & np.all(np.isfinite(sol.covariance), axis=(1, 2))
    return sol, good


class _Embedded:
    """A single satellite's measurement model (state 13, error 12) acting on the satellite at
    ``offset`` (0 chief, 1 deputy) of the 26-element state."""

    def __init__(self, model, offset: int):
        self.model, self.i = model, offset

    def _sub(self, x):
        return x[..., self.i * X1 : (self.i + 1) * X1]

    def predict(self, x, t):
        return self.model.predict(self._sub(x), t)

    def predict_and_jacobian(self, x, t):
        h, H1 = self.model.predict_and_jacobian(self._sub(x), t)
        H = np.zeros(H1.shape[:-1] + (2 * N1,))
        H[..., self.i * N1 : (self.i + 1) * N1] = H1
        return h, H

    def noise_covariance(self, x, t):
        return self.model.noise_covariance(self._sub(x), t)


class _InU:
    """A measurement model of the 26-element state with its Jacobian in the reported error
    coordinates u (``H_u = H T⁻¹``)."""

    def __init__(self, model):
        self.model = model

    def predict(self, x, t):
        return self.model.predict(x, t)

    def predict_and_jacobian(self, x, t):
        h, H = self.model.predict_and_jacobian(x, t)
        return h, H @ T_ABS

    def noise_covariance(self, x, t):
        return self.model.noise_covariance(x, t)


class _FormationScoring:
    """What both kinds report beside the loop's groups: the deputy's absolute position and
    velocity, the relative pose in the camera's terms (ρ in deputy axes, q_DC) over the
    steady-state window, and each satellite's mean NEES at the output times of the window."""

    groups = GROUPS
    state_dim = 2 * N1
    #: the per-output-time series beside the groups' (timeseries.parquet): name → unit, or
    #: ["nees", degrees of freedom]; recorded by :meth:`score` at the output times
    extra_series = {"deputy_pos": "km", "deputy_vel": "m_s", "rel_rho": "m", "rel_att": "deg",
                    "chief_nees": ["nees", N1], "deputy_nees": ["nees", N1]}

    def _score_start(self, B: int) -> None:
        self.sumsq = {n: np.zeros(B) for n in ("rel_rho", "rel_att", "deputy_pos", "deputy_vel")}
        self.score_n = 0
        self.sat_nees_sum = {m: np.zeros(B) for m in MEMBERS}
        self.sat_nees_n = {m: np.zeros(B) for m in MEMBERS}

    def estimated_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(ρ̂ (B, 3) [m, deputy axes], q̂_DC (B, 4)) implied by the two absolute estimates."""
        return relative_pose(self.state_vector())

    def relative_error(self, truth) -> tuple[np.ndarray, np.ndarray]:
        """(ρ̂ − ρ (B, 3) [m, deputy axes], relative attitude error (B, 3) [rad])."""
        rho, q = self.estimated_pose()
        return rho - truth.rho, attitude_error_vector(truth.q_DC, q)

    def absolute_error(self, truth) -> np.ndarray:
        """[e_C, e_D] (B, 24): each satellite's [δr, δv (ECI, estimate − truth), attitude error,
        bias error] (SI)."""
        return from_u(self.error(truth))

    def absolute_covariance(self) -> np.ndarray:
        """T⁻¹ P Tᵀ⁻¹ (B, 24, 24), the covariance of :meth:`absolute_error`."""
        return T_ABS @ self.covariance() @ T_ABS.T

    def score(self, k: int, t: float, truth, rec) -> None:
        out = k % self.cfg.output_every == 0
        if not (out or rec.in_window(t)):
            return
        ep, ea = self.relative_error(truth)
        e = self.absolute_error(truth)
        parts = {"rel_rho": ep, "rel_att": ea, "deputy_pos": e[:, N1 : N1 + 3],
                 "deputy_vel": e[:, N1 + 3 : N1 + 6]}
        sq = {n: np.sum(v * v, axis=1) for n, v in parts.items()}
        if rec.in_window(t):
            for n, v in sq.items():
                self.sumsq[n] += v
            self.score_n += 1
        if not out:
            return
        j = k // self.cfg.output_every
        P = self.absolute_covariance()
        scale = {"deputy_pos": 1e-3, "deputy_vel": 1.0, "rel_rho": 1.0, "rel_att": 1.0 / DEG}
        for n, v in sq.items():
            self._series(rec, n)[:, j] = np.where(rec.diverged, np.nan, np.sqrt(v) * scale[n])
        for i, m in enumerate(MEMBERS):
            sl = slice(i * N1, (i + 1) * N1)
            ne, _ = nees(e[:, sl], P[:, sl, sl])
            self._series(rec, f"{m}_nees")[:, j] = np.where(rec.diverged, np.nan, ne)
            if rec.in_window(t):
                ok = np.isfinite(ne)
                self.sat_nees_sum[m][ok] += ne[ok]
                self.sat_nees_n[m][ok] += 1

    @staticmethod
    def _series(rec, name: str) -> np.ndarray:
        """The recorder's (B, T) series ``name`` (made on first use, NaN until recorded)."""
        if name not in rec.series:
            rec.series[name] = np.full((rec.B, len(rec.t_s)), np.nan)
        return rec.series[name]

    def _score_columns(self, rec) -> dict[str, np.ndarray]:
        dg = rec.diverged
        n = max(self.score_n, 1)

        def rms(name, scale):
            return np.where(dg, np.nan, np.sqrt(self.sumsq[name] / n) * scale)

        cols = {"deputy_pos_rms_km": rms("deputy_pos", 1e-3), "deputy_vel_rms_m_s": rms("deputy_vel", 1.0),
                "rel_rho_rms_m": rms("rel_rho", 1.0), "rel_att_rms_deg": rms("rel_att", 1.0 / DEG)}
        with np.errstate(invalid="ignore", divide="ignore"):
            for m in MEMBERS:
                cols[f"{m}_nees_mean"] = np.where(dg, np.nan, self.sat_nees_sum[m] / self.sat_nees_n[m])
        return cols

    def frames(self, truth) -> dict[str, np.ndarray]:
        M = rtn_matrix(truth.xc)
        return {"chief_pos": M, "chief_vel": M, "rel_pos": M, "rel_vel": M}


class FormationStandaloneFilter(_FormationScoring):
    """``formation-standalone``: each satellite's own parallel filter, the camera unused
    (module docstring); a sequential estimator of a :class:`~odad.simulation.FormationWorld`."""

    def __init__(self, cfg: FormationConfig):
        self.cfg = cfg
        self.filters = {m: MagGyroFilter(getattr(cfg, m)) for m in MEMBERS}

    def start(self, truth, data, streams) -> None:
        for m, f in self.filters.items():
            f.start(truth.member(m), member_data(data, m), _Streams(streams, f"{m}."))
        self._score_start(len(truth.xc))
        self.innovations: dict = {}

    def step(self, k: int, t: float, data) -> None:
        self.innovations = {}
        for m, f in self.filters.items():
            f.step(k, t, member_data(data, m))
            self.innovations.update({f"{m}.{n}": v for n, v in f.innovations.items()})

    def state_vector(self) -> np.ndarray:
        """The 26-element state [chief r, v, q, β, deputy r, v, q, β] (B, 26), SI."""
        return np.concatenate([f.st.joint()[0] for f in self.filters.values()], axis=1)

    def error(self, truth) -> np.ndarray:
        return to_u(np.concatenate([f.error(truth.member(m)) for m, f in self.filters.items()], axis=1))

    def covariance(self) -> np.ndarray:
        Pc, Pd = (f.covariance() for f in self.filters.values())
        P = np.zeros((len(Pc), 2 * N1, 2 * N1))
        P[:, :N1, :N1], P[:, N1:, N1:] = Pc, Pd
        return T_U @ P @ T_U.T

    def take_not_positive_definite(self) -> np.ndarray | None:
        flags = [f.take_not_positive_definite() for f in self.filters.values()]
        flags = [f for f in flags if f is not None]
        return None if not flags else np.logical_or.reduce(flags)

    def freeze(self, mask: np.ndarray, truth) -> None:
        for m, f in self.filters.items():
            f.freeze(mask, truth.member(m))

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        cols = self._score_columns(rec)
        for m, f in self.filters.items():
            cols[f"{m}_init_pos_err_km"] = np.linalg.norm(f.d0[:, :3], axis=1) * 1e-3
            cols[f"{m}_init_att_err_deg"] = np.linalg.norm(f.dth0, axis=1) / DEG
        return cols

    def state_columns(self) -> dict[str, np.ndarray]:
        out = {}
        for m, f in self.filters.items():
            out.update({(k.replace("est_", f"est_{m}_", 1) if k.startswith("est_") else f"{m}_{k}"): v
                        for k, v in f.state_columns().items()})
        return out

    innovation_units = {f"{m}.{n}": u for m in MEMBERS for n, u in MagGyroFilter.innovation_units.items()}


class FormationCentralisedFilter(_FormationScoring):
    """``formation-centralised``: one multiplicative EKF over both absolute states with both
    magnetometers and the camera's lines of sight (module docstring); a sequential estimator of
    a :class:`~odad.simulation.FormationWorld`.

    Parts: each satellite's parallel filter (:class:`~odad.estimators.mag_gyro.MagGyroFilter`)
    supplies its propagation (gyro-driven attitude, the filter's orbit model and its STM, the
    white-acceleration Q), its body-field model and its prior and initial error (its own
    :meth:`~odad.estimators.mag_gyro.MagGyroFilter.start`), so both kinds start alike; the
    propagation is block-diagonal (Φ and Q of each satellite), the updates are the EKF's
    (Joseph form) with :func:`formation_state_add`, one sensor after the other.

    Relative initialisation: both satellites' priors are the standalone filters' (10 km and 10°
    apart, say, for a 20 m formation).  The line of sight ties ``r_C − r_D`` to ``A_D``, so an
    attitude correction δθ moves the implied relative position by ``[ρ×] δθ`` to first order
    and by ``|ρ| δθ² / 2`` beyond — 0.3 m for 10° at 20 m, against a camera that knows ρ to a
    centimetre: coupled from the start the filter diverges (tried: it does, within 20 s; so does
    an iterated conditioning on the first frame, whose chart moves by its 10° correction).  So
    a trial's two satellites run uncoupled (block-diagonal, each exactly its standalone filter)
    until ``couple_after_s`` and every attitude 1σ of both below ``couple_attitude_sigma`` (1°:
    the second-order term is then 3 mm) — the time because the parallel filter's own 1σ falls
    below 1° within seconds, long before its errors do (measured: 4–23° at 2–30 s; 0.4–0.8° at
    1500 s, 500 km, 100 nT, 10° / 10 km initial errors); at the first frame after that which
    determines the pose (its single-frame solution ``ρ_s``, ``q_s``, covariance ``C_s``,
    :func:`odad.analysis.pose_solver.solve_pose`) the joint estimate is conditioned on the
    relative pose and the formation's relative velocity (at rest in the chief's orbit frame to
    ``relative_velocity_sigma``; one frame says nothing of it) — the pseudo-measurement
    ``h(x) = [A(q_D)(r_C − r_D), err(q_s, q_D ⊗ q_C*), v_D − v_C − ω × (r_D − r_C)] = [ρ_s, 0, 0]``
    by an iterated (Gauss–Newton) EKF update from the prior,
    ``x_{i+1} = x₀ ⊕ K_i (z − h(x_i) − H_i (x₀ ⊖ x_i))`` — and takes line-of-sight updates from
    the next frame on
    (``rel_init_t_s`` in ``runs.parquet``).
    """

    def __init__(self, cfg: FormationConfig):
        self.cfg = cfg
        self.parts = {m: MagGyroFilter(getattr(cfg, m)) for m in MEMBERS}
        for p in self.parts.values():
            if p.dynamic or p.robust is not None:
                raise ValueError("the centralised formation filter needs each satellite's gyro and the "
                                 "nominal update")
        cam = cfg.camera
        self.beacons = np.asarray(cam.beacons, dtype=float)
        self.camera = BeaconCamera(cam.noise_rad, cam.fov_half_angle, cam.boresight, cam.offset_m)
        self.filter = ExtendedKalmanFilter(state_add=_add_u)
        parts = list(self.parts.items())
        self.mag = {m: _InU(_Embedded(p.joint_meas, i)) for i, (m, p) in enumerate(parts)}
        self.sun = {m: _InU(_Embedded(p.sun_joint, i)) for i, (m, p) in enumerate(parts) if p.sun}
        self.star = {m: _InU(_Embedded(p.star_joint, i)) for i, (m, p) in enumerate(parts) if p.star}

    def start(self, truth, data, streams) -> None:
        xs, Ps = [], []
        for m, p in self.parts.items():
            p.start(truth.member(m), member_data(data, m), _Streams(streams, f"{m}."))
            x, P = p.st.joint()
            xs.append(x)
            Ps.append(P)
        B = len(xs[0])
        P = np.zeros((B, 2 * N1, 2 * N1))
        P[:, :N1, :N1], P[:, N1:, N1:] = Ps
        P = T_U @ P @ T_U.T  # the filter runs in the reported coordinates u
        self.state = GaussianState(np.concatenate(xs, axis=1), P)
        self.P0 = P.copy()
        self._score_start(B)
        self.innovations: dict = {}
        self.rel_ok = np.zeros(B, dtype=bool)
        self.rel_init_t = np.full(B, np.nan)
        self._initialise_relative(0.0, data["camera"])

    def _initialise_relative(self, t: float, cam, P_test: np.ndarray | None = None) -> None:
        """Condition the trials not yet initialised on this frame's single-frame pose (class
        docstring); ``P_test`` the covariance whose attitude 1σ decides (default the filter's)."""
        var = np.diagonal(self.state.P if P_test is None else P_test, axis1=1, axis2=2)
        att_var = np.maximum(np.max(var[:, 6:9], axis=1), np.max(var[:, N1 + 6 : N1 + 9], axis=1))
        if t < self.cfg.couple_after_s - 1e-9:
            return
        want = ~self.rel_ok & (att_var <= self.cfg.couple_attitude_sigma**2)
        if not want.any():
            return
        idx = np.flatnonzero(want)
        q_est = relative_pose(self.state.x[idx])[1]  # a start within the attitude priors
        sol, good = single_frame_pose(self.camera, self.beacons, self.cfg.nominal_pose, cam, idx, q_est)
        idx = idx[good]
        if not len(idx):
            return
        self._pose_update(idx, sol.rho[good], sol.q_DC[good], symmetrize(sol.covariance[good]), True,
                          self.cfg.init_iterations)
        self.rel_ok[idx] = True
        self.rel_init_t[idx] = t

    def _pose_update(self, idx: np.ndarray, rho_s: np.ndarray, q_s: np.ndarray, C6: np.ndarray,
                     velocity: bool, iterations: int) -> None:
        """The iterated (Gauss–Newton) EKF update of the trials ``idx`` with the pseudo-measurement
        of a relative pose ``ρ_s`` [m, deputy axes], ``q_s`` with covariance ``C6`` (B, 6, 6) and,
        with ``velocity``, the formation at rest in the chief's orbit frame (class docstring)."""
        x0, P0 = self.state.x[idx], self.state.P[idx]
        n, m = len(idx), 9 if velocity else 6
        C = np.zeros((n, m, m))
        C[:, :6, :6] = C6
        if velocity:
            C[:, 6:, 6:] = np.eye(3) * self.cfg.relative_velocity_sigma**2
        z = np.zeros((n, m))
        z[:, :3] = rho_s
        xi = x0
        for _ in range(iterations):
            h, H = _initial_pose_model(xi, q_s)
            h, H = h[:, :m], H[:, :m] @ T_ABS
            y_res = z - h - np.einsum("bij,bj->bi", H, to_u(formation_state_sub(x0, xi)))
            PHt = P0 @ np.swapaxes(H, 1, 2)
            S = symmetrize(H @ PHt + C)
            K = np.swapaxes(np.linalg.solve(S, np.swapaxes(PHt, 1, 2)), 1, 2)
            xi = _add_u(x0, np.einsum("bij,bj->bi", K, y_res))
        I_KH = np.eye(2 * N1) - K @ H
        P = I_KH @ P0 @ np.swapaxes(I_KH, 1, 2) + K @ C @ np.swapaxes(K, 1, 2)
        self.state.x[idx], self.state.P[idx] = xi, symmetrize(P)

    def _propagate(self, t: float, data, q_scale: float = 1.0) -> None:
        """Both satellites' attitudes (by their gyros) and orbits over one step to ``t`` [s], with
        ``q_scale`` × the process noise (a federated local's share, 1/β)."""
        dt = self.cfg.chief.orbit.step_s
        x = self.state.x.copy()
        B = len(x)
        Phi = np.zeros((B, 2 * N1, 2 * N1))
        Q = np.zeros((B, 2 * N1, 2 * N1))
        for i, (m, p) in enumerate(self.parts.items()):
            o, e = i * X1, i * N1
            q, beta, Phi_a, Qa = p.propagation.step(x[:, o + 6 : o + 10], x[:, o + 10 : o + 13],
                                                    data[f"{m}.gyro"].z, x[:, o : o + 3], t - dt, dt)
            xo, Phi_o = p.od.process.propagate_with_stm(x[:, o : o + 6], t - dt, dt)
            x[:, o : o + 6], x[:, o + 6 : o + 10], x[:, o + 10 : o + 13] = xo, q, beta
            Phi[:, e : e + 6, e : e + 6], Phi[:, e + 6 : e + 12, e + 6 : e + 12] = Phi_o, Phi_a
            Q[:, e : e + 6, e : e + 6], Q[:, e + 6 : e + 12, e + 6 : e + 12] = p.Qo, Qa
        Phi = T_U @ Phi @ T_ABS  # in the coordinates u
        q_scale = np.asarray(q_scale, dtype=float).reshape(-1, 1, 1)  # a number or one per trial
        P = Phi @ self.state.P @ np.swapaxes(Phi, 1, 2) + q_scale * (T_U @ Q @ T_U.T)
        self.state = GaussianState(x, symmetrize(P))

    def _update(self, name: str, z, model, t: float, active=None) -> None:
        self.state, inn = self.filter.update(self.state, z, model, t, active=active)
        self.innovations[name] = inn

    def _absolute_updates(self, t: float, data, members: tuple[str, ...] = MEMBERS) -> None:
        """The Sun sensor, star tracker and magnetometer samples at ``t`` of ``members``
        (default both satellites; a federated local filter passes its own)."""
        for m in members:
            sun = data.get(f"{m}.sun_sensor")
            if m in self.sun and sun is not None and sun.any():
                self.sun[m].model.model.set_reference(sun.reference)
                self._update(f"{m}.sun", sun.z, self.sun[m], t, sun.available)
            star = data.get(f"{m}.star_tracker")
            if m in self.star and star is not None and star.any():
                model = self.star[m]
                model.model.model.set_reference(model.model._sub(self.state.x)[:, 6:10])
                self._update(f"{m}.star", model.model.model.residual(star.z), model, t, star.available)
            mag = data.get(f"{m}.magnetometer")
            if mag is not None and mag.any():
                self._update(f"{m}.mag_vector", mag.z, self.mag[m], t, mag.available)

    def step(self, k: int, t: float, data) -> None:
        self.innovations = {}
        self._propagate(t, data)
        self._absolute_updates(t, data)
        cam = data.get("camera")
        if cam is not None:
            ready = self.rel_ok.copy()  # the trials initialised before this frame
            if ready.any():
                meas = AbsoluteLineOfSight(self.camera, self.beacons, cam.z, cam.available)
                z = meas.linearise_at(self.state.x)
                self._update("los", z, _InU(meas), t, None if ready.all() else ready)
            if not ready.all():
                self._initialise_relative(t, cam)

    def state_vector(self) -> np.ndarray:
        return self.state.x

    def error(self, truth) -> np.ndarray:
        return formation_error(self.state.x, truth)

    def covariance(self) -> np.ndarray:
        return self.state.P

    def take_not_positive_definite(self) -> np.ndarray | None:
        return None

    def freeze(self, mask: np.ndarray, truth) -> None:
        reset = np.concatenate([np.concatenate([tr.x, tr.q, tr.bias], axis=1)
                                for tr in (truth.member(m) for m in MEMBERS)], axis=1)
        self.state.x[mask], self.state.P[mask] = reset[mask], self.P0[mask]

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        cols = self._score_columns(rec)
        cols["rel_init_t_s"] = self.rel_init_t.copy()
        for m, p in self.parts.items():
            cols[f"{m}_init_pos_err_km"] = np.linalg.norm(p.d0[:, :3], axis=1) * 1e-3
            cols[f"{m}_init_att_err_deg"] = np.linalg.norm(p.dth0, axis=1) / DEG
        return cols

    def state_columns(self) -> dict[str, np.ndarray]:
        from odad.simulation.orbit import orbit_columns

        x = self.state.x
        out = {}
        for i, m in enumerate(MEMBERS):
            o = i * X1
            out.update({f"est_{m}_{n}": v for n, v in orbit_columns(x[:, o : o + 6]).items()})
            out.update({f"est_{m}_q{j + 1}": x[:, o + 6 + j] for j in range(4)})
            out.update({f"est_{m}_bias_deg_h_{a}": x[:, o + 10 + j] / DEG_H for j, a in enumerate("xyz")})
        return out

    innovation_units = {**{f"{m}.{n}": u for m in MEMBERS
                           for n, u in (("mag_vector", ("nT", 1e9)), ("sun", ("mrad", 1e3)),
                                        ("star", ("arcsec", 180 / np.pi * 3600)))},
                        "los": ("urad", 1e6)}


LOCALS = ("chief", "deputy", "relative")


class FormationFederatedFilter(FormationCentralisedFilter):
    """``formation-federated``: Carlson's federated filter (Carlson 1988, 1990; information
    sharing as in Ali & Fang 2005) over the same 24 states and measurements as the centralised
    filter, split into three local filters and a master (:class:`odad.filters.federated.FederatedFusion`).

    Locals: ``chief`` (the chief's magnetometer, Sun sensor, star tracker), ``deputy`` (the
    deputy's) and ``relative`` (the camera's lines of sight, with the centralised filter's
    relative initialisation).  Each carries the whole 24-state estimate — the parts its own
    sensors do not see are propagated, with its share ``Q / β_i`` of the process noise — and starts
    from its share ``P₀ / β_i`` of the prior.  Every ``fusion_every`` steps the master fuses the
    locals in information form about the chief local's mean (each local's mean as ``x_i ⊖ x_ref``
    in the coordinates u, the fused one ``x_ref ⊕ δ_f``), and with ``fusion-reset`` restarts every
    local from its share ``(x̂_f, P_f / β_i)``; with ``none`` the locals run on and only the master
    combines them.  With fusion-reset at every step, a linear-Gaussian system gives the centralised
    filter exactly (``tests/test_federated.py``); here the locals linearise each at its own mean,
    the centralised filter one sensor after the other, so the two differ to second order.  The
    reported estimate is the master's fusion of the current locals at every step.

    While a local is isolated the others' factors are renormalised to sum to 1 (for their process
    noise and their reset shares): left at their values, the isolated share of the common
    information would be lost at every reset and the fused covariance would grow by 1/(1 − β)
    per step (it did: the filter diverged within 200 s of a deputy fault).

    Fault isolation (``isolation``, window W, probability p), once the camera has coupled a
    trial's satellites (before, no other local carries a satellite): each local's innovations
    (magnetometer; lines of sight) feed a windowed mean NIS; while it is above its χ² bound
    (χ²_p(mW)/W, m the measurement dimension) the local is left out of the fusion (and not
    reset, so its own data can bring it back) —
    the other locals' information then carries its satellite.  When its window is back inside
    the bound it is first restarted from the fused estimate (its own may have absorbed a
    persistent fault: a magnetometer bias is fitted by a rotated attitude, and rejoining with it
    corrupted every satellite within 20 s in a test) and rejoins only when a full window on that
    restart passes again.  The first isolation of each trial is in ``runs.parquet``
    (``isolated_t_s``, ``isolated_member``; ``isolated_s`` the total time isolated), and
    ``isolation_peak``, the largest windowed mean NIS of any local over its bound: ≥ 1 when the
    trial isolated a local, and on fault-free data the test's headroom against a false alarm.
    The test's false-alarm rate is ``1 − p`` per update, not per run (the default p = 0.99999).
    """

    def __init__(self, cfg: FormationConfig):
        super().__init__(cfg)
        from odad.filters.federated import FederatedFusion

        self.fusion = FederatedFusion(tuple(cfg.beta), cfg.reset)

    def start(self, truth, data, streams) -> None:
        super().start(truth, data, streams)  # the prior (t = 0 is before any coupling time)
        prior = self.state
        self.locals = [self.fusion.share(prior, i) for i in range(len(LOCALS))]
        B = len(prior.x)
        W = self.cfg.isolation[0] if self.cfg.isolation else 1
        self.win = np.full((B, len(LOCALS), W), np.nan)
        self.win_n = np.zeros((B, len(LOCALS)), dtype=np.int64)
        self.isolated = np.zeros((B, len(LOCALS)), dtype=bool)
        self.probation = np.zeros((B, len(LOCALS)), dtype=bool)
        self.restart = np.zeros((B, len(LOCALS)), dtype=bool)
        self.isolated_t = np.full(B, np.nan)
        self.isolated_member = np.full(B, "", dtype=object)
        self.isolated_steps = np.zeros(B)
        self.nis_peak = np.zeros(B)
        self.fused_at_start = prior

    def _shares(self) -> np.ndarray:
        """β per trial and local (B, 3): the factors renormalised over the locals in the fusion
        (Σ = 1 over them, so an isolated local's share is not lost at every reset); an isolated
        local keeps its own β."""
        beta = np.broadcast_to(np.asarray(self.fusion.beta), self.isolated.shape)
        active = ~self.isolated
        active[~active.any(axis=1)] = True
        total = np.sum(np.where(active, beta, 0.0), axis=1, keepdims=True)
        return np.where(active, beta / total, beta)

    def _local(self, i: int, t: float, data, beta: np.ndarray) -> dict:
        """Predict and update local ``i`` (on ``self.state``; ``beta`` (B,) its shares); its
        innovations."""
        self.state = self.locals[i]
        self.innovations = {}
        self._propagate(t, data, 1.0 / beta)
        name = LOCALS[i]
        if name == "relative":
            cam = data.get("camera")
            if cam is not None:
                ready = self.rel_ok.copy()
                if ready.any():
                    meas = AbsoluteLineOfSight(self.camera, self.beacons, cam.z, cam.available)
                    z = meas.linearise_at(self.state.x)
                    self._update("los", z, _InU(meas), t, None if ready.all() else ready)
                if not ready.all():
                    self._initialise_relative(t, cam, self._P_test)
        else:
            self._absolute_updates(t, data, (name,))
        self.locals[i] = self.state
        return self.innovations

    def _test(self, i: int, inn) -> None:
        """Feed local ``i``'s NIS into its window; update its isolation flag."""
        if self.cfg.isolation is None or inn is None:
            return
        W, prob = self.cfg.isolation
        nis = inn.nis
        # only once the camera couples the satellites: before, no other local carries this one's
        self.win_n[~self.rel_ok, i] = 0
        got = self.rel_ok & np.isfinite(nis) & inn.y.any(axis=-1)
        rows = np.flatnonzero(got)
        self.win[rows, i, self.win_n[rows, i] % W] = nis[rows]
        self.win_n[rows, i] += 1
        m = inn.y.shape[-1]
        bound = float(stats_chi2_ppf(prob, m * W)) / W
        full = self.win_n[:, i] >= W
        mean = np.where(full, np.nanmean(np.where(full[:, None], self.win[:, i], 0.0), axis=1), 0.0)
        bad, good = full & (mean > bound), full & (mean <= bound)
        self.nis_peak = np.maximum(self.nis_peak, np.where(full, mean / bound, 0.0))
        was, probation = self.isolated[:, i].copy(), self.probation[:, i].copy()
        self.isolated[bad, i] = True
        self.probation[bad, i] = False
        rejoin = good & was & probation  # passed on the fused estimate it was restarted from
        self.isolated[rejoin, i] = self.probation[rejoin, i] = False
        # passed on its own estimate: that may have absorbed a persistent fault (a biased
        # magnetometer fits a rotated attitude) -- restart it from the fused estimate first
        self.restart[:, i] |= good & was & ~probation

    def step(self, k: int, t: float, data) -> None:
        self._P_test = None if k == 1 else self._fused.P if hasattr(self, "_fused") else None
        record = {}
        beta = self._shares()
        for i, name in enumerate(LOCALS):
            inn = self._local(i, t, data, beta[:, i])
            record.update(inn)
            key = "los" if name == "relative" else f"{name}.mag_vector"
            self._test(i, inn.get(key))
        self.innovations = record
        active = ~self.isolated
        none = ~active.any(axis=1)
        active[none] = True  # every trial keeps at least its locals' fusion
        x_ref = self.locals[0].x
        parts = [GaussianState(to_u(formation_state_sub(s.x, x_ref)), s.P) for s in self.locals]
        with np.errstate(invalid="ignore", over="ignore"):
            f = self.fusion.fuse(parts, active)
        fused = GaussianState(_add_u(x_ref, f.x), f.P)
        self._fused = fused
        if self.restart.any():  # isolated locals restarted from the fused estimate (probation)
            beta = self._shares()
            for i in range(len(LOCALS)):
                r = self.restart[:, i]
                if r.any():
                    self.locals[i].x[r] = fused.x[r]
                    self.locals[i].P[r] = fused.P[r] / beta[r, i, None, None]
                    self.win_n[r, i] = 0
                    self.probation[r, i] = True
            self.restart[:] = False
        if k % self.cfg.fusion_every == 0 and self.fusion.reset == "fusion-reset":
            beta = self._shares()  # the isolation as this step's test left it
            for i in range(len(LOCALS)):
                keep = self.isolated[:, i]
                x = np.where(keep[:, None], self.locals[i].x, fused.x)
                P = np.where(keep[:, None, None], self.locals[i].P, fused.P / beta[:, i, None, None])
                self.locals[i] = GaussianState(x, P)
        new = self.isolated.any(axis=1) & np.isnan(self.isolated_t)
        if new.any():
            self.isolated_t[new] = t
            first = np.argmax(self.isolated, axis=1)
            self.isolated_member[new] = np.array(LOCALS, dtype=object)[first[new]]
        self.isolated_steps += self.isolated.any(axis=1)
        self.state = fused

    def freeze(self, mask: np.ndarray, truth) -> None:
        super().freeze(mask, truth)
        for i in range(len(LOCALS)):
            s = self.fusion.share(GaussianState(self.state.x, self.P0), i)
            self.locals[i].x[mask], self.locals[i].P[mask] = s.x[mask], s.P[mask]
        self.isolated[mask] = self.probation[mask] = self.restart[mask] = False

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        cols = super().runs_columns(rec)
        cols["isolated_t_s"] = self.isolated_t.copy()
        cols["isolated_member"] = np.array([str(v) for v in self.isolated_member])
        cols["isolated_s"] = self.isolated_steps * self.cfg.chief.orbit.step_s
        cols["isolation_peak"] = self.nis_peak.copy()
        return cols


def stats_chi2_ppf(p: float, dof: int) -> float:
    """χ² quantile (scipy), imported where used."""
    from scipy import stats

    return float(stats.chi2.ppf(p, dof))


class FormationTwoStepFilter(FormationCentralisedFilter):
    """``formation-two-step`` (M13): step 1 the relative state from the camera alone (the
    relative-navigation EKF, :class:`~odad.estimators.relnav.RelNavFilter`, kind ``relnav-ekf``,
    on every frame); step 2 its pose estimate ``(ρ̂, q̂_DC)`` with its pose covariance as a
    pseudo-measurement of the joint absolute filter (both satellites' parallel filters in one
    24-state MEKF, as the centralised filter, but no lines of sight): ``h(x) = [A(q_D)(r_C − r_D),
    err(q̂_DC, q_D ⊗ q_C*)] = [ρ̂, 0]``, an iterated EKF update every ``pseudo_every`` steps once
    the trial is coupled (``couple_after_s`` and the attitude 1σ test, as the centralised filter;
    the first one with the relative velocity's prior).

    Correlation between the steps: the relative filter's estimate is a filtered one, so its
    errors at successive pseudo-measurements are correlated (through its own memory), and the
    absolute filter's prior after the first pseudo-measurement holds part of the same
    information.  The two-step filter treats successive pseudo-measurements as independent,
    with the relative filter's own covariance, and counters the double counting only by their
    spacing: ``pseudo_period_s`` (60 s by default) against the relative filter's correlation time
    (its position 1σ settles within ~10–30 frames at 20 m with the bundled process noise), so
    consecutive pseudo-measurements share little of their error; closer spacing makes it
    overconfident.  The absolute filters' data (magnetometers, gyros) and the relative filter's
    (the camera) are independent, so there is no correlation through the measurements.
    """

    def __init__(self, cfg: FormationConfig, relative):
        super().__init__(cfg)
        from .relnav import RelNavFilter

        self.rel = RelNavFilter(relative)

    def start(self, truth, data, streams) -> None:
        super().start(truth, data, streams)
        self.rel.start(truth, data, streams)

    def _initialise_relative(self, t, cam, P_test=None) -> None:
        """The two-step filter couples from the relative filter's estimate (:meth:`step`)."""

    def step(self, k: int, t: float, data) -> None:
        self.innovations = {}
        self._propagate(t, data)
        self._absolute_updates(t, data)
        self.rel.step(k, t, data)  # step 1: the relative filter on this frame
        if t < self.cfg.couple_after_s - 1e-9 or k % self.cfg.pseudo_every:
            return
        var = np.diagonal(self.state.P, axis1=1, axis2=2)
        att_var = np.maximum(np.max(var[:, 6:9], axis=1), np.max(var[:, N1 + 6 : N1 + 9], axis=1))
        rs = self.rel.state
        C6 = symmetrize(rs.P[:, POSE_IDX[:, None], POSE_IDX[None, :]])
        ok = np.all(np.isfinite(rs.x), axis=1) & np.all(np.isfinite(C6), axis=(1, 2))
        first = ok & ~self.rel_ok & (att_var <= self.cfg.couple_attitude_sigma**2)
        later = ok & self.rel_ok
        for mask, velocity, its in ((first, True, self.cfg.init_iterations), (later, False, 2)):
            idx = np.flatnonzero(mask)
            if len(idx):
                self._pose_update(idx, rs.x[idx, :3], rs.x[idx, 6:10], C6[idx], velocity, its)
        self.rel_init_t[first] = t
        self.rel_ok |= first

    def freeze(self, mask: np.ndarray, truth) -> None:
        super().freeze(mask, truth)
        self.rel.freeze(mask, truth)
