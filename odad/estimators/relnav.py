r"""Formation relative navigation from beacon lines of sight (methods M9–M11).

Truth
-----
Both satellites' absolute orbits (zonal gravity of ``truth.gravity``, RK4 at ``step_s``) and
rigid-body attitudes (principal-axis Euler equations with the gravity-gradient torque of the
current orbit).  At the epoch both face each other in the chief's LVLH frame (body +z toward
the other satellite, body x as close to radial as that allows) and rotate with it, then each
is dispersed per trial.  The camera measures unit vectors to the true beacon positions from
its true optical centre, so the camera and beacon offsets from the centres of mass are
physically present whether or not a filter models them (:mod:`odad.sensors.beacon_camera`,
whose conventions hold here: ``ρ`` = chief CoM − deputy CoM in deputy axes D, ``q_DC`` maps
chief axes C to D).

Filter state and dynamics
-------------------------
``x = [ρ (3, m, D axes), v (3, m/s, D axes), q_DC (4), ω (3, rad/s, D axes)]`` with the
12-dimensional error ``[δρ, δv, δθ, δω]`` (``q_DC = δq(δθ) ⊗ q̂_DC``), where ``ω`` is the
angular velocity of D relative to C and ``v = A(q_DC) ṙ_C`` is the rate of change of the
relative position seen in the chief's frame (``r_C = A(q_DC)ᵀ ρ``).  The coupled relative
kinematics are exact::

    ρ̇ = v − ω × ρ,     v̇ = −ω × v + A(q_DC) a_C,     q̇_DC = ½ ω ⊗ q_DC,     ω̇ = α

with the chief-frame relative acceleration ``a_C`` and angular acceleration ``α`` modelled as
white noise (``filter.process_noise``; the translational part grows with ``|ρ|`` for the
apparent acceleration of the chief's own unknown angular acceleration, see
:class:`RelativeKinematics`): a nearly-constant-velocity model in the chief's frame.
It fits proximity operations where the chief holds its attitude in LVLH and the deputy sits
near a Hill-frame equilibrium (the along-track offset of ``formation.range_m`` is one), over
arcs where the Hill-frame accelerations ``~ n² |ρ|`` are absorbed by the process noise.  The
translation–rotation coupling is the ``ω × ρ`` and ``ω × v`` terms and, in the measurement,
the rotation of the beacon and camera offsets.  With ``ω`` held over a step the propagation
is closed-form: ``R = exp(−[ω Δt ×])``, ``ρ⁺ = R (ρ + v Δt)``, ``v⁺ = R v``,
``q⁺ = δq(ω Δt) ⊗ q``; its error-state transition is::

    Φ = [[R, R Δt, 0, [ρ⁺×] Δt], [0, R, 0, [v⁺×] Δt], [0, 0, R, I Δt], [0, 0, 0, I]]

(first order in ``ω Δt``; checked against finite differences in the tests).

Measurement
-----------
Per visible beacon, the measured unit vector projected on the tangent plane of the predicted
one, ``z_i = T_i ỹ_i`` (``ẑ_i = T_i û_i = 0``) with ``R = σ² I₂`` (QUEST model); hidden
beacons contribute a zero row (no information).  A filter with ``model_offset: false``
predicts with a zero camera offset.

Filters
-------
* ``relnav-ekf`` — multiplicative EKF (Joseph update).
* ``relnav-gsof`` — Gauss second-order filter (Gelb 1974, sec. 6.3; :mod:`odad.filters.gsof`):
  the measurement Hessians add ``½ tr(G_k P)`` to the prediction and
  ``½ tr(G_k P G_l P)`` to the innovation covariance.  The dynamics are propagated to first
  order: their second-order terms are ``O(|δω| |δρ| Δt)``, negligible at one frame per second.
* ``relnav-ukf`` — multiplicative-quaternion UKF (USQUE, Crassidis & Markley 2003): sigma
  points of the error state with the attitude part as generalised Rodrigues parameters
  (``a``, ``f``), each turned into a quaternion ``δq(p) ⊗ q̂``, propagated through the exact
  kinematics, and brought back as GRPs relative to the propagated mean point.

Initialisation: the pose comes from the first frame's single-frame solution
(:func:`odad.analysis.pose_solver.solve_pose`, started from the closed-form
:func:`~odad.analysis.pose_solver.linear_pose` or, where that fails, from the nominal
geometry) with its covariance; velocity and angular velocity start at zero with the prior
``filter.initial_sigma``.  Where the first frame does not determine the pose (fewer than
three beacons seen, or the solver failed), the filter starts from the truth perturbed by a
wide prior (10 % of the range, 10°) and says so in ``runs.parquet`` (``init_from_snapshot``).

The frames at the output times (every ``campaign.output_step_s``) also feed the single-frame
solver (warm-started from its previous solution): the *snapshot* estimator whose Monte-Carlo
RMS is compared with the CRLB (``snapshot_*`` columns; ``snapshot_frames`` counts the frames
in the steady-state window where it converged to an observable pose).  Because the geometry
drifts during a run (both attitudes move freely), the bound it is compared with is the CRLB
of each of those frames at its true pose, averaged as a mean-square over the frames
(``snapshot_crlb_*``); :func:`crlb_columns` gives the bound of the nominal initial geometry.

Divergence: a non-finite state or covariance, or a position error above half the range.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from odad.analysis.errors import ChunkOutput, ErrorGroup, ErrorRecorder, nees
from odad.analysis.fisher import crlb, pose_fisher_information
from odad.analysis.pose_solver import linear_pose, solve_pose
from odad.dynamics.attitude import gravity_gradient_torque
from odad.dynamics.elements import rtn_matrix
from odad.dynamics.gravity import ZonalGravity
from odad.dynamics.orbit import OrbitDynamics
from odad.dynamics.principal_body import PrincipalAxisRigidBody
from odad.dynamics.quaternion import (
    attitude_error_vector,
    dcm_to_quat,
    grp_from_quat,
    quat_conjugate,
    quat_from_grp,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
    quat_rotate,
    quat_to_dcm,
    skew,
)
from odad.dynamics.vec3 import cross, dot
from odad.filters.base import GaussianState
from odad.filters.ekf import ExtendedKalmanFilter, gain_and_nis
from odad.filters.gsof import GaussSecondOrderFilter
from odad.filters.linalg import symmetrize
from odad.filters.sigma_points import MerweScaledSigmaPoints
from odad.rng import TrialStreams
from odad.sensors.beacon_camera import BeaconCamera, tangent_basis

__all__ = [
    "RelNavConfig",
    "RelativeKinematics",
    "LineOfSightFrame",
    "RelativeNavigation",
    "facing_quaternions",
    "relative_state_add",
]

DEG = math.pi / 180.0
GROUPS = (
    ErrorGroup("pos", "m", ("x", "y", "z")),
    ErrorGroup("vel", "m_s", ("x", "y", "z")),
    ErrorGroup("att", "deg", ("x", "y", "z"), 1.0 / DEG),
    ErrorGroup("rate", "deg_s", ("x", "y", "z"), 1.0 / DEG),
)
FALLBACK_POS_FRACTION = 0.1  # prior 1σ of the fallback initialisation, fraction of the range
FALLBACK_ATT = 10.0 * DEG
SNAPSHOT_TOL = 1e-6  # Gauss-Newton decrement [chi-square units] that ends the single-frame solve


@dataclass(frozen=True)
class RelNavConfig:
    """A relative-navigation campaign in SI units (built from the scenario by
    :func:`odad.campaign.build.relnav_config`)."""

    duration_s: float
    step_s: float
    chief_x0: tuple[float, ...]  # ECI [m, m/s]
    hill_position_m: tuple[float, float, float]  # deputy relative to chief, Hill axes
    hill_velocity_m_s: tuple[float, float, float]
    zonals: int
    chief_inertia: tuple[float, float, float]
    deputy_inertia: tuple[float, float, float]
    chief_att_dispersion: float  # rad
    chief_rate_dispersion: float  # rad/s
    deputy_att_dispersion: float
    deputy_rate_dispersion: float
    beacons: tuple[tuple[float, float, float], ...]  # chief axes [m]
    camera_offset_m: tuple[float, float, float]
    boresight: tuple[float, float, float]
    fov_half_angle: float  # rad
    noise_rad: float
    filter_kind: str  # relnav-ekf | relnav-gsof | relnav-ukf
    model_offset: bool
    accel_psd: float  # (m/s²)²/Hz
    angular_accel_psd: float  # (rad/s²)²/Hz
    chief_angular_accel_psd: float  # (rad/s²)²/Hz, apparent acceleration ∝ |ρ|
    P0_vel_sigma: float
    P0_rate_sigma: float
    ukf_alpha: float = 1.0
    ukf_beta: float = 2.0
    ukf_kappa: float = 0.0
    grp_a: float = 1.0
    grp_f: float | None = None
    output_step_s: float = 10.0
    ss_start_s: float = 0.0
    seed: int = 0

    @property
    def range_m(self) -> float:
        return float(np.linalg.norm(self.hill_position_m))


# ---------------------------------------------------------------------- geometry


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.sqrt(dot(v, v))[..., None]


def facing_quaternions(x_chief: np.ndarray, x_deputy: np.ndarray):
    """``(q_CI, w_C, q_DI, w_D)``: both satellites facing each other (body +z toward the
    other, body x as close to the chief's radial direction as that allows), rotating with the
    chief's LVLH frame at ``ω = r × v / |r|²`` (body axes).  ECI states ``(B, 6)`` [m, m/s]."""
    r = x_chief[:, :3]
    w_lvlh = cross(r, x_chief[:, 3:]) / dot(r, r)[:, None]
    radial = _unit(r)
    normal = _unit(w_lvlh)

    def frame(z):
        x = radial - dot(radial, z)[:, None] * z
        small = dot(x, x) < 1e-12
        x = np.where(small[:, None], normal - dot(normal, z)[:, None] * z, x)
        x = _unit(x)
        y = cross(z, x)
        A = np.stack([x, y, z], axis=1)  # rows: body axes in ECI → A_BI
        q = quat_normalize(dcm_to_quat(A))
        return q, quat_rotate(q, w_lvlh)

    toward_deputy = _unit(x_deputy[:, :3] - r)
    qC, wC = frame(toward_deputy)
    qD, wD = frame(-toward_deputy)
    return qC, wC, qD, wD


def relative_truth(xc, xd, qC, wC, qD, wD):
    """True ``(ρ, v, q_DC, ω)`` (filter-state conventions, module docstring) from the absolute
    states: ``ρ = A_DI (r_c − r_d)``, ``q_DC = q_DI ⊗ q_CI*``, ``ω = ω_D − A_DC ω_C`` and
    ``v = A_DI (v_c − v_d) − (A_DC ω_C) × ρ``."""
    q_DC = quat_multiply(qD, quat_conjugate(qC))
    rho = quat_rotate(qD, xc[:, :3] - xd[:, :3])
    wC_D = quat_rotate(q_DC, wC)
    v = quat_rotate(qD, xc[:, 3:] - xd[:, 3:]) - cross(wC_D, rho)
    return rho, v, quat_normalize(q_DC), wD - wC_D


def range_split(rho: np.ndarray, e: np.ndarray, C: np.ndarray | None = None):
    """Split position errors ``e`` ``(B, 3)`` (and covariances ``C`` ``(B, 3, 3)``) into the part
    along the line of sight ``ρ̂`` and the lateral part ⊥ it: returns ``(e_along², e_lateral²)``
    and, with ``C``, ``(ρ̂ᵀ C ρ̂, tr C − ρ̂ᵀ C ρ̂)`` — squared, so they sum over frames."""
    u = _unit(rho)
    along = dot(e, u)
    out = (along * along, dot(e, e) - along * along)
    if C is None:
        return out
    Cu = np.sum(C * u[:, None, :], axis=-1)
    ca = dot(u, Cu)
    return out, (ca, np.trace(C, axis1=1, axis2=2) - ca)


# ---------------------------------------------------------------------- models


def relative_state_add(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Apply a 12-dim error ``[δρ, δv, δθ, δω]`` to 13-dim states ``[ρ, v, q, ω]``
    (``q ← δq(δθ) ⊗ q``)."""
    out = np.empty(x.shape)
    out[..., :6] = x[..., :6] + dx[..., :6]
    out[..., 6:10] = quat_normalize(quat_multiply(quat_from_rotvec(dx[..., 6:9]), x[..., 6:10]))
    out[..., 10:] = x[..., 10:] + dx[..., 9:]
    return out


class RelativeKinematics:
    """Nearly-constant-velocity coupled relative kinematics (module docstring); 13-dim state,
    12-dim error.

    Process noise: white relative acceleration in the chief frame of PSD
    ``accel_psd + chief_angular_accel_psd · |ρ|²`` [(m/s²)²/Hz] — the second term is the
    apparent acceleration ``α_C × r`` that the chief's own, unmodelled angular acceleration
    ``α_C`` (gravity gradient, disturbances) induces in its rotating frame, which grows with
    the lever arm ``|ρ|`` — and white relative angular acceleration of PSD
    ``angular_accel_psd`` [(rad/s²)²/Hz].  Each enters through the standard discrete
    white-noise-acceleration blocks (``q Δt³/3``, ``q Δt²/2``, ``q Δt``).
    """

    def __init__(self, accel_psd: float, angular_accel_psd: float, chief_angular_accel_psd: float = 0.0):
        self.accel_psd, self.angular_accel_psd = float(accel_psd), float(angular_accel_psd)
        self.chief_angular_accel_psd = float(chief_angular_accel_psd)

    def propagate(self, x: np.ndarray, t: float, dt: float) -> np.ndarray:
        w = x[..., 10:]
        dq = quat_from_rotvec(w * dt)
        out = np.empty(x.shape)
        out[..., :3] = quat_rotate(dq, x[..., :3] + x[..., 3:6] * dt)
        out[..., 3:6] = quat_rotate(dq, x[..., 3:6])
        out[..., 6:10] = quat_normalize(quat_multiply(dq, x[..., 6:10]))
        out[..., 10:] = w
        return out

    def propagate_with_stm(self, x: np.ndarray, t: float, dt: float):
        x1 = self.propagate(x, t, dt)
        R = quat_to_dcm(quat_from_rotvec(x[..., 10:] * dt))
        Phi = np.zeros(x.shape[:-1] + (12, 12))
        eye = np.eye(3)
        Phi[..., 0:3, 0:3] = R
        Phi[..., 0:3, 3:6] = R * dt
        Phi[..., 0:3, 9:12] = skew(x1[..., :3]) * dt
        Phi[..., 3:6, 3:6] = R
        Phi[..., 3:6, 9:12] = skew(x1[..., 3:6]) * dt
        Phi[..., 6:9, 6:9] = R
        Phi[..., 6:9, 9:12] = eye * dt
        Phi[..., 9:12, 9:12] = eye
        return x1, Phi

    def process_noise(self, x: np.ndarray, t: float, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        q_a = self.accel_psd + self.chief_angular_accel_psd * dot(x[..., :3], x[..., :3])
        Q = np.zeros(x.shape[:-1] + (12, 12))
        c3, c2, c1 = dt**3 / 3.0, dt**2 / 2.0, dt
        for a in range(3):
            Q[..., a, a] = c3 * q_a
            Q[..., a, 3 + a] = Q[..., 3 + a, a] = c2 * q_a
            Q[..., 3 + a, 3 + a] = c1 * q_a
            q = self.angular_accel_psd
            Q[..., 6 + a, 6 + a] = c3 * q
            Q[..., 6 + a, 9 + a] = Q[..., 9 + a, 6 + a] = c2 * q
            Q[..., 9 + a, 9 + a] = c1 * q
        return Q


class LineOfSightFrame:
    """Measurement model of one camera frame for the 13-dim relative state.

    ``y`` ``(B, N, 3)`` measured unit vectors (camera axes), ``mask`` ``(B, N)`` seen.  The
    tangent bases ``T`` are fixed at the prior mean (:meth:`linearise_at`), so ``z = T ỹ``
    (``(B, 2N)``), and every prediction ``T u(x)`` uses the same bases.
    """

    def __init__(self, camera: BeaconCamera, beacons: np.ndarray, y: np.ndarray, mask: np.ndarray):
        self.camera, self.beacons = camera, np.asarray(beacons, dtype=float)
        self.y, self.mask = y, mask
        self.T = None

    def linearise_at(self, x: np.ndarray) -> np.ndarray:
        """Fix the tangent bases at the states ``x`` ``(B, 13)``; returns ``z`` ``(B, 2N)``."""
        u = self.camera.predict(x[:, :3], x[:, 6:10], self.beacons)
        self.T = tangent_basis(u)  # (B, N, 2, 3)
        return self._project(self.y) * self._m2()

    def _m2(self) -> np.ndarray:
        return np.repeat(self.mask.astype(float), 2, axis=-1)

    def _project(self, u: np.ndarray) -> np.ndarray:
        """``T u`` for ``u`` ``(B, [L,] N, 3)`` → ``(B, [L,] 2N)``."""
        T = self.T if u.ndim == 3 else self.T[:, None]
        z = np.sum(T * u[..., None, :], axis=-1)  # (..., N, 2)
        return z.reshape(z.shape[:-2] + (-1,))

    def _embed(self, H6: np.ndarray) -> np.ndarray:
        """``(..., m, 6)`` pose Jacobian → ``(..., m, 12)`` error-state Jacobian."""
        H = np.zeros(H6.shape[:-1] + (12,))
        H[..., 0:3] = H6[..., 0:3]
        H[..., 6:9] = H6[..., 3:6]
        return H

    def predict_and_jacobian(self, x: np.ndarray, t: float):
        u, H = self.camera.predict_and_jacobian(x[:, :3], x[:, 6:10], self.beacons)
        TH = np.sum(self.T[..., :, :, None] * H[..., None, :, :], axis=-2)  # (B, N, 2, 6)
        B, N = u.shape[:2]
        m2 = self._m2()
        zhat = self._project(u) * m2
        return zhat, self._embed(TH.reshape(B, 2 * N, 6)) * m2[..., None]

    def predict_jacobian_hessian(self, x: np.ndarray, t: float):
        u, H, G = self.camera.predict_jacobian_hessian(x[:, :3], x[:, 6:10], self.beacons)
        B, N = u.shape[:2]
        m2 = self._m2()
        TH = np.sum(self.T[..., :, :, None] * H[..., None, :, :], axis=-2).reshape(B, 2 * N, 6)
        TG = np.sum(self.T[..., :, :, None, None] * G[..., None, :, :, :], axis=-3).reshape(B, 2 * N, 6, 6)
        G12 = np.zeros((B, 2 * N, 12, 12))
        idx = np.r_[0:3, 6:9]
        G12[:, :, idx[:, None], idx[None, :]] = TG
        return self._project(u) * m2, self._embed(TH) * m2[..., None], G12 * m2[..., None, None]

    def predict_points(self, X: np.ndarray) -> np.ndarray:
        """Predictions ``(B, L, 2N)`` for sigma-point states ``X`` ``(B, L, 13)``."""
        u = self.camera.predict(X[..., :3], X[..., 6:10], self.beacons[None] if self.beacons.ndim == 2 else
                                self.beacons[:, None])
        return self._project(u) * self._m2()[:, None, :]

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.eye(2 * self.beacons.shape[-2]) * self.camera.noise_rad**2


# ---------------------------------------------------------------------- USQUE


def _weighted_mean(w: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``Σ_l w_l X[:, l]`` ``(B, n)`` as one stacked product per trial (batch-invariant)."""
    return (w[None, None, :] @ X)[:, 0, :]


def _weighted_outer(w: np.ndarray, A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """``Σ_l w_l A[:, l] C[:, l]ᵀ`` ``(B, n, m)``, one stacked product per trial."""
    return np.swapaxes(A * w[None, :, None], 1, 2) @ C


class RelativeUSQUE:
    """Multiplicative-quaternion UKF (USQUE; Crassidis & Markley 2003) over the 12-dim error
    ``[δρ, δv, δp, δω]`` with ``δp`` the generalised Rodrigues parameters (``a``, ``f``) of
    the attitude error; the mean attitude error is reset to zero after each step."""

    def __init__(self, alpha: float, beta: float, kappa: float, a: float, f: float | None):
        self.sp = MerweScaledSigmaPoints(12, alpha, beta, kappa)
        self.a, self.f = a, f
        self.ok = None

    def _points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        """13-dim sigma-point states ``(B, 25, 13)`` around ``x`` with error covariance ``P``."""
        E, self.ok = self.sp.points(np.zeros(x.shape[:-1] + (12,)), P)
        X = np.empty(E.shape[:-1] + (13,))
        X[..., :6] = x[:, None, :6] + E[..., :6]
        dq = quat_from_grp(E[..., 6:9], self.a, self.f)
        X[..., 6:10] = quat_normalize(quat_multiply(dq, x[:, None, 6:10]))
        X[..., 10:] = x[:, None, 10:] + E[..., 9:]
        return X

    def _errors(self, X: np.ndarray) -> np.ndarray:
        """Error coordinates ``(B, L, 12)`` of points relative to point 0 (its GRPs are 0)."""
        E = np.empty(X.shape[:-1] + (12,))
        E[..., :6] = X[..., :6] - X[:, :1, :6]
        dq = quat_multiply(X[..., 6:10], quat_conjugate(X[:, :1, 6:10]))
        dq = np.where(dq[..., 3:4] < 0.0, -dq, dq)
        E[..., 6:9] = grp_from_quat(dq, self.a, self.f)
        E[..., 9:] = X[..., 10:] - X[:, :1, 10:]
        return E

    def _mean_state(self, X: np.ndarray, e_mean: np.ndarray) -> np.ndarray:
        x = np.empty(X.shape[:1] + (13,))
        x[:, :6] = X[:, 0, :6] + e_mean[:, :6]
        dq = quat_from_grp(e_mean[:, 6:9], self.a, self.f)
        x[:, 6:10] = quat_normalize(quat_multiply(dq, X[:, 0, 6:10]))
        x[:, 10:] = X[:, 0, 10:] + e_mean[:, 9:]
        return x

    def predict(self, s: GaussianState, model: RelativeKinematics, t: float, dt: float) -> GaussianState:
        X = self._points(s.x, s.P)
        B, L, _ = X.shape
        X1 = model.propagate(X.reshape(B * L, 13), t, dt).reshape(B, L, 13)
        E = self._errors(X1)
        e_mean = _weighted_mean(self.sp.Wm, E)
        D = E - e_mean[:, None, :]
        P = _weighted_outer(self.sp.Wc, D, D) + model.process_noise(s.x, t, dt)
        return GaussianState(self._mean_state(X1, e_mean), symmetrize(P))

    def update(self, s: GaussianState, z: np.ndarray, model: LineOfSightFrame, t: float):
        X = self._points(s.x, s.P)
        Z = model.predict_points(X)
        zhat = _weighted_mean(self.sp.Wm, Z)
        DZ = Z - zhat[:, None, :]
        E = self._errors(X)
        Wc = self.sp.Wc
        R = model.noise_covariance(s.x, t)
        S = symmetrize(_weighted_outer(Wc, DZ, DZ) + R)
        Pxz = _weighted_outer(Wc, E, DZ)
        y = z - zhat
        K, nis = gain_and_nis(Pxz, S, y)
        dx = np.einsum("...ij,...j->...i", K, y)
        P = symmetrize(s.P - K @ S @ np.swapaxes(K, -1, -2))
        x = np.empty(s.x.shape)
        x[:, :6] = s.x[:, :6] + dx[:, :6]
        dq = quat_from_grp(dx[:, 6:9], self.a, self.f)
        x[:, 6:10] = quat_normalize(quat_multiply(dq, s.x[:, 6:10]))
        x[:, 10:] = s.x[:, 10:] + dx[:, 9:]
        return GaussianState(x, P), nis


# ---------------------------------------------------------------------- campaign


class RelativeNavigation:
    """Batched relative-navigation campaign of one filter (module docstring)."""

    groups = GROUPS

    def __init__(self, cfg: RelNavConfig):
        self.cfg = cfg
        self.truth_orbit = OrbitDynamics(ZonalGravity(cfg.zonals))
        self.chief_body = PrincipalAxisRigidBody(cfg.chief_inertia)
        self.deputy_body = PrincipalAxisRigidBody(cfg.deputy_inertia)
        self.beacons = np.asarray(cfg.beacons, dtype=float)
        self.normals = np.broadcast_to(np.array([0.0, 0.0, 1.0]), self.beacons.shape).copy()
        self.camera = BeaconCamera(cfg.noise_rad, cfg.fov_half_angle, cfg.boresight, cfg.camera_offset_m)
        offset = cfg.camera_offset_m if cfg.model_offset else (0.0, 0.0, 0.0)
        self.filter_camera = BeaconCamera(cfg.noise_rad, cfg.fov_half_angle, cfg.boresight, offset)
        self.process = RelativeKinematics(cfg.accel_psd, cfg.angular_accel_psd, cfg.chief_angular_accel_psd)
        kind = cfg.filter_kind
        if kind == "relnav-ekf":
            self.filter = ExtendedKalmanFilter(state_add=relative_state_add)
        elif kind == "relnav-gsof":
            self.filter = GaussSecondOrderFilter(state_add=relative_state_add)
        elif kind == "relnav-ukf":
            self.filter = RelativeUSQUE(cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa, cfg.grp_a, cfg.grp_f)
        else:
            raise ValueError(f"unknown relative-navigation filter {kind!r}")
        self.n_steps = int(round(cfg.duration_s / cfg.step_s))
        self.out_every = max(1, int(round(cfg.output_step_s / cfg.step_s)))

    def output_times(self) -> np.ndarray:
        return np.arange(0, self.n_steps + 1, self.out_every) * self.cfg.step_s

    # -------------------------------------------------------------- truth
    def _initial_truth(self, streams: TrialStreams | None, B: int):
        """Absolute initial states (ECI) and attitudes of chief and deputy; ``streams=None``:
        the nominal, undispersed geometry."""
        c = self.cfg
        xc = np.broadcast_to(np.asarray(c.chief_x0, dtype=float), (B, 6)).copy()
        M = rtn_matrix(xc)  # ECI → Hill (radial, along-track, normal)
        p_H = np.broadcast_to(np.asarray(c.hill_position_m, dtype=float), (B, 3))
        v_H = np.broadcast_to(np.asarray(c.hill_velocity_m_s, dtype=float), (B, 3))
        MT = np.swapaxes(M, 1, 2)
        p_I = np.sum(MT * p_H[:, None, :], axis=-1)
        w_lvlh = cross(xc[:, :3], xc[:, 3:]) / dot(xc[:, :3], xc[:, :3])[:, None]
        v_I = np.sum(MT * v_H[:, None, :], axis=-1) + cross(w_lvlh, p_I)
        xd = xc + np.concatenate([p_I, v_I], axis=1)
        qC, wC, qD, wD = facing_quaternions(xc, xd)
        disp = [
            ("formation.chief.attitude", c.chief_att_dispersion, c.chief_rate_dispersion),
            ("formation.deputy.attitude", c.deputy_att_dispersion, c.deputy_rate_dispersion),
        ]
        out = []
        for (name, sa, sr), (q, w) in zip(disp, ((qC, wC), (qD, wD)), strict=True):
            if streams is None:
                out += [q, w]
                continue
            q = quat_normalize(quat_multiply(quat_from_rotvec(streams.normal(name, (3,)) * sa), q))
            w = w + streams.normal(name + ".rate", (3,)) * sr
            out += [q, w]
        return xc, xd, *out

    def _step_truth(self, xc, xd, qC, wC, qD, wD, dt):
        tC = gravity_gradient_torque(xc[:, :3], qC, np.diag(self.cfg.chief_inertia))
        tD = gravity_gradient_torque(xd[:, :3], qD, np.diag(self.cfg.deputy_inertia))
        qC, wC = self.chief_body.step(qC, wC, dt, tC)
        qD, wD = self.deputy_body.step(qD, wD, dt, tD)
        return self.truth_orbit.step(xc, dt), self.truth_orbit.step(xd, dt), qC, wC, qD, wD

    def nominal_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(ρ (1, 3), q_DC (1, 4))`` of the undispersed initial geometry."""
        rho, _, q, _ = relative_truth(*self._initial_truth(None, 1))
        return rho, q

    # -------------------------------------------------------------- snapshot
    def _snapshot(self, y, mask, rho0, q0):
        """Single-frame ML pose from ``y``; the start is ``(rho0, q0)`` where given (finite),
        else the closed-form linear pose, else the nominal geometry."""
        have = np.all(np.isfinite(rho0), axis=-1)
        if have.all():
            sol = solve_pose(self.filter_camera, y, self.beacons, rho0, q0, mask, tol=SNAPSHOT_TOL)
            return sol, sol.converged & sol.observable
        rho_l, q_l, ok_l = linear_pose(self.filter_camera, y, self.beacons, mask)
        rho_s = np.where(have[:, None], rho0, np.where(ok_l[:, None], rho_l, self._rho_nominal))
        q_s = np.where(have[:, None], q0, np.where(ok_l[:, None], q_l, self._q_nominal))
        sol = solve_pose(self.filter_camera, y, self.beacons, rho_s, q_s, mask, tol=SNAPSHOT_TOL)
        good = sol.converged & sol.observable
        return sol, good

    # -------------------------------------------------------------- run
    def run(self, trials: np.ndarray, progress: Callable[[int], None] | None = None,
            step_hook=None) -> ChunkOutput:
        c = self.cfg
        cpu0 = time.process_time()
        trials = np.asarray(trials, dtype=np.int64)
        B = len(trials)
        dt = c.step_s
        streams = TrialStreams(c.seed, trials)
        N = len(self.beacons)
        cam_noise = streams.normal_stream("vision.camera", 3 * N)

        xc, xd, qC, wC, qD, wD = self._initial_truth(streams, B)
        rho_t, v_t, q_t, w_t = relative_truth(xc, xd, qC, wC, qD, wD)
        self._rho_nominal, self._q_nominal = self.nominal_pose()

        def frame():
            y, seen = self.camera.measure(rho_t, q_t, self.beacons, cam_noise.next().reshape(B, N, 3),
                                          self.normals)
            return y, seen

        # --- initialisation from the first frame
        y, seen = frame()
        nan3 = np.full((B, 3), np.nan)
        sol, good = self._snapshot(y, seen, nan3, np.full((B, 4), np.nan))
        snap_rho, snap_q = np.where(good[:, None], sol.rho, np.nan), np.where(good[:, None], sol.q_DC, np.nan)
        init_good = good.copy()
        rng_m = c.range_m
        fb = np.array([FALLBACK_POS_FRACTION * rng_m] * 3 + [FALLBACK_ATT] * 3)
        e0 = streams.normal("initial_error.fallback", (6,)) * fb
        x = np.zeros((B, 13))
        x[:, :3] = np.where(good[:, None], sol.rho, rho_t + e0[:, :3])
        x[:, 6:10] = np.where(good[:, None], sol.q_DC,
                              quat_multiply(quat_from_rotvec(e0[:, 3:]), q_t))
        P = np.zeros((B, 12, 12))
        cov = np.where(good[:, None, None], sol.covariance, np.diag(fb**2))
        idx = np.r_[0:3, 6:9]
        P[:, idx[:, None], idx[None, :]] = cov
        P[:, 3:6, 3:6] = np.eye(3) * c.P0_vel_sigma**2
        P[:, 9:12, 9:12] = np.eye(3) * c.P0_rate_sigma**2
        P = symmetrize(P)
        state = GaussianState(x, P)
        P0_fallback = P.copy()

        t_out = self.output_times()
        rec = ErrorRecorder(B, len(t_out), self.groups, c.ss_start_s)
        axes_sumsq = {g: np.zeros((B, 3)) for g in ("pos", "att")}
        snap_sumsq = {g: np.zeros(B) for g in ("pos", "att")}
        snap_split = np.zeros((B, 2))  # along the line of sight, lateral (sum of squares)
        bound_sum = {"pos": np.zeros(B), "att": np.zeros(B), "split": np.zeros((B, 2))}
        bound_n = np.zeros(B)
        snap_n = np.zeros(B)
        ss_count = 0
        nis_sum, nis_n = np.zeros(B), np.zeros(B)
        self._record(rec, 0, state, rho_t, v_t, q_t, w_t)
        j = 1
        for k in range(1, self.n_steps + 1):
            t = k * dt
            xc, xd, qC, wC, qD, wD = self._step_truth(xc, xd, qC, wC, qD, wD, dt)
            rho_t, v_t, q_t, w_t = relative_truth(xc, xd, qC, wC, qD, wD)
            state = self.filter.predict(state, self.process, t - dt, dt)
            y, seen = frame()
            meas = LineOfSightFrame(self.filter_camera, self.beacons, y, seen)
            z = meas.linearise_at(state.x)
            if isinstance(self.filter, RelativeUSQUE):
                state, nis = self.filter.update(state, z, meas, t)
            else:
                state, inn = self.filter.update(state, z, meas, t)
                nis = inn.nis
            # --- snapshot estimator on the same frame, at the output times (warm start from
            # its last solution)
            snap_now = k % self.out_every == 0
            if snap_now:
                sol, good = self._snapshot(y, seen, snap_rho, snap_q)
                snap_rho = np.where(good[:, None], sol.rho, np.nan)
                snap_q = np.where(good[:, None], sol.q_DC, np.nan)
            # --- errors, divergence
            e_pos = state.x[:, :3] - rho_t
            e_att = attitude_error_vector(q_t, state.x[:, 6:10])
            bad_num = ~(np.all(np.isfinite(state.x), 1) & np.all(np.isfinite(state.P), (1, 2)))
            bad_err = ~bad_num & (dot(e_pos, e_pos) > (0.5 * rng_m) ** 2)
            newly = rec.mark_diverged(bad_num, t, "nan") | rec.mark_diverged(bad_err, t, "error_bound")
            if newly.any():
                reset = np.concatenate([rho_t, v_t, q_t, w_t], axis=1)
                state.x[newly], state.P[newly] = reset[newly], P0_fallback[newly]
                e_pos[newly], e_att[newly] = 0.0, 0.0
            e_vel, e_rate = state.x[:, 3:6] - v_t, state.x[:, 10:] - w_t
            rec.accumulate(t, {"pos": dot(e_pos, e_pos), "vel": dot(e_vel, e_vel),
                               "att": dot(e_att, e_att), "rate": dot(e_rate, e_rate)})
            if t >= c.ss_start_s - 1e-9:
                ss_count += 1
                axes_sumsq["pos"] += e_pos**2
                axes_sumsq["att"] += e_att**2
                ok = np.isfinite(nis)
                nis_sum[ok] += nis[ok]
                nis_n += ok
            if snap_now and t >= c.ss_start_s - 1e-9:
                sp = snap_rho - rho_t
                sa = attitude_error_vector(q_t, np.where(good[:, None], snap_q, q_t))
                snap_sumsq["pos"] += np.where(good, dot(sp, sp), 0.0)
                ea2, el2 = range_split(rho_t, np.where(good[:, None], sp, 0.0))
                snap_split += np.stack([ea2, el2], axis=1)
                # the single-frame CRLB of this very frame (true pose, true offset, what was seen)
                J = pose_fisher_information(rho_t, q_t, self.beacons, c.noise_rad, c.camera_offset_m, seen)
                bnd = crlb(J)
                obs = bnd.observable
                dg = np.diagonal(bnd.covariance, axis1=1, axis2=2)
                bound_sum["pos"] += np.where(obs, bnd.trace_position_m2, 0.0)
                bound_sum["att"] += np.where(obs, bnd.trace_attitude_rad2, 0.0)
                _, (ca, cl) = range_split(rho_t, np.zeros((B, 3)), np.where(obs[:, None, None],
                                                                            bnd.covariance[:, :3, :3], 0.0))
                bound_sum["split"] += np.stack([ca, cl], axis=1)
                bound_n += obs
                snap_sumsq["att"] += np.where(good, dot(sa, sa), 0.0)
                snap_n += good
            if step_hook is not None:
                step_hook(k, t, (rho_t, v_t, q_t, w_t), state, None)
            if k % self.out_every == 0:
                self._record(rec, j, state, rho_t, v_t, q_t, w_t)
                j += 1
            if progress is not None and k % 200 == 0:
                progress(200)
        if progress is not None:
            progress(self.n_steps % 200)

        e_pos = state.x[:, :3] - rho_t
        e_att = attitude_error_vector(q_t, state.x[:, 6:10])
        rec.set_final({"pos": np.linalg.norm(e_pos, axis=1),
                       "vel": np.linalg.norm(state.x[:, 3:6] - v_t, axis=1),
                       "att": np.linalg.norm(e_att, axis=1),
                       "rate": np.linalg.norm(state.x[:, 10:] - w_t, axis=1)})
        units = {g.name: g.unit for g in self.groups}
        runs = rec.runs_columns({g: f"{g}_rms_{u}" for g, u in units.items()},
                                {g: f"{g}_final_{u}" for g, u in units.items()})
        n = max(ss_count, 1)
        dg = rec.diverged
        for a, ax in enumerate("xyz"):
            runs[f"pos_{ax}_rms_m"] = np.where(dg, np.nan, np.sqrt(axes_sumsq["pos"][:, a] / n))
            runs[f"att_{ax}_rms_deg"] = np.where(dg, np.nan, np.sqrt(axes_sumsq["att"][:, a] / n) / DEG)
        with np.errstate(invalid="ignore", divide="ignore"):
            runs["snapshot_pos_rms_m"] = np.sqrt(snap_sumsq["pos"] / snap_n)
            runs["snapshot_att_rms_deg"] = np.sqrt(snap_sumsq["att"] / snap_n) / DEG
            # along the true line of sight and lateral (per lateral axis: the 2-D RSS / √2)
            runs["snapshot_pos_along_rms_m"] = np.sqrt(snap_split[:, 0] / snap_n)
            runs["snapshot_pos_lateral_rms_m"] = np.sqrt(snap_split[:, 1] / (2.0 * snap_n))
            # the bound the snapshot RMS is compared with: √(mean over the same frames of the
            # CRLB trace) at the true geometry of each frame (NaN where no frame was observable)
            runs["snapshot_crlb_pos_m"] = np.sqrt(bound_sum["pos"] / bound_n)
            runs["snapshot_crlb_att_deg"] = np.sqrt(bound_sum["att"] / bound_n) / DEG
            runs["snapshot_crlb_pos_along_m"] = np.sqrt(bound_sum["split"][:, 0] / bound_n)
            runs["snapshot_crlb_pos_lateral_m"] = np.sqrt(bound_sum["split"][:, 1] / (2.0 * bound_n))
            runs["nis_mean"] = np.where(dg, np.nan, nis_sum / nis_n)
        runs["snapshot_frames"] = snap_n.astype(np.int64)
        runs["init_from_snapshot"] = init_good
        runs["cpu_s"] = np.full(B, (time.process_time() - cpu0) / B)
        return ChunkOutput(trials, runs, t_out, rec.series, self.groups, 12, self.n_steps)

    def _record(self, rec, j, state, rho_t, v_t, q_t, w_t):
        x, P = state.x, state.P
        e = np.concatenate([x[:, :3] - rho_t, x[:, 3:6] - v_t, attitude_error_vector(q_t, x[:, 6:10]),
                            x[:, 10:] - w_t], axis=1)
        ne, _ = nees(e, P)
        sig = np.sqrt(np.clip(np.diagonal(P, axis1=1, axis2=2), 0.0, None))
        rec.record(
            j, 0.0 if j == 0 else j * self.out_every * self.cfg.step_s,
            {"pos": e[:, :3], "vel": e[:, 3:6], "att": e[:, 6:9], "rate": e[:, 9:]},
            {"pos": sig[:, :3], "vel": sig[:, 3:6], "att": sig[:, 6:9], "rate": sig[:, 9:]},
            np.where(rec.diverged, np.nan, ne),
        )


def crlb_columns(cfg: RelNavConfig) -> dict[str, float]:
    """Single-frame CRLB at the nominal geometry: ``crlb_pos_m`` (√trace, m),
    ``crlb_att_deg`` (√trace, deg), per-axis ``crlb_pos_{x,y,z}_m`` (deputy axes), along the
    line of sight ``crlb_pos_along_m`` and per lateral axis ``crlb_pos_lateral_m``, and
    ``observable``;
    ``inf`` where the frame does not determine the pose."""
    est = RelativeNavigation(cfg)
    rho, q = est.nominal_pose()
    seen = est.camera.visible(rho, q, est.beacons, est.normals)
    J = pose_fisher_information(rho, q, est.beacons, cfg.noise_rad, cfg.camera_offset_m, seen)
    b = crlb(J)
    out = {
        "crlb_pos_m": float(b.position_rss_m[0]),
        "crlb_att_deg": float(b.attitude_rss_deg[0]),
        "observable": bool(b.observable[0]),
        "beacons_visible": int(seen.sum()),
    }
    for a, ax in enumerate("xyz"):
        out[f"crlb_pos_{ax}_m"] = float(b.sigma_position_m[0, a])
    if b.observable[0]:
        _, (ca, cl) = range_split(rho, np.zeros((1, 3)), b.covariance[:, :3, :3])
        out["crlb_pos_along_m"], out["crlb_pos_lateral_m"] = float(np.sqrt(ca[0])), float(np.sqrt(cl[0] / 2))
    else:
        out["crlb_pos_along_m"] = out["crlb_pos_lateral_m"] = math.inf
    return out
