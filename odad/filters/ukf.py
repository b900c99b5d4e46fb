"""Unscented Kalman filter with a pluggable sigma-point set and manifold hooks, batched over
trials.

Additive (no hooks):
    predict: χᵢ = sigma points of (x⁺, P⁺); χᵢ⁻ = f(χᵢ);
        x⁻ = Σ Wᵢᵐ χᵢ⁻,  P⁻ = Σ Wᵢᶜ (χᵢ⁻ − x⁻)(χᵢ⁻ − x⁻)ᵀ + Q
    update: χᵢ = sigma points of (x⁻, P⁻); Zᵢ = h(χᵢ);
        ẑ = Σ Wᵢᵐ Zᵢ,  S = Σ Wᵢᶜ (Zᵢ − ẑ)(Zᵢ − ẑ)ᵀ + R,  P_xz = Σ Wᵢᶜ (χᵢ − x⁻)(Zᵢ − ẑ)ᵀ,
        K = P_xz S⁻¹,  x⁺ = x⁻ + K (z − ẑ),  P⁺ = P⁻ − K S Kᵀ

On a manifold (``state_add(x, δ)`` / ``state_sub(x, y)``, e.g. a quaternion attitude with a
3-parameter error, the USQUE of Crassidis & Markley 2003): the points are drawn on the error,
δᵢ = sigma points of (0, P), χᵢ = x ⊕ δᵢ;

    predict: χᵢ⁻ = f(χᵢ),  δᵢ⁻ = χᵢ⁻ ⊖ χ₀⁻ (relative to the propagated central point),
        δ̄ = Σ Wᵢᵐ δᵢ⁻,  x⁻ = χ₀⁻ ⊕ δ̄,  P⁻ = Σ Wᵢᶜ (δᵢ⁻ − δ̄)(δᵢ⁻ − δ̄)ᵀ + Q
    update: as above with P_xz = Σ Wᵢᶜ δᵢ (Zᵢ − ẑ)ᵀ and x⁺ = x⁻ ⊕ K (z − ẑ)

(the reset of the mean error into the reference — ``x⁻ = χ₀⁻ ⊕ δ̄`` — after every step, so the
error of the state is zero between steps).  Q is in error coordinates.

Consider (Schmidt) states (``consider``, indices of the error state): the unscented form of the
Schmidt–Kalman update, the gain's consider rows set to zero, ``K_c = 0``, so those states and
their covariance are never changed by a measurement while their uncertainty (and their
cross-covariance with the estimated states, updated as ``P_ec⁺ = P_ec − K_e P_zc``) enters every
update; with any gain, ``P⁺ = P − K P_xzᵀ − P_xz Kᵀ + K S Kᵀ`` (the optimal gain's rows of the
estimated states make that ``P_ee − K_e S K_eᵀ``).

Reference: Julier & Uhlmann (2004), "Unscented filtering and nonlinear estimation";
Wan & van der Merwe (2000); Crassidis & Markley (2003), "Unscented filtering for spacecraft
attitude estimation", JGCD 26(4).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .base import GaussianState, Innovation, MeasurementModel, ProcessModel, masked_update
from .ekf import gain_and_nis
from .linalg import symmetrize
from .sigma_points import SigmaPointSet, weighted_cov, weighted_mean


class UnscentedKalmanFilter:
    """UKF (module docstring); the filter of the registry entries ``ukf``, ``parallel-ukf`` and
    ``relnav-ukf`` (the last two with quaternion hooks, :class:`GrpQuaternionState`).

    ``ok`` after each call is the per-trial mask of covariances that factorised; a False
    entry means the trial's covariance lost positive definiteness (the caller marks it).
    """

    name = "ukf"

    def __init__(self, sigma_points: SigmaPointSet,
                 state_add: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 state_sub: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 consider: tuple[int, ...] = ()):
        if (state_add is None) != (state_sub is None):
            raise ValueError("give both manifold hooks state_add and state_sub, or neither")
        self.sigma_points = sigma_points
        self.state_add, self.state_sub = state_add, state_sub
        self.consider = np.asarray(sorted(set(consider)), dtype=np.int64)
        self.ok: np.ndarray | None = None

    def _draw(self, s: GaussianState) -> tuple[np.ndarray, np.ndarray]:
        """Points χ (B, L, nx) and their offsets in error coordinates δ (B, L, n)."""
        if self.state_add is None:
            X, self.ok = self.sigma_points.points(s.x, s.P)
            return X, X - s.x[..., None, :]
        E, self.ok = self.sigma_points.points(np.zeros(s.P.shape[:-1]), s.P)
        return self.state_add(s.x[..., None, :], E), E

    def predict(self, s: GaussianState, model: ProcessModel, t: float, dt: float) -> GaussianState:
        sp = self.sigma_points
        X, _ = self._draw(s)
        B, L, nx = X.shape
        X1 = model.propagate(X.reshape(B * L, nx), t, dt).reshape(B, L, nx)
        if self.state_add is None:
            x1 = weighted_mean(sp.Wm, X1)
            D = X1 - x1[..., None, :]
        else:
            E1 = self.state_sub(X1, X1[:, :1])
            e = weighted_mean(sp.Wm, E1)
            x1 = self.state_add(X1[:, 0], e)
            D = E1 - e[:, None, :]
        P1 = weighted_cov(sp.Wc, D, D) + model.process_noise(s.x, t, dt)
        return GaussianState(x1, symmetrize(P1))

    def update(
        self,
        s: GaussianState,
        z: np.ndarray,
        model: MeasurementModel,
        t: float,
        active: np.ndarray | None = None,
    ) -> tuple[GaussianState, Innovation]:
        sp = self.sigma_points
        X, DX = self._draw(s)
        B, L, nx = X.shape
        Z = model.predict(X.reshape(B * L, nx), t).reshape(B, L, -1)
        m = Z.shape[-1]
        zhat = weighted_mean(sp.Wm, Z)
        DZ = Z - zhat[..., None, :]
        R = np.broadcast_to(model.noise_covariance(s.x, t), (B, m, m))
        S = symmetrize(weighted_cov(sp.Wc, DZ, DZ) + R)
        Pxz = weighted_cov(sp.Wc, DX, DZ)
        y = z - zhat
        K, nis = gain_and_nis(Pxz, S, y)
        dx = np.einsum("...ij,...j->...i", K, y)
        if len(self.consider):  # Schmidt: the consider rows of the gain are zero
            K[..., self.consider, :] = 0.0
            dx[..., self.consider] = 0.0
            KPzx = K @ np.swapaxes(Pxz, -1, -2)
            P = symmetrize(s.P - KPzx - np.swapaxes(KPzx, -1, -2) + K @ S @ np.swapaxes(K, -1, -2))
        else:
            P = symmetrize(s.P - K @ S @ np.swapaxes(K, -1, -2))
        x = s.x + dx if self.state_add is None else self.state_add(s.x, dx)
        return masked_update(s, x, P, y, S, nis, active)
