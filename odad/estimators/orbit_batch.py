"""Batch (Gauss–Newton) initial orbit from field-magnitude data, to start the |B| EKF.

Why: from a large initial error (100 km / 100 m/s per axis) the |B| EKF of M1 becomes
overconfident within its first orbit — its covariance collapses to ~1–3 km while the
cross-track error is still 10–70 km, so it then converges over many orbits instead of
one or two.  The EKF folds every measurement into P linearised about the estimate *of
that moment*, 100+ km off; that information is never re-linearised.  Along-track and
radial errors are resolved within a quarter orbit, the cross-track error (the orbit
plane, which |B| sees only through the field's tilt and higher harmonics) is not, and
the second-order coupling of a large cross-track error into radius and energy (≈ d²/2r
of radius, v δv²/2 of speed: ~1 km and ~1 m/s at d = 100 km, as large as the radial
and along-track 1σ by then) is what the linearised filter cannot represent.  A batch
least-squares fit over an initial window re-linearises *all* the window's data about
each new iterate (Psiaki, Huang & Fox 1993; Psiaki 1999 use batch estimators for the
same reason), so the EKF starts from a consistent estimate and covariance.

The fit is the maximum a-posteriori estimate of the initial state x₀ under the prior
N(x̂₀, P₀) and the window's |B| samples: Gauss–Newton on

    J(x₀) = (x₀ − x̂₀)ᵀ P₀⁻¹ (x₀ − x̂₀) + Σ_k (z_k − h(x(t_k; x₀)))² / σ²,

with ∂h/∂x₀ = H_k Φ(t_k, 0) from the filter's own propagation (same steps, same STM) and
a fixed number of iterations.  Each step is limited by a trust region in the prior's
metric (Levenberg–Marquardt-style: the step is shortened, never redirected), so an early
iterate far from the minimum cannot be thrown further away.  The result at the end of
the window is x(t_w; x₀*) with covariance Φ(t_w, 0) (JᵀJ)⁻¹ Φ(t_w, 0)ᵀ plus the window's
process noise carried to t_w.  Everything is per trial: sums over time, never over the
batch, so a trial's numbers do not depend on the batch it runs in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from odad.filters.linalg import symmetrize


@dataclass(frozen=True)
class BatchInitConfig:
    window_s: float  # length of the initial window, from the epoch
    iterations: int = 8  # Gauss–Newton iterations (fixed: same work for every trial)
    max_step_sigma: float = 3.0  # trust region: step length in the prior's metric, in σ


class MagnitudeWindow:
    """The |B| samples of the initial window: orbit-step index, time, value, availability."""

    def __init__(self):
        self.steps: list[int] = []
        self.times: list[float] = []
        self.z: list[np.ndarray] = []
        self.active: list[np.ndarray] = []

    def add(self, step: int, t: float, zmag: np.ndarray, active: np.ndarray) -> None:
        self.steps.append(int(step))
        self.times.append(float(t))
        self.z.append(np.asarray(zmag, dtype=float).reshape(-1).copy())
        self.active.append(np.asarray(active, dtype=bool).copy())


def batch_orbit_fit(process, meas, Q, dt: float, n_steps: int, x0_prior: np.ndarray,
                    P0: np.ndarray, window: MagnitudeWindow, cfg: BatchInitConfig):
    """Gauss–Newton MAP fit of the initial orbit to the window's |B| samples.

    ``process`` propagates x (B, 6) by ``dt`` with its STM, ``meas`` is the |B| model
    (``predict_and_jacobian`` and ``noise_covariance``), ``Q`` the (6, 6) process noise of
    one step, ``n_steps`` the orbit steps from the epoch to the end of the window.
    Returns the state (B, 6) and covariance (B, 6, 6) at the end of the window.
    """
    B = len(x0_prior)
    P0 = np.broadcast_to(P0, (B, 6, 6))
    info0 = np.linalg.inv(P0)
    L0 = np.linalg.cholesky(P0)  # prior metric for the trust region
    at_step = {s: i for i, s in enumerate(window.steps)}
    R = float(np.asarray(meas.noise_covariance(x0_prior, 0.0)).reshape(-1)[0])
    x0 = np.array(x0_prior, dtype=float, copy=True)
    for it in range(cfg.iterations + 1):
        last = it == cfg.iterations
        x = x0.copy()
        Phi = np.broadcast_to(np.eye(6), (B, 6, 6)).copy()
        A = info0.copy()
        g = np.einsum("bij,bj->bi", info0, x0_prior - x0)
        Pq = np.zeros((B, 6, 6))  # process noise of the window, carried to its end
        for m in range(1, n_steps + 1):
            t0 = (m - 1) * dt
            x, Phi_s = process.propagate_with_stm(x, t0, dt)
            Phi = Phi_s @ Phi
            if last:
                Pq = Phi_s @ Pq @ np.swapaxes(Phi_s, 1, 2) + Q
            i = at_step.get(m)
            if i is None:
                continue
            h, H = meas.predict_and_jacobian(x, window.times[i])
            J = (H[:, 0, None, :] @ Phi)[:, 0, :]  # ∂h/∂x₀, (B, 6)
            w = np.where(window.active[i], 1.0 / R, 0.0)
            r = np.where(window.active[i], window.z[i] - h[:, 0], 0.0)
            A += (w[:, None, None] * J[:, :, None]) * J[:, None, :]
            g += (w * r)[:, None] * J
        if last:
            break
        dx = np.linalg.solve(A, g[..., None])[..., 0]
        # trust region: |L0⁻¹ dx| ≤ max_step_sigma · √6 (the step is only shortened)
        u = np.linalg.solve(L0, dx[..., None])[..., 0]
        size = np.sqrt(np.sum(u * u, axis=1)) / (cfg.max_step_sigma * np.sqrt(6.0))
        x0 = x0 + dx / np.maximum(size, 1.0)[:, None]
    P_end = Phi @ np.linalg.inv(A) @ np.swapaxes(Phi, 1, 2) + Pq
    return x, symmetrize(P_end)
