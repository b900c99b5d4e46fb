r"""M3, unscented — the parallel magnetometer + gyro filter as a USQUE (Crassidis & Markley 2003,
"Unscented filtering for spacecraft attitude estimation", J. Guid. Control Dyn. 26(4)).

Same state, measurements, truth simulation and outputs as the ``parallel`` multiplicative EKF
(:class:`odad.estimators.mag_gyro.MagGyroOrbitAttitude`): x = [r, v, q, β] with the 12-state
error [δr, δv, δp, δβ], where the attitude error is expressed as generalised Rodrigues
parameters (GRP) of δq, q_true = δq ⊗ q̂,

    δp = f δq_v / (a + δq4),    f = 2 (a + 1) by default, so δp ≈ δθ for small errors

(:func:`odad.dynamics.quaternion.grp_from_quat`); P is therefore comparable, block for block,
with the EKF's.  Sigma points χᵢ (2n + 1 = 25, scaled set of
:class:`odad.filters.MerweScaledSigmaPoints`) are drawn on the error state about
[r̂, v̂, 0, β̂]; the i-th carries the quaternion qᵢ = δq(δpᵢ) ⊗ q̂.

Attitude propagation (every step Δt, USQUE eqs. 32–35): each sigma quaternion is advanced with
its own bias-corrected rate, qᵢ⁺ = δq((ω̃ − βᵢ)Δt) ⊗ qᵢ; the propagated errors are the GRP of
δqᵢ⁺ = qᵢ⁺ ⊗ (q₀⁺)⁻¹, relative to the propagated zeroth (mean) sigma point (δp₀⁺ ≡ 0);
x̄ = Σ Wᵐ χᵢ⁺,  P⁻ = Σ Wᶜ (χᵢ⁺ − x̄)(χᵢ⁺ − x̄)ᵀ + Q (Q of the gyro, as in the EKF).  The orbit
block is the identity over this step, so P_oo is kept as it is and P_oa comes from the same
sigma points.  The orbit block is advanced once per orbit step by propagating the position and
velocity of every sigma point (the attitude part held), with the EKF's white-acceleration Q.

Update (each magnetometer, Sun-sensor or star-tracker sample): the additive-noise UKF update of
:class:`odad.filters.UnscentedKalmanFilter` on the error state, its measurement model mapping
each sigma point to the full state through δq(δpᵢ) ⊗ q̂ (:class:`GrpErrorStateModel`).

Reset: the mean GRP is folded into the quaternion, q̂ ← δq(δp̄) ⊗ q̂, and set to zero — after
every update as in the paper, and also after every propagation step (there are ten
propagation steps per magnetometer sample here, and keeping the mean error at zero keeps the
state in the EKF's [r, v, q, β] form).  To first order this leaves P unchanged (the GRP of
δqᵢ relative to the new reference is δpᵢ − δp̄).

Batch invariance: the propagation's sums over sigma points are element-wise products summed
along the sigma axis (never a BLAS product over the batch) and the Cholesky factor is per
trial; the update is the generic UKF's (tests/test_batch_invariance_attitude.py checks whole
runs).
"""

from __future__ import annotations

import numpy as np

from odad.dynamics.quaternion import (
    grp_from_quat,
    quat_canonical,
    quat_conjugate,
    quat_from_grp,
    quat_from_rotvec,
    quat_multiply,
    quat_normalize,
)
from odad.filters import GaussianState, MerweScaledSigmaPoints, UnscentedKalmanFilter
from odad.filters.linalg import symmetrize

from .mag_gyro import MagGyroConfig, MagGyroOrbitAttitude


