r"""Both magnetometers failed: the two absolute orbits from the relative position alone (M15).

Two satellites, no absolute sensor left.  The question (issue 11): are the absolute orbits of
both -- 12 states ``x = [r_C, v_C, r_D, v_D]`` (ECI, m and m/s) -- recoverable from the
relative position ``ρ = r_D − r_C`` alone, and how well, how slowly?

The measurement (a choice, stated)
----------------------------------
``z = r_D − r_C + v``, **inertial (ECI) axes**, ``v ~ N(0, σ_ρ² I₃)``: the inertially
referenced relative position vector of Psiaki (AIAA 98-4560, 1998, "Autonomous orbit
determination for two spacecraft from relative position measurements"), whose batch filter
uses exactly this measurement with both spacecraft's orbit dynamics and predicts ≈ 1 m RMS
"for certain configurations".  Expressing ρ in ECI needs the attitude: the analysis and the
filter take it as **known** (Psiaki's assumption).  With both magnetometers failed the gyros
alone do not give it -- propagated gyro attitude has an unobservable constant offset from
the initial attitude error and drifts with the gyro bias -- so no attitude is estimated and
none is reported (``chief_att_rms_deg`` / ``deputy_att_rms_deg`` are NaN in ``runs.parquet``,
beside ``attitude_note`` saying why).  The relative position is taken from a **relative-position sensor** of
constant 1σ per axis (the world's ``relative_position`` sample, scenario
``formation.relative_position``), not derived from the beacon camera: the camera's range
accuracy falls as range² / beacon baseline (78 km at 10 km with the bundled 1 m tetrahedron),
so it cannot serve a separation study beyond a few hundred metres; at the bundled 20 m its
single-frame position accuracy is ~1 cm per axis, the default σ_ρ.

Why it is observable (and when not)
-----------------------------------
With ``ρ = r_D − r_C`` the relative dynamics are ``ρ̈ = g(r_C + ρ) − g(r_C)`` and their
linearisation in ``(δr_C, δρ)`` is

    δρ̈ = G(r_D) δρ + [G(r_D) − G(r_C)] δr_C,        G = ∂g/∂r  (the gravity gradient).

The measurement sees only ``δρ``; the absolute (common-mode) error ``δr_C`` reaches it only
through the **difference of the gravity gradients** at the two positions, to first order
``ΔG = (∂G/∂r · ρ)``, a tensor ∝ ``|ρ| μ / r⁴``.  For point-mass gravity
``G = μ/r³ (3 r̂r̂ᵀ − I)`` and

    ∂G/∂r · ρ = 3μ/r⁵ [ (r·ρ) I + ρ rᵀ + r ρᵀ − 5 (r·ρ) r rᵀ / r² ]

(checked in the tests against the model's STMs).  So: at zero separation the 12-state system
has exactly the rank of the 6 relative states (Φ_D = Φ_C and ``H Φ`` annihilates every common
mode); the information about the absolute states grows as ``|ρ|²`` (singular values ∝ ``|ρ|``
at small separations); and ``G`` depends on ``r`` both through its magnitude (semi-major axis:
the relative orbit's frequency) and its direction (the orbit plane and phase: the inertial
direction of ρ rotates with the chief's LVLH frame).  J2 adds gradients that are not
spherically symmetric (the latitude dependence of the relative dynamics) -- the difference it
makes is measured below, not assumed.  The separation below which the absolute orbits are not
observable *in practice* is where the window's data no longer improve on the a-priori 10 km /
10 m/s: the smallest σ-scaled singular value below 1 (``odad/report/figures/relonly.py``
measures it for the bundled sensor).

The observability problem
-------------------------
:class:`RelativeOnlyProblem` is an :class:`~odad.estimators.observability_models.ObservabilityProblem`
(so :mod:`odad.analysis.observability`'s sliding windows, σ-scaling and rank tolerance apply
unchanged): the model is the two orbits under a zonal gravity model (0/1 point mass, 2 J2,
4 J2–J4), RK4 with its exact STM (:meth:`~odad.dynamics.orbit.OrbitDynamics.step_with_stm`)
over one grid step (the measurement period); ``H = [−I, 0, I, 0]``, ``R = σ_ρ² I₃``; the
orbit states on the RTN axes of the chief at each window start (orthogonal, so the singular
values are those of the ECI states).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odad.dynamics.elements import rtn_matrix
from odad.dynamics.gravity import ZonalGravity
from odad.dynamics.orbit import OrbitDynamics
from odad.dynamics.relative_geometry import hill_initial_state, mean_motion
from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.linalg import symmetrize

from .base import ErrorGroup
from .observability_models import ObservabilityProblem, _n_steps
from .orbit_models import white_acceleration_q

__all__ = [
    "ATTITUDE_NOTE",
    "FormationRelativeOnlyFilter",
    "RelativeOnlyConfig",
    "RelativeOnlyProblem",
    "RelativePositionModel",
    "data_only_sigma",
    "deputy_state",
    "mean_motion",
    "point_mass_gradient_derivative",
    "separation_problem",
]

#: the relative measurement's Jacobian in absolute error coordinates [δr_C, δv_C, δr_D, δv_D]
H_REL = np.zeros((3, 12))
H_REL[:, 0:3], H_REL[:, 6:9] = -np.eye(3), np.eye(3)


def deputy_state(chief_x: np.ndarray, hill_position_m, hill_velocity_m_s) -> np.ndarray:
    """The deputy's ECI state ``(..., 6)`` [m, m/s] from the chief's ``(..., 6)`` and the Hill
    state (x radial, y along-track, z normal; velocity relative to the rotating frame), as
    :meth:`odad.simulation.formation.FormationWorld.initial_truth` places it."""
    xc = np.asarray(chief_x, dtype=float)
    MT = np.swapaxes(rtn_matrix(xc), -1, -2)
    p_I = MT @ np.asarray(hill_position_m, dtype=float)
    r, v = xc[..., :3], xc[..., 3:]
    w = np.cross(r, v) / np.sum(r * r, axis=-1, keepdims=True)
    v_I = MT @ np.asarray(hill_velocity_m_s, dtype=float) + np.cross(w, p_I)
    return xc + np.concatenate([p_I, v_I], axis=-1)


def point_mass_gradient_derivative(r: np.ndarray, rho: np.ndarray, mu: float) -> np.ndarray:
    """``∂G/∂r · ρ`` (…, 3, 3) [1/s²]: the first-order difference of the point-mass gravity
    gradient ``G = μ/r³ (3 r̂r̂ᵀ − I)`` between ``r + ρ`` and ``r`` (module docstring)."""
    r = np.asarray(r, dtype=float)
    rho = np.asarray(rho, dtype=float)
    rn2 = np.sum(r * r, axis=-1)[..., None, None]
    rr = np.sum(r * rho, axis=-1)[..., None, None]
    outer = rho[..., :, None] * r[..., None, :]
    return (3.0 * mu / rn2**2.5) * (rr * np.eye(3) + outer + np.swapaxes(outer, -1, -2)
                                     - 5.0 * rr * r[..., :, None] * r[..., None, :] / rn2)


class RelativePositionModel:
    """``h(x) = r_D − r_C`` (ECI, m) of the 12-element state ``[r_C, v_C, r_D, v_D]``; ``H`` in
    the filter's error coordinates ``T`` (default absolute: ``[−I, 0, I, 0]``), ``R = σ² I₃``."""

    def __init__(self, noise_m: float, T_inv: np.ndarray | None = None):
        self.R = np.eye(3) * float(noise_m) ** 2
        self.H = H_REL if T_inv is None else H_REL @ T_inv

    def predict(self, x: np.ndarray, t: float) -> np.ndarray:
        return x[..., 6:9] - x[..., 0:3]

    def predict_and_jacobian(self, x: np.ndarray, t: float):
        return self.predict(x, t), np.broadcast_to(self.H, x.shape[:-1] + self.H.shape)

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.R


