"""Gauss second-order (truncated second-order) Kalman filter update, batched over trials.

For a measurement ``z = h(x) + v`` with Jacobian ``H`` and Hessians ``G_k = ∂²h_k/∂x²`` at
the prior mean (Gelb 1974, *Applied Optimal Estimation*, sec. 6.3, "Gaussian second-order
filter"; Jazwinski 1970, sec. 9.3)::

    ẑ_k = h_k(x⁻) + ½ tr(G_k P⁻)
    S_kl = (H P⁻ Hᵀ)_kl + ½ tr(G_k P⁻ G_l P⁻) + R_kl
    K = P⁻ Hᵀ S⁻¹,  x⁺ = x⁻ ⊕ K (z − ẑ),
    P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K (R + ½ [tr(G_k P G_l P)]) Kᵀ    (Joseph form)

The ``½ tr(G P G P)`` term is the covariance of the quadratic part of ``h`` under a Gaussian
prior (Isserlis' theorem), treated as extra measurement noise in the Joseph update.  With
all Hessians zero every step is the EKF's (tested).  The prediction step is the EKF's: a
process model whose second-order terms matter would supply them the same way.
"""

from __future__ import annotations

import numpy as np

from .base import GaussianState, Innovation
from .ekf import ExtendedKalmanFilter
from .linalg import symmetrize


def second_order_terms(G: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(½ tr(G_k P) (B, m), ½ tr(G_k P G_l P) (B, m, m))`` for Hessians ``G`` ``(B, m, n, n)``
    and covariances ``P`` ``(B, n, n)``."""
    GP = G @ P[:, None]  # (B, m, n, n)
    bias = 0.5 * np.trace(GP, axis1=-2, axis2=-1)
    # tr(A_k A_l) = Σ_ab (A_k)_ab (A_l)_ba
    B, m, n, _ = GP.shape
    flat = GP.reshape(B, m, n * n)
    flatT = np.swapaxes(GP, -1, -2).reshape(B, m, n * n)
    cov = 0.5 * (flat @ np.swapaxes(flatT, -1, -2))
    return bias, symmetrize(cov)


class GaussSecondOrderFilter(ExtendedKalmanFilter):
    """EKF prediction, second-order update (module docstring).  The measurement model must
    provide ``predict_jacobian_hessian(x, t) -> (ẑ (B, m), H (B, m, n), G (B, m, n, n))`` and
    ``noise_covariance(x, t)``."""

    name = "gsof"

    def update(self, s: GaussianState, z: np.ndarray, model, t: float,
               active: np.ndarray | None = None) -> tuple[GaussianState, Innovation]:
        zhat, H, G = model.predict_jacobian_hessian(s.x, t)
        bias, C2 = second_order_terms(G, s.P)
        R = np.broadcast_to(model.noise_covariance(s.x, t), H.shape[:-2] + (H.shape[-2],) * 2) + C2
        return self.linear_update(s, z - (zhat + bias), H, R, active)