def _weighted_mean(W: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Σᵢ Wᵢ Xᵢ over the sigma axis: ``W`` (L,), ``X`` (B, L, n) → (B, n)."""
    return np.sum(W[:, None] * X, axis=-2)


def _weighted_outer(W: np.ndarray, D: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Σᵢ Wᵢ Dᵢ Eᵢᵀ over the sigma axis: (B, L, n), (B, L, m) → (B, n, m)."""
    return np.sum((W[:, None] * D)[..., :, None] * E[..., None, :], axis=-3)


def error_to_quaternion(dp: np.ndarray, q_ref: np.ndarray, a: float, f: float | None) -> np.ndarray:
    """The quaternions δq(δp) ⊗ q_ref of GRP errors ``dp`` (..., 3) about ``q_ref`` (..., 4)."""
    return quat_multiply(quat_from_grp(dp, a, f), q_ref)


def quaternion_to_error(q: np.ndarray, q_ref: np.ndarray, a: float, f: float | None) -> np.ndarray:
    """GRP of q ⊗ q_ref⁻¹ (..., 3), taken with δq4 ≥ 0 (the rotation of at most π)."""
    return grp_from_quat(quat_canonical(quat_multiply(q, quat_conjugate(q_ref))), a, f)


def grp_reset(q_ref: np.ndarray, dp: np.ndarray, a: float, f: float | None) -> np.ndarray:
    """Fold a mean GRP error into the quaternion: δq(δp) ⊗ q̂, normalised."""
    return quat_normalize(error_to_quaternion(dp, q_ref, a, f))


class GrpErrorStateModel:
    """A measurement model of the full state x = [r, v, q, β] (13) seen from the 12-element
    error state [r, v, δp, β] about the reference attitude ``q_ref`` (B, 4): each row
    (sigma point) gets q = δq(δp) ⊗ q_ref of its trial.  Call :meth:`set_reference` first."""

    def __init__(self, model, a: float, f: float | None):
        self.model, self.a, self.f = model, a, f
        self.q_ref = None

    def set_reference(self, q_ref: np.ndarray) -> None:
        self.q_ref = q_ref

    def full_state(self, x: np.ndarray) -> np.ndarray:
        B = len(self.q_ref)
        L = len(x) // B  # the UKF hands in (B·L, 12), the sigma points of each trial together
        q = error_to_quaternion(x[:, 6:9], np.repeat(self.q_ref, L, axis=0), self.a, self.f)
        return np.concatenate([x[:, :6], q, x[:, 9:]], axis=1)

    def predict(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.model.predict(self.full_state(x), t)

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.model.noise_covariance(x, t)  # the joint models' R does not depend on x


class Usque:
    """USQUE propagation and update of the joint orbit–attitude state, batched over trials.

    ``a``, ``f``: GRP parameters; ``alpha``, ``beta``, ``kappa``: the scaled sigma-point set
    (n = 12).  Every call returns, besides the new state, ``ok`` (B,): False for trials whose
    covariance did not factorise (the caller marks them diverged).
    """

    n = 12

    def __init__(self, a: float = 1.0, f: float | None = None, alpha: float = 1.0, beta: float = 2.0,
                 kappa: float = 0.0):
        quat_from_grp(np.zeros(3), a, f)  # refuses a GRP (a, f) pair it cannot invert
        self.a, self.f = a, f
        self.sigma_points = MerweScaledSigmaPoints(self.n, alpha, beta, kappa)
        self.ukf = UnscentedKalmanFilter(self.sigma_points)

    @staticmethod
    def error_state(xo: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """[r̂, v̂, 0, β̂] (B, 12): the error-state mean with the attitude error reset."""
        return np.concatenate([xo, np.zeros((len(xo), 3)), beta], axis=1)

    def propagate_attitude(self, xo, q, beta, P, omega_meas, dt, Qa):
        """One gyro step Δt of every sigma quaternion; the orbit part is held.  ``P`` (B, 12, 12).
        Returns q̂, β̂, P_aa, P_oa (P_oo unchanged) and ``ok``."""
        sp = self.sigma_points
        x = self.error_state(xo, beta)
        X, ok = sp.points(x, P)
        qi = error_to_quaternion(X[..., 6:9], q[:, None, :], self.a, self.f)
        bi = X[..., 9:]
        qi = quat_multiply(quat_from_rotvec((omega_meas[:, None, :] - bi) * dt), qi)
        q0 = quat_normalize(qi[:, 0])
        dp = quaternion_to_error(qi, q0[:, None, :], self.a, self.f)
        dp[:, 0] = 0.0  # the zeroth point is the reference (exactly, not to round-off)
        Xa = np.concatenate([dp, bi], axis=-1)
        mean = _weighted_mean(sp.Wm, Xa)
        Da = Xa - mean[:, None, :]
        Do = X[..., :6] - xo[:, None, :]
        Pa = symmetrize(_weighted_outer(sp.Wc, Da, Da) + Qa)
        Poa = _weighted_outer(sp.Wc, Do, Da)
        return grp_reset(q0, mean[:, :3], self.a, self.f), mean[:, 3:], Pa, Poa, ok

    def propagate_orbit(self, xo, beta, P, process, t, dt, Qo):
        """One orbit step of every sigma point's position and velocity (attitude part held).
        Returns x̂_o, P_oo, P_oa (P_aa unchanged) and ``ok``."""
        sp = self.sigma_points
        x = self.error_state(xo, beta)
        X, ok = sp.points(x, P)
        B, L, _ = X.shape
        Xo = process.propagate(X[..., :6].reshape(B * L, 6), t, dt).reshape(B, L, 6)
        mean = _weighted_mean(sp.Wm, Xo)
        Do = Xo - mean[:, None, :]
        Da = X[..., 6:] - x[:, None, 6:]
        Po = symmetrize(_weighted_outer(sp.Wc, Do, Do) + Qo)
        return mean, Po, _weighted_outer(sp.Wc, Do, Da), ok

    def update(self, xo, q, beta, P, z, model, t, filter_update=None):
        """UKF update on the error state with ``model`` (of the full 13-element state), then the
        reset.  ``filter_update(flt, state, z, model, t)`` replaces ``flt.update`` (the robust
        update).  Returns x̂_o, q̂, β̂, P (B, 12, 12), the innovation and ``ok``."""
        wrapped = GrpErrorStateModel(model, self.a, self.f)
        wrapped.set_reference(q)
        state = GaussianState(self.error_state(xo, beta), P)
        if filter_update is None:
            s, inn = self.ukf.update(state, z, wrapped, t)
        else:
            s, inn = filter_update(self.ukf, state, z, wrapped, t)
        ok = self.ukf.ok
        return s.x[:, :6], grp_reset(q, s.x[:, 6:9], self.a, self.f), s.x[:, 9:], s.P, inn, ok


class UsqueOrbitAttitude(MagGyroOrbitAttitude):
    """The ``parallel-ukf`` filter: :class:`MagGyroOrbitAttitude` (truth, sensors, records,
    outputs) with its joint propagation and update done by :class:`Usque`."""

    def __init__(self, cfg: MagGyroConfig):
        if cfg.mode != "parallel-ukf":
            raise ValueError(f"UsqueOrbitAttitude runs the 'parallel-ukf' mode, not {cfg.mode!r}")
        super().__init__(cfg)
        o = cfg.orbit
        self.usque = Usque(cfg.grp_a, cfg.grp_f, o.ukf_alpha, o.ukf_beta, o.ukf_kappa)
        self._not_pd = None

    def run(self, trials, progress=None, step_hook=None):
        self._not_pd = None
        return super().run(trials, progress, step_hook)

    # the 12 × 12 covariance from the blocks the base class keeps
    @staticmethod
    def _full(Po, Pa, Poa):
        P = np.empty((len(Po), 12, 12))
        P[:, :6, :6], P[:, 6:, 6:], P[:, :6, 6:] = Po, Pa, Poa
        P[:, 6:, :6] = np.swapaxes(Poa, 1, 2)
        return P

    def _flag(self, idx, ok, B):
        if self._not_pd is None or len(self._not_pd) != B:
            self._not_pd = np.zeros(B, dtype=bool)
        self._not_pd[idx] |= ~ok

    def _take_not_positive_definite(self, B):
        out = self._not_pd if self._not_pd is not None and len(self._not_pd) == B else np.zeros(B, bool)
        self._not_pd = None
        return out

    def _propagate_attitude(self, q_est, beta_est, omega_meas, xo, Po, Pa, Poa, t, dt):
        q, b, Pa, Poa, ok = self.usque.propagate_attitude(
            xo, q_est, beta_est, self._full(Po, Pa, Poa), omega_meas, dt, self.propagation.Q
        )
        self._flag(slice(None), ok, len(xo))
        return q, b, Pa, Poa

    def _propagate_orbit(self, xo, beta_est, Po, Pa, Poa, t):
        xo, Po, Poa, ok = self.usque.propagate_orbit(
            xo, beta_est, self._full(Po, Pa, Poa), self.od.process, t, self.dt_orbit, self.Qo
        )
        self._flag(slice(None), ok, len(xo))
        return xo, Po, Poa

    def _joint_update(self, stream, par, z, model, t, xo, q_est, beta_est, Po, Pa, Poa):
        def filter_update(flt, state, z, model, t):
            return self._filter_update(stream, par, flt, state, z, model, t)

        x, q, b, P, _, ok = self.usque.update(
            xo[par], q_est[par], beta_est[par], self._full(Po[par], Pa[par], Poa[par]), z, model, t,
            filter_update,
        )
        xo[par], q_est[par], beta_est[par] = x, q, b
        Po[par], Pa[par], Poa[par] = P[:, :6, :6], P[:, 6:, 6:], P[:, :6, 6:]
        self._flag(par, ok, len(xo))