def data_only_sigma(result, sigma: np.ndarray) -> np.ndarray:
    """The 1σ of each window-start state ``(J, n)`` [its unit] from the window's data alone
    (no prior: ``(OᵀO)⁻¹`` in σ-scaled coordinates, scaled back by ``sigma``), from an
    :class:`~odad.analysis.observability.Observability`; ``inf`` where rank-deficient."""
    s, V = result.singular_values, result.right_singular_vectors
    with np.errstate(divide="ignore"):
        inv = np.where(result.rank[..., None] == s.shape[-1], 1.0 / s**2, np.inf)
    var = np.einsum("...ij,...j,...ij->...i", V, inv, V, optimize=True)
    var = np.where(np.isnan(var), np.inf, var)  # 0 · inf of a component outside the null space
    return np.sqrt(var) * np.asarray(sigma, dtype=float)


class RelativeOnlyProblem(ObservabilityProblem):
    """Both absolute orbits from the relative position, ``x = [r_C, v_C, r_D, v_D]`` ECI
    (module docstring).

    ``chief_x0`` (6,) ECI [m, m/s]; the deputy from ``hill_position_m`` / ``hill_velocity_m_s``
    (:func:`deputy_state`); ``zonals`` the model's gravity (0 point mass, 2 J2, 4 J2–J4) and
    ``truth_zonals`` the nominal trajectory's (default the model's); ``sigma`` (12,) a-priori 1σ;
    ``noise_m`` σ_ρ per axis; ``grid_s`` the measurement period [s] (one RK4 step of the model);
    ``duration_s`` the span; ``rtn`` the orbit states on the chief's RTN axes of each window
    start."""

    kind = "formation-relative-only"

    def __init__(self, chief_x0, hill_position_m, hill_velocity_m_s, zonals: int, sigma, noise_m: float,
                 grid_s: float, duration_s: float, rtn: bool = True, truth_zonals: int | None = None):
        self.grid = float(grid_s)
        K = _n_steps(duration_s, self.grid)
        self.t_s = np.arange(K + 1) * self.grid
        self.dyn = OrbitDynamics(ZonalGravity(zonals))
        truth = OrbitDynamics(ZonalGravity(zonals if truth_zonals is None else truth_zonals))
        xc = np.asarray(chief_x0, dtype=float)
        x0 = np.concatenate([xc, deputy_state(xc, hill_position_m, hill_velocity_m_s)])
        X = truth.propagate(x0.reshape(2, 6), self.grid, K)  # (K + 1, 2, 6)
        self.truth = X.reshape(K + 1, 12)
        self.sigma = np.asarray(sigma, dtype=float)
        self.meas = RelativePositionModel(noise_m)
        axes = ("r", "t", "n") if rtn else ("x", "y", "z")
        names = ("radial", "along-track", "cross-track") if rtn else ("ECI x", "ECI y", "ECI z")
        self.keys = tuple(f"{m}_{g}_{a}" for m in ("chief", "deputy") for g in ("pos", "vel") for a in axes)
        self.labels = tuple(f"{m} {n} {'position' if g == 'pos' else 'velocity'}"
                            for m in ("chief", "deputy") for g in ("pos", "vel") for n in names)
        self.rtn = rtn
        self.sensors = (f"relative position (ECI, {noise_m:g} m per axis)",)
        rho = self.truth[:, 6:9] - self.truth[:, 0:3]
        self.context = {"separation_m": np.linalg.norm(rho, axis=1)}

    def step(self, x, k):
        J = x.shape[0]
        xn, P = self.dyn.step_with_stm(x.reshape(J, 2, 6), self.grid)
        Phi = np.zeros((J, 12, 12))
        Phi[:, :6, :6], Phi[:, 6:, 6:] = P[:, 0], P[:, 1]
        return xn.reshape(J, 12), Phi

    def measure(self, x, k):
        return np.broadcast_to(H_REL, (x.shape[0], 3, 12)), self.meas.R

    def predict(self, x, k):
        return self.meas.predict(x, float(self.t_s[k]))

    def basis(self, x):
        if not self.rtn:
            return None
        MT = np.swapaxes(rtn_matrix(x[..., :6]), -1, -2)
        T = np.zeros(x.shape[:-1] + (12, 12))
        for i in range(4):
            T[..., 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = MT
        return T


def separation_problem(chief_x0, geometry: str, separation_m: float, zonals: int, sigma, noise_m: float,
                       grid_s: float, duration_s: float, rtn: bool = True) -> RelativeOnlyProblem:
    """:class:`RelativeOnlyProblem` of one separation ``geometry`` (``along-track``, ``radial``,
    ``cross-track``: :func:`odad.dynamics.relative_geometry.hill_initial_state`) and scale
    ``separation_m`` about the chief's ``chief_x0``, model and nominal trajectory under
    ``zonals``."""
    p, v = hill_initial_state(geometry, separation_m, mean_motion(chief_x0))
    return RelativeOnlyProblem(chief_x0, p, v, zonals, sigma, noise_m, grid_s, duration_s, rtn)


# ---------------------------------------------------------------------- the filter

#: reported error coordinates u = T e: the chief's [δr, δv], then the baseline's [δρ, δρ̇]
#: (ρ = r_D − r_C, ECI) -- the absolute coordinates lose positive definiteness to rounding once
#: ρ is known to a centimetre and the orbits to kilometres (as in formation_abs)
T_U = np.eye(12)
T_U[6:12, 0:6] = -np.eye(6)
T_ABS = np.linalg.inv(T_U)  # exact: identity blocks and ±1


def to_u(e_abs: np.ndarray) -> np.ndarray:
    """u = T e (…, 12)."""
    u = e_abs.copy()
    u[..., 6:12] -= e_abs[..., 0:6]
    return u


def from_u(u: np.ndarray) -> np.ndarray:
    """e = T⁻¹ u (…, 12)."""
    e = u.copy()
    e[..., 6:12] += u[..., 0:6]
    return e


@dataclass(frozen=True)
class RelativeOnlyConfig:
    """``formation-relative-only`` (SI): ``step_s`` the filter step (the world's), ``zonals``
    the filter's gravity model, ``accel_psd`` [(m/s²)²/Hz] the white acceleration of each
    satellite that both share (the common, absolute model error: J3–J4 against J2, ...),
    ``differential_psd`` the independent part of each satellite's (their relative dynamics'
    model error; far smaller at close range), ``initial_error`` / ``initial_sigma`` (position
    [m], velocity [m/s]) per axis of each satellite, independently, ``noise_m`` the relative
    position's σ per axis, ``output_every`` steps between output rows."""

    step_s: float
    zonals: int
    accel_psd: float
    differential_psd: float
    initial_error: tuple[float, float]
    initial_sigma: tuple[float, float]
    noise_m: float
    output_every: int


GROUPS = (
    ErrorGroup("chief_pos", "km", ("r", "t", "n"), 1e-3, 0, "RTN"),
    ErrorGroup("chief_vel", "m_s", ("r", "t", "n"), 1.0, 3, "RTN"),
    ErrorGroup("rel_pos", "m", ("r", "t", "n"), 1.0, 6, "RTN"),
    ErrorGroup("rel_vel", "m_s", ("r", "t", "n"), 1.0, 9, "RTN"),
)
POSITION_GROUPS = ("chief_pos", "rel_pos")
#: written beside the orbit columns instead of an attitude number
ATTITUDE_NOTE = ("not estimated: with both magnetometers failed the gyros alone do not observe "
                 "the absolute attitude; the relative position is taken in ECI with the attitude "
                 "known (Psiaki 1998)")


class FormationRelativeOnlyFilter:
    """``formation-relative-only``: an EKF over both absolute orbits ``[r_C, v_C, r_D, v_D]``
    (ECI) driven only by the relative position ``z = r_D − r_C + v`` (ECI, the world's
    ``relative_position`` sample; module docstring), run and reported in the coordinates ``u``
    (chief's orbit, baseline).

    Propagation: each satellite's orbit by the filter's zonal model, RK4 over the step with its
    exact STM; ``Φ_u = T Φ T⁻¹``.  Process noise: a white acceleration common to both
    satellites (PSD ``accel_psd``: the absolute model error, which the relative measurement
    cannot see) plus an independent one per satellite (``differential_psd``) -- in ``u`` the
    chief's block has ``q_c + q_d``, the baseline's ``2 q_d``, their cross-covariance ``−q_d``
    (the chief's own independent part enters the baseline with a minus sign).  Update: the
    linear measurement ``H_u = [0, 0, I, 0]``, Joseph form.

    Reported: ``chief_pos`` [km] / ``chief_vel`` [m/s] on the chief's true RTN axes, the
    baseline ``rel_pos`` [m] / ``rel_vel`` [m/s] (RTN), and from :meth:`score` the deputy's
    absolute position (``deputy_pos_rms_km``, series ``deputy_pos``).  No attitude:
    ``chief_att_rms_deg`` / ``deputy_att_rms_deg`` are NaN with ``attitude_note``
    (:data:`ATTITUDE_NOTE`)."""

    groups = GROUPS
    state_dim = 12
    extra_series = {"deputy_pos": "km"}
    innovation_units = {"relative_position": ("m", 1.0)}

    def __init__(self, cfg: RelativeOnlyConfig):
        self.cfg = cfg
        self.dyn = OrbitDynamics(ZonalGravity(cfg.zonals))
        self.meas = RelativePositionModel(cfg.noise_m, T_ABS)
        self.filter = ExtendedKalmanFilter(state_add=lambda x, du: x + from_u(du))
        dt = cfg.step_s
        Qc, Qd = white_acceleration_q(cfg.accel_psd, dt), white_acceleration_q(cfg.differential_psd, dt)
        Q = np.zeros((12, 12))
        Q[:6, :6] = Q[:6, 6:] = Q[6:, :6] = Q[6:, 6:] = Qc  # common: the same acceleration on both
        Q[:6, :6] += Qd
        Q[6:, 6:] += Qd
        self.Q_u = T_U @ Q @ T_U.T

    def prior_sigma(self) -> np.ndarray:
        """The a-priori 1σ (12,) of the absolute state [m, m/s] (both satellites alike)."""
        p, v = self.cfg.initial_sigma
        return np.array([p] * 3 + [v] * 3 + [p] * 3 + [v] * 3)

    def start(self, truth, data, streams) -> None:
        B = len(truth.xc)
        p, v = self.cfg.initial_error
        scale = np.array([p] * 3 + [v] * 3)
        d = np.concatenate([streams.normal(f"{m}.initial_error", (6,)) * scale for m in ("chief", "deputy")],
                           axis=1)
        self.d0 = d
        x = np.concatenate([truth.xc, truth.xd], axis=1) + d
        P0 = T_U @ np.diag(self.prior_sigma() ** 2) @ T_U.T
        self.P0 = np.broadcast_to(P0, (B, 12, 12)).copy()
        self.state = GaussianState(x, self.P0.copy())
        self.innovations: dict = {}
        self.sumsq = np.zeros(B)
        self.score_n = 0

    def step(self, k: int, t: float, data) -> None:
        self.innovations = {}
        x = self.state.x
        B = len(x)
        xn, P2 = self.dyn.step_with_stm(x.reshape(B, 2, 6), self.cfg.step_s)
        Phi = np.zeros((B, 12, 12))
        Phi[:, :6, :6], Phi[:, 6:, 6:] = P2[:, 0], P2[:, 1]
        Phi = T_U @ Phi @ T_ABS
        P = Phi @ self.state.P @ np.swapaxes(Phi, 1, 2) + self.Q_u
        self.state = GaussianState(xn.reshape(B, 12), symmetrize(P))
        rel = data.get("relative_position")
        if rel is not None and rel.any():
            self.state, inn = self.filter.update(self.state, rel.z, self.meas, t, active=rel.available)
            self.innovations["relative_position"] = inn

    def error(self, truth) -> np.ndarray:
        return to_u(self.state.x - np.concatenate([truth.xc, truth.xd], axis=1))

    def covariance(self) -> np.ndarray:
        return self.state.P

    def frames(self, truth) -> dict[str, np.ndarray]:
        M = rtn_matrix(truth.xc)
        return {g.name: M for g in GROUPS}

    def take_not_positive_definite(self) -> np.ndarray | None:
        return None

    def freeze(self, mask: np.ndarray, truth) -> None:
        self.state.x[mask] = np.concatenate([truth.xc, truth.xd], axis=1)[mask]
        self.state.P[mask] = self.P0[mask]

    def score(self, k: int, t: float, truth, rec) -> None:
        """The deputy's absolute position error: over the steady-state window and, at the output
        times, as the series ``deputy_pos`` [km]."""
        out = k % self.cfg.output_every == 0
        if not (out or rec.in_window(t)):
            return
        e = self.state.x[:, 6:9] - truth.xd[:, :3]
        sq = np.sum(e * e, axis=1)
        if rec.in_window(t):
            self.sumsq += sq
            self.score_n += 1
        if out:
            if "deputy_pos" not in rec.series:
                rec.series["deputy_pos"] = np.full((rec.B, len(rec.t_s)), np.nan)
            rec.series["deputy_pos"][:, k // self.cfg.output_every] = np.where(rec.diverged, np.nan,
                                                                             np.sqrt(sq) * 1e-3)

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        B = rec.B
        rms = np.sqrt(self.sumsq / max(self.score_n, 1)) * 1e-3
        return {"deputy_pos_rms_km": np.where(rec.diverged, np.nan, rms),
                "chief_att_rms_deg": np.full(B, np.nan), "deputy_att_rms_deg": np.full(B, np.nan),
                "attitude_note": np.array([ATTITUDE_NOTE] * B),
                "chief_init_pos_err_km": np.linalg.norm(self.d0[:, 0:3], axis=1) * 1e-3,
                "deputy_init_pos_err_km": np.linalg.norm(self.d0[:, 6:9], axis=1) * 1e-3}

    def state_columns(self) -> dict[str, np.ndarray]:
        from odad.simulation.orbit import orbit_columns

        x = self.state.x
        out = {f"est_chief_{n}": v for n, v in orbit_columns(x[:, 0:6]).items()}
        out.update({f"est_deputy_{n}": v for n, v in orbit_columns(x[:, 6:12]).items()})
        return out

    def observability_problem(self, world, duration_s: float | None = None, rtn: bool = True
                              ) -> RelativeOnlyProblem:
        """``odad observability``: :class:`RelativeOnlyProblem` along the world's nominal
        geometry with this filter's gravity model, prior σ and sensor (grid: the sensor's
        period)."""
        spec = world.relative_position_spec
        f = world.spec
        return RelativeOnlyProblem(f.chief_x0, f.hill_position_m, f.hill_velocity_m_s, self.cfg.zonals,
                                   self.prior_sigma(), spec.noise_m, 1.0 / spec.rate_hz, duration_s, rtn,
                                   truth_zonals=f.zonals)
