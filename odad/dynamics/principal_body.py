"""Fast RK4 of a rigid body in principal axes under a torque held over the step.

The same equations as :class:`odad.dynamics.attitude.RigidBodyAttitude` (q̇ = ½ Ξ(q) ω,
J ω̇ = τ − ω × Jω, Markley & Crassidis 2014 eqs. 3.20, 3.81), written out for a diagonal
inertia J = diag(J₁, J₂, J₃) on component arrays — Euler's equations

    J₁ ω̇₁ = (J₂ − J₃) ω₂ ω₃ + τ₁   (and cyclic)

— so one step of a batch costs a few dozen element-wise operations.  The torque τ (body
axes, N·m) is constant over the step: the caller evaluates it (gravity gradient, …) at
the start of each step.  Element-wise only, so bit-identical whatever the batch size.
"""

from __future__ import annotations

import numpy as np

_NEXT = np.array([1, 2, 0])  # the cyclic successor of each axis
_NEXT2 = np.array([2, 0, 1])


def _components_first(x: np.ndarray) -> np.ndarray:
    """View of ``x`` (…, n) as (n, …) (``np.moveaxis(x, -1, 0)``, without its overhead)."""
    return x.transpose((x.ndim - 1, *range(x.ndim - 1)))


def _components_last(x: np.ndarray) -> np.ndarray:
    """View of ``x`` (n, …) as (…, n)."""
    return x.transpose((*range(1, x.ndim), 0))


class PrincipalAxisRigidBody:
    """Batched RK4 for q_BI (B, 4) scalar-last and ω (B, 3) rad/s; ``inertia`` = (J₁, J₂, J₃)."""

    def __init__(self, inertia: tuple[float, float, float]):
        j1, j2, j3 = (float(v) for v in inertia)
        if min(j1, j2, j3) <= 0:
            raise ValueError("principal moments of inertia must be positive")
        self.inertia = (j1, j2, j3)
        self._k = ((j2 - j3) / j1, (j3 - j1) / j2, (j1 - j2) / j3)
        self._jinv = (1.0 / j1, 1.0 / j2, 1.0 / j3)
        self._kc = np.array(self._k)  # as columns (3, 1, …) of the component-major arrays
        self._jc = np.array(self._jinv)

    def _f(self, q, w, tau):
        """Derivatives of component-major q (4, …) and ω (3, …); each entry is computed
        with exactly the operations (and order) of the scalar equations:

            q̇₁ = ½ (q₄ω₁ + q₂ω₃ − q₃ω₂)  (and cyclic),  q̇₄ = −½ (q₁ω₁ + q₂ω₂ + q₃ω₃),
            ω̇₁ = k₁ ω₂ ω₃ + τ₁/J₁       (and cyclic).
        """
        w_a, w_b = w[_NEXT], w[_NEXT2]  # (ω₂, ω₃, ω₁), (ω₃, ω₁, ω₂)
        dq = np.empty_like(q)
        dq[:3] = 0.5 * (q[3] * w + q[_NEXT] * w_b - q[_NEXT2] * w_a)
        dq[3] = -0.5 * (q[0] * w[0] + q[1] * w[1] + q[2] * w[2])
        dw = self._kc * w_a * w_b + self._jc * tau
        return dq, dw

    def step(self, q: np.ndarray, w: np.ndarray, dt: float, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of ``dt`` s; returns (q⁺ normalised, ω⁺)."""
        Q = _components_first(np.asarray(q, dtype=float))
        W = _components_first(np.asarray(w, dtype=float))
        T = _components_first(np.asarray(tau, dtype=float))
        if self._kc.ndim != W.ndim:
            shape = (3,) + (1,) * (W.ndim - 1)
            self._kc, self._jc = self._kc.reshape(shape), self._jc.reshape(shape)
        h = 0.5 * dt
        a_q, a_w = self._f(Q, W, T)
        b_q, b_w = self._f(Q + h * a_q, W + h * a_w, T)
        c_q, c_w = self._f(Q + h * b_q, W + h * b_w, T)
        d_q, d_w = self._f(Q + dt * c_q, W + dt * c_w, T)
        c = dt / 6.0
        qn = Q + c * (a_q + 2.0 * (b_q + c_q) + d_q)
        wn = W + c * (a_w + 2.0 * (b_w + c_w) + d_w)
        n = np.sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3])
        return np.ascontiguousarray(_components_last(qn / n)), np.ascontiguousarray(_components_last(wn))
