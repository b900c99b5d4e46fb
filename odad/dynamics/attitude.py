r"""Rigid-body attitude dynamics: Euler's equations, gravity-gradient torque, batched RK4
and the multiplicative error-state Jacobian of the discrete step.

State: attitude quaternion ``q = q_BI`` (``(..., 4)``, scalar last, ``v_B = A(q) v_I``; see
:mod:`odad.dynamics.quaternion`) and body rate ``ω = ω_BI`` in body components [rad/s]
(``(..., 3)``).  Inertia ``J`` [kg·m²] about the centre of mass in body axes, ``(3, 3)``
shared by all trials or ``(B, 3, 3)`` per trial.  Torques ``τ`` in body axes [N·m].

Equations of motion (Markley & Crassidis 2014, *Fundamentals of Spacecraft Attitude
Determination and Control*, eqs. 3.20 and 3.81; Wertz 1978, sec. 16.1)::

    q̇ = ½ Ξ(q) ω
    J ω̇ = τ(q, ω, t) − ω × (J ω)

Error state for filters (M&C sec. 6.2): ``q = δq(δθ) ⊗ q̂``, ``ω = ω̂ + δω``; the
continuous-time error dynamics are ``[δθ̇; δω̇] = F [δθ; δω]`` with::

    F = [[ −[ω̂×],              I₃                          ],
         [ J⁻¹ ∂τ/∂δθ,   J⁻¹ ([(Jω̂)×] − [ω̂×] J + ∂τ/∂ω) ]]

Gravity-gradient torque (M&C eq. 3.155; Wertz sec. 17.2; Hughes 1986, *Spacecraft
Attitude Dynamics*, sec. 8.1), with ``r_B = A(q) r_I`` the position of the spacecraft
relative to the Earth's centre in body axes::

    τ_gg = 3 μ / |r|⁵  r_B × (J r_B)
    ∂τ_gg/∂δθ = 3 μ / |r|⁵ ([r_B×] J − [(J r_B)×]) [r_B×]      (since δr_B = [r_B×] δθ)

Products over the batch are written element-wise (or as stacked ``(B, n, n) @ (B, n, m)``
matmuls), never as one BLAS call over the batch, so each trial's result is bit-identical
whatever the batch size.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .constants import MU_EARTH
from .quaternion import quat_conjugate, quat_normalize, quat_rotate, skew, xi_matrix
from .vec3 import cross as _cross
from .vec3 import dot as _dot3
from .vec3 import stack_last

__all__ = [
    "GravityGradientTorque",
    "RigidBodyAttitude",
    "TorqueFn",
    "gravity_gradient_jacobian",
    "gravity_gradient_torque",
    "hermite_position",
]

#: Signature of a torque model: ``torque_fn(q, w, t, extra) -> τ_B`` (``(..., 3)``, N·m).
#: ``q`` is handed over normalised.  An optional attribute
#: ``torque_fn.jacobian(q, w, t, extra) -> (∂τ/∂δθ, ∂τ/∂ω or None)`` (each ``(..., 3, 3)``)
#: is used by the Jacobians; without it the torque is treated as a known input (zero
#: partials).
TorqueFn = Callable[[np.ndarray, np.ndarray, float, Any], np.ndarray]


# ---------------------------------------------------------------- element-wise helpers
_stack = stack_last  # np.stack(np.broadcast_arrays(*c), axis=-1), faster


def _matvec(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``M v`` for ``M`` ``(3, 3)`` or ``(..., 3, 3)`` and ``v`` ``(..., 3)``, element-wise."""
    return M[..., :, 0] * v[..., None, 0] + M[..., :, 1] * v[..., None, 1] + M[..., :, 2] * v[..., None, 2]


def _inv3(M: np.ndarray) -> np.ndarray:
    """Inverse of ``(..., 3, 3)`` matrices by the adjugate (element-wise, batch-invariant)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    C00, C01, C02 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * C00 + b * C01 + c * C02
    out = np.empty(M.shape)
    out[..., 0, 0] = C00
    out[..., 1, 0] = C01
    out[..., 2, 0] = C02
    out[..., 0, 1] = c * h - b * i
    out[..., 1, 1] = a * i - c * g
    out[..., 2, 1] = b * g - a * h
    out[..., 0, 2] = b * f - c * e
    out[..., 1, 2] = c * d - a * f
    out[..., 2, 2] = a * e - b * d
    return out / det[..., None, None]


def _check_inertia(J) -> np.ndarray:
    J = np.array(J, dtype=float)
    if J.shape[-2:] != (3, 3) or J.ndim not in (2, 3):
        raise ValueError(f"inertia must have shape (3, 3) or (B, 3, 3) [kg m^2], got {J.shape}")
    if not np.allclose(J, np.swapaxes(J, -1, -2), rtol=1e-12, atol=0.0):
        raise ValueError("inertia must be symmetric")
    if np.any(np.linalg.eigvalsh(J) <= 0.0):
        raise ValueError("inertia must be positive definite")
    J.setflags(write=False)
    return J


# ---------------------------------------------------------------- gravity gradient
def gravity_gradient_torque(
    r_eci: np.ndarray, q_BI: np.ndarray, inertia: np.ndarray, mu: float = MU_EARTH
) -> np.ndarray:
    """Gravity-gradient torque [N·m] in body axes, ``(..., 3)``::

        τ = 3 μ / |r|⁵  r_B × (J r_B),   r_B = A(q_BI) r_eci

    ``r_eci`` [m] ``(..., 3)`` (geocentric position), ``q_BI`` ``(..., 4)`` unit,
    ``inertia`` [kg·m²] ``(3, 3)`` or ``(..., 3, 3)``, ``mu`` [m³/s²].
    (M&C eq. 3.155; Hughes 1986, eq. 8.1-10.)  For a principal axis ``a`` tilted by θ from
    nadir towards principal axis ``b`` the magnitude is ``3μ/|r|³ |J_a − J_b| sin θ cos θ``.
    """
    J = np.asarray(inertia, dtype=float)
    r = np.asarray(r_eci, dtype=float)
    rb = quat_rotate(q_BI, r)
    r2 = _dot3(r, r)
    k = 3.0 * mu / (r2 * r2 * np.sqrt(r2))
    return _cross(rb, _matvec(J, rb)) * k[..., None]


def gravity_gradient_jacobian(
    r_eci: np.ndarray, q_BI: np.ndarray, inertia: np.ndarray, mu: float = MU_EARTH
) -> tuple[np.ndarray, np.ndarray]:
    """Gravity-gradient torque and its partial w.r.t. the body-frame attitude error δθ.

    With ``q = δq(δθ) ⊗ q_BI`` the body-frame position is ``r_B + [r_B×] δθ`` to first
    order, so::

        ∂τ/∂δθ = 3 μ / |r|⁵ ([r_B×] J − [(J r_B)×]) [r_B×]

    Returns ``(τ (..., 3), ∂τ/∂δθ (..., 3, 3))``; ``∂τ/∂ω = 0``.
    """
    J = np.asarray(inertia, dtype=float)
    r = np.asarray(r_eci, dtype=float)
    rb = quat_rotate(q_BI, r)
    r2 = _dot3(r, r)
    k = 3.0 * mu / (r2 * r2 * np.sqrt(r2))
    Jr = _matvec(J, rb)
    tau = _cross(rb, Jr) * k[..., None]
    Sr = skew(rb)
    M = Sr @ J - skew(Jr)
    return tau, (M @ Sr) * k[..., None, None]


class GravityGradientTorque:
    """Torque model ``τ = 3μ/|r|⁵ r_B × J r_B`` for :class:`RigidBodyAttitude`.

    Call as ``torque(q, w, t, r_eci)``; the ``extra`` argument of the dynamics is the
    geocentric ECI position [m] ``(..., 3)``.  Provides :meth:`jacobian`.
    """

    __slots__ = ("inertia", "mu")

    def __init__(self, inertia: np.ndarray, mu: float = MU_EARTH) -> None:
        self.inertia = _check_inertia(inertia)
        self.mu = float(mu)

    def __repr__(self) -> str:
        return f"GravityGradientTorque(mu={self.mu:.9g})"

    def __call__(self, q: np.ndarray, w: np.ndarray, t: float, r_eci: np.ndarray) -> np.ndarray:
        if r_eci is None:
            raise ValueError("the gravity-gradient torque needs the ECI position r_eci [m]")
        return gravity_gradient_torque(r_eci, q, self.inertia, self.mu)

    def jacobian(self, q: np.ndarray, w: np.ndarray, t: float, r_eci: np.ndarray):
        """``(∂τ/∂δθ (..., 3, 3), None)`` -- the torque does not depend on ω."""
        return gravity_gradient_jacobian(r_eci, q, self.inertia, self.mu)[1], None


def hermite_position(x0: np.ndarray, x1: np.ndarray, dt: float, t0: float = 0.0):
    """Cubic Hermite interpolant ``r(t)`` [m] between orbit states ``x0 = [r0, v0]`` at ``t0``
    and ``x1 = [r1, v1]`` at ``t0 + dt`` (``(..., 6)``), for the ``r_eci`` argument of
    :meth:`RigidBodyAttitude.step` (position error O(dt⁴), i.e. keeps RK4's order).

    ``r(s) = h00 r0 + h10 dt v0 + h01 r1 + h11 dt v1``, ``s = (t − t0)/dt``,
    ``h00 = 2s³ − 3s² + 1``, ``h10 = s³ − 2s² + s``, ``h01 = −2s³ + 3s²``, ``h11 = s³ − s²``.
    """
    x0 = np.asarray(x0, dtype=float)
    x1 = np.asarray(x1, dtype=float)

    def r_of_t(t: float) -> np.ndarray:
        s = (t - t0) / dt
        s2 = s * s
        s3 = s2 * s
        return (
            (2 * s3 - 3 * s2 + 1) * x0[..., :3]
            + ((s3 - 2 * s2 + s) * dt) * x0[..., 3:]
            + (3 * s2 - 2 * s3) * x1[..., :3]
            + ((s3 - s2) * dt) * x1[..., 3:]
        )

    return r_of_t


# ---------------------------------------------------------------- rigid body
# ---------------------------------------------------------------- component-major kernels
# Inside the integrators states are component-major: ``Q`` (4, N), ``W`` (3, N) with the
# batch flattened to N, so every operation runs over contiguous rows (as in
# :mod:`odad.dynamics.orbit`).  A 3x3 matrix is a nested list of Python floats (shared by
# all trials; exact zeros are skipped) or of contiguous (N,) rows (one matrix per trial).
def _to_soa(x: np.ndarray, shape: tuple[int, ...], n: int, d: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(x, shape + (d,)).reshape(n, d).T)


def _from_soa(X: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    return np.ascontiguousarray(X.T).reshape(shape + (X.shape[0],))


def _mat_soa(M: np.ndarray, shape: tuple[int, ...], n: int) -> list:
    if M.ndim == 2:
        return [[float(M[i, j]) for j in range(3)] for i in range(3)]
    Mb = np.broadcast_to(M, shape + (3, 3)).reshape(n, 3, 3)
    return [[np.ascontiguousarray(Mb[:, i, j]) for j in range(3)] for i in range(3)]


def _mv_soa(M: list, x) -> list:
    out = []
    for i in range(3):
        acc = None
        for j in range(3):
            m = M[i][j]
            if isinstance(m, float) and m == 0.0:
                continue
            term = m * x[j]
            acc = term if acc is None else acc + term
        out.append(np.zeros_like(x[0]) if acc is None else acc)
    return out


class _GGPrepared:
    """A stage point's ECI positions in SoA ``R`` (3, N) and ``k = 3 μ / |r|⁵`` (N,)."""

    __slots__ = ("R", "k")

    def __init__(self, R: np.ndarray, k: np.ndarray) -> None:
        self.R, self.k = R, k


def _gg_prep(r_eci: Any, ctx: _Ctx, mu: float) -> _GGPrepared:
    if r_eci is None:
        raise ValueError("the gravity-gradient torque needs the ECI position r_eci [m]")
    R = _to_soa(np.asarray(r_eci, dtype=float), ctx.shape, ctx.n, 3)
    r2 = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    return _GGPrepared(R, 3.0 * mu / (r2 * r2 * np.sqrt(r2)))


def _rotate_soa(Qn: np.ndarray, R: np.ndarray) -> tuple:
    """``A(q) r`` rows from unit ``Qn`` (4, N) and ``R`` (3, N) (as :func:`quat_rotate`)."""
    x, y, z, w = Qn
    v1, v2, v3 = R
    t1 = 2.0 * (v2 * z - v3 * y)
    t2 = 2.0 * (v3 * x - v1 * z)
    t3 = 2.0 * (v1 * y - v2 * x)
    return (v1 + w * t1 - (y * t3 - z * t2), v2 + w * t2 - (z * t1 - x * t3), v3 + w * t3 - (x * t2 - y * t1))


def _gg_soa(Qn: np.ndarray, R: np.ndarray, k: np.ndarray, J: list) -> list:
    """Gravity-gradient torque rows ``k r_B × J r_B`` with ``r_B = A(q) r`` from unit ``Qn``
    (4, N), ECI positions ``R`` (3, N) and ``k = 3 μ / |r|⁵``."""
    b = _rotate_soa(Qn, R)
    h = _mv_soa(J, b)
    return [k * (b[1] * h[2] - b[2] * h[1]), k * (b[2] * h[0] - b[0] * h[2]), k * (b[0] * h[1] - b[1] * h[0])]


def _skew_times(v, J: list) -> list:
    """Entries of ``[v×] J`` (3x3 list) from rows ``v`` and a 3x3 list ``J``."""
    v1, v2, v3 = v
    return [
        [v2 * J[2][j] - v3 * J[1][j] for j in range(3)],
        [v3 * J[0][j] - v1 * J[2][j] for j in range(3)],
        [v1 * J[1][j] - v2 * J[0][j] for j in range(3)],
    ]


def _gyro_partial_soa(w, J: list) -> list:
    """Entries of ``[(Jω)×] − [ω×] J``, the ω-partial of ``−ω × Jω``."""
    h1, h2, h3 = _mv_soa(J, w)
    WJ = _skew_times(w, J)
    return [
        [-WJ[0][0], -h3 - WJ[0][1], h2 - WJ[0][2]],
        [h3 - WJ[1][0], -WJ[1][1], -h1 - WJ[1][2]],
        [-h2 - WJ[2][0], h1 - WJ[2][1], -WJ[2][2]],
    ]


def _gg_partial_soa(Qn: np.ndarray, R: np.ndarray, k: np.ndarray, J: list) -> list:
    """Entries of ``∂τ_gg/∂δθ = k ([r_B×] J − [(J r_B)×]) [r_B×]`` (see
    :func:`gravity_gradient_jacobian`)."""
    b = _rotate_soa(Qn, R)
    c1, c2, c3 = _mv_soa(J, b)
    RJ = _skew_times(b, J)
    M = [
        [RJ[0][0], RJ[0][1] + c3, RJ[0][2] - c2],
        [RJ[1][0] - c3, RJ[1][1], RJ[1][2] + c1],
        [RJ[2][0] + c2, RJ[2][1] - c1, RJ[2][2]],
    ]
    b1, b2, b3 = b
    return [
        [
            k * (M[i][1] * b3 - M[i][2] * b2),
            k * (M[i][2] * b1 - M[i][0] * b3),
            k * (M[i][0] * b2 - M[i][1] * b1),
        ]
        for i in range(3)
    ]


def _xi_t_soa(Qn: np.ndarray, S, c) -> list:
    """Rows of ``c Ξ(n)ᵀ S`` for unit ``Qn`` (4, N), ``S`` four rows ``(6, N)`` and scale ``c``."""
    n1, n2, n3, n4 = (c * x for x in Qn)
    S0, S1, S2, S3 = S
    return [
        n4 * S0 + n3 * S1 - n2 * S2 - n1 * S3,
        n4 * S1 - n3 * S0 + n1 * S2 - n2 * S3,
        n2 * S0 - n1 * S1 + n4 * S2 - n3 * S3,
    ]


class _Ctx:
    """Per-call batch layout: shape, N and the inertias in SoA form."""

    __slots__ = ("shape", "n", "J", "Jinv", "Jgg")

    def __init__(self, dyn: RigidBodyAttitude, shape: tuple[int, ...]) -> None:
        self.shape = shape
        self.n = n = int(np.prod(shape, dtype=np.int64))
        if dyn.inertia.ndim == 2:
            self.J, self.Jinv = dyn._J_soa, dyn._Jinv_soa
        else:
            self.J, self.Jinv = _mat_soa(dyn.inertia, shape, n), _mat_soa(dyn._jinv, shape, n)
        fn = dyn.torque_fn
        self.Jgg = _mat_soa(fn.inertia, shape, n) if isinstance(fn, GravityGradientTorque) else None


# ---------------------------------------------------------------- rigid body
class RigidBodyAttitude:
    """Rigid-body attitude dynamics ``q̇ = ½ Ξ(q) ω``, ``J ω̇ = τ − ω × Jω`` with batched RK4.

    Parameters
    ----------
    inertia : ``(3, 3)`` or ``(B, 3, 3)`` [kg·m²]
        Inertia about the centre of mass in body axes (symmetric positive definite).
    torque_fn : callable or None
        ``torque_fn(q, w, t, extra) -> τ_B`` [N·m] (see :data:`TorqueFn`); ``None`` is
        torque-free motion.  For gravity gradient use :class:`GravityGradientTorque` or
        :meth:`with_gravity_gradient`.
    """

    __slots__ = ("inertia", "torque_fn", "_jinv", "_J_soa", "_Jinv_soa")

    def __init__(self, inertia: np.ndarray, torque_fn: TorqueFn | None = None) -> None:
        self.inertia = _check_inertia(inertia)
        self._jinv = _inv3(self.inertia)
        self._jinv.setflags(write=False)
        self.torque_fn = torque_fn
        if self.inertia.ndim == 2:
            self._J_soa = _mat_soa(self.inertia, (), 1)
            self._Jinv_soa = _mat_soa(self._jinv, (), 1)
        else:
            self._J_soa = self._Jinv_soa = None

    @classmethod
    def with_gravity_gradient(cls, inertia: np.ndarray, mu: float = MU_EARTH) -> RigidBodyAttitude:
        """Dynamics under the gravity-gradient torque of the same inertia (``extra = r_eci``)."""
        return cls(inertia, GravityGradientTorque(inertia, mu))

    def __repr__(self) -> str:
        return f"RigidBodyAttitude(inertia shape={self.inertia.shape}, torque_fn={self.torque_fn!r})"

    # ------------------------------------------------------------ f
    def _layout(self, q: np.ndarray, w: np.ndarray):
        shape = np.broadcast_shapes(q.shape[:-1], w.shape[:-1], self.inertia.shape[:-2])
        ctx = _Ctx(self, shape)
        return ctx, _to_soa(q, shape, ctx.n, 4), _to_soa(w, shape, ctx.n, 3)

    def _f_soa(self, Q: np.ndarray, W: np.ndarray, t: float, extra: Any, ctx: _Ctx):
        q1, q2, q3, q4 = Q
        w1, w2, w3 = W
        dQ = np.empty_like(Q)
        dQ[0] = q4 * w1 + q2 * w3 - q3 * w2
        dQ[1] = q4 * w2 + q3 * w1 - q1 * w3
        dQ[2] = q4 * w3 + q1 * w2 - q2 * w1
        dQ[3] = -(q1 * w1 + q2 * w2 + q3 * w3)
        dQ *= 0.5
        h = _mv_soa(ctx.J, W)
        g = [h[1] * w3 - h[2] * w2, h[2] * w1 - h[0] * w3, h[0] * w2 - h[1] * w1]  # −ω × Jω
        fn = self.torque_fn
        if fn is not None:
            nq = np.sqrt(q1 * q1 + q2 * q2 + q3 * q3 + q4 * q4)
            Qn = Q / nq
            if ctx.Jgg is not None:
                p = extra if isinstance(extra, _GGPrepared) else _gg_prep(extra, ctx, fn.mu)
                tau = _gg_soa(Qn, p.R, p.k, ctx.Jgg)
            else:
                tau = fn(_from_soa(Qn, ctx.shape), _from_soa(W, ctx.shape), t, extra)
                tau = _to_soa(np.asarray(tau, dtype=float), ctx.shape, ctx.n, 3)
            g = [g[0] + tau[0], g[1] + tau[1], g[2] + tau[2]]
        dW = np.empty_like(W)
        dW[0], dW[1], dW[2] = _mv_soa(ctx.Jinv, g)
        return dQ, dW

    def derivative(self, q: np.ndarray, w: np.ndarray, t: float = 0.0, extra: Any = None):
        """``(q̇ (..., 4) [1/s], ω̇ (..., 3) [rad/s²])`` at time ``t`` [s].

        ``extra`` is handed to ``torque_fn`` (the ECI position [m] for gravity gradient).
        """
        q = np.asarray(q, dtype=float)
        w = np.asarray(w, dtype=float)
        ctx, Q, W = self._layout(q, w)
        dQ, dW = self._f_soa(Q, W, t, extra, ctx)
        return _from_soa(dQ, ctx.shape), _from_soa(dW, ctx.shape)

    # ------------------------------------------------------------ Jacobians (AoS)
    def _torque_partials(self, q, w, t, extra, shape):
        """``(∂τ/∂δθ, ∂τ/∂ω or None)`` of ``torque_fn`` at unit ``q`` (zeros if it has no Jacobian)."""
        jac = getattr(self.torque_fn, "jacobian", None)
        if jac is None:
            return np.zeros(shape + (3, 3)), None
        Tth, Tw = jac(q, w, t, extra)
        Tth = np.broadcast_to(Tth, shape + (3, 3))
        return Tth, None if Tw is None else np.broadcast_to(Tw, shape + (3, 3))

    @staticmethod
    def _gyroscopic(J, w, Tw):
        """``[(Jω)×] − [ω×] J (+ ∂τ/∂ω)``: the ω-partial of ``τ − ω × Jω``."""
        Sw = skew(w)
        M = skew(_matvec(J, w)) - Sw @ J
        return M if Tw is None else M + Tw

    def error_state_jacobian(self, q: np.ndarray, w: np.ndarray, t: float = 0.0, extra: Any = None):
        """Continuous-time error-state matrix ``F`` (``(..., 6, 6)``) for ``[δθ, δω]``::

            F = [[ −[ω×],           I₃                          ],
                 [ J⁻¹ ∂τ/∂δθ,  J⁻¹ ([(Jω)×] − [ω×] J + ∂τ/∂ω) ]]

        with ``q = δq(δθ) ⊗ q̂`` (body-frame attitude error, M&C sec. 6.2).
        """
        q = quat_normalize(q)
        w = np.asarray(w, dtype=float)
        shape = np.broadcast_shapes(q.shape[:-1], w.shape[:-1], self.inertia.shape[:-2])
        F = np.zeros(shape + (6, 6))
        F[..., :3, :3] = -skew(w)
        F[..., 0, 3] = F[..., 1, 4] = F[..., 2, 5] = 1.0
        Tth, Tw = self._torque_partials(q, w, t, extra, shape)
        F[..., 3:, :3] = self._jinv @ Tth
        F[..., 3:, 3:] = self._jinv @ self._gyroscopic(self.inertia, w, Tw)
        return F

    def error_state_transition(
        self, q: np.ndarray, w: np.ndarray, dt: float, t: float = 0.0, extra: Any = None, order: int = 2
    ) -> np.ndarray:
        """Cheap transition matrix ``Φ ≈ Σ_{k≤order} (F dt)^k / k!`` (``(..., 6, 6)``) from one
        :meth:`error_state_jacobian` at the start of the step (``order`` 1 or 2).

        Against the exact discrete Jacobian of :meth:`step_with_jacobian` the error is
        O(dt²) per step -- ``½ Ḟ dt²`` from F changing along the step (rates, and the
        attitude in the torque partials) -- and O(dt³) for ``order=2`` when F is constant;
        it costs a fraction (one F, one stacked 6x6 matmul).
        """
        if order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {order}")
        Fd = self.error_state_jacobian(q, w, t, extra) * dt
        Phi = Fd + np.eye(6)
        if order == 2:
            Phi += 0.5 * (Fd @ Fd)
        return Phi

    # ------------------------------------------------------------ integration
    def _prep_extra(self, extra, ctx):
        """Gravity-gradient fast path: the SoA position and ``3μ/|r|⁵`` once per stage point."""
        if ctx.Jgg is not None:
            return _gg_prep(extra, ctx, self.torque_fn.mu)
        return extra

    def _rk4_soa(self, Q, W, dt, t, r_eci, ctx, hook=None):
        """RK4 on the SoA state; ``hook(i, Q_i, W_i, t_i, extra_i)`` sees each stage point.

        Returns the un-normalised ``Q⁺`` and ``W⁺``.
        """
        h2 = 0.5 * dt
        th = t + h2
        if callable(r_eci):
            e0, eh, e1 = (self._prep_extra(r_eci(s), ctx) for s in (t, th, t + dt))
        else:
            e0 = eh = e1 = self._prep_extra(r_eci, ctx)
        f = self._f_soa
        kq1, kw1 = f(Q, W, t, e0, ctx)
        if hook is not None:
            hook(0, Q, W, t, e0)
        Q2, W2 = Q + h2 * kq1, W + h2 * kw1
        kq2, kw2 = f(Q2, W2, th, eh, ctx)
        if hook is not None:
            hook(1, Q2, W2, th, eh)
        Q3, W3 = Q + h2 * kq2, W + h2 * kw2
        kq3, kw3 = f(Q3, W3, th, eh, ctx)
        if hook is not None:
            hook(2, Q3, W3, th, eh)
        Q4, W4 = Q + dt * kq3, W + dt * kw3
        kq4, kw4 = f(Q4, W4, t + dt, e1, ctx)
        if hook is not None:
            hook(3, Q4, W4, t + dt, e1)
        c = dt / 6.0
        kq2 += kq3
        kq2 *= 2.0
        kq2 += kq1
        kq2 += kq4
        kq2 *= c
        kw2 += kw3
        kw2 *= 2.0
        kw2 += kw1
        kw2 += kw4
        kw2 *= c
        return Q + kq2, W + kw2

    @staticmethod
    def _normalize_soa(Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nq = np.sqrt(Q[0] * Q[0] + Q[1] * Q[1] + Q[2] * Q[2] + Q[3] * Q[3])
        return Q / nq, nq

    def step(self, q: np.ndarray, w: np.ndarray, dt: float, r_eci: Any = None, t: float = 0.0):
        """One RK4 step of length ``dt`` [s] from time ``t`` [s]; returns ``(q⁺, ω⁺)``.

        RK4 (M&C sec. 3.3.5 / Montenbruck & Gill sec. 4.1.1) on the 7-state ``(q, ω)``, then
        ``q⁺ ← q⁺/|q⁺|`` (RK4 does not keep the norm).  ``r_eci`` is the ``extra`` argument
        of ``torque_fn``: an array (held constant over the step -- a torque-direction error
        of order n·dt for an orbit of mean motion n) or a callable ``r_eci(t_stage)``
        evaluated at ``t, t + dt/2, t + dt/2, t + dt`` (e.g. :func:`hermite_position`),
        which keeps the fourth order.
        """
        q = np.asarray(q, dtype=float)
        w = np.asarray(w, dtype=float)
        ctx, Q, W = self._layout(q, w)
        Qn, Wn = self._rk4_soa(Q, W, dt, t, r_eci, ctx)
        return _from_soa(self._normalize_soa(Qn)[0], ctx.shape), _from_soa(Wn, ctx.shape)

    def step_with_jacobian(self, q: np.ndarray, w: np.ndarray, dt: float, r_eci: Any = None, t: float = 0.0):
        """RK4 step and its exact Jacobian in multiplicative error-state form.

        Returns ``(q⁺, ω⁺, Φ)`` -- ``q⁺, ω⁺`` bit-identical to :meth:`step` -- with
        ``Φ = ∂(δθ⁺, ω⁺)/∂(δθ, ω)`` (``(..., 6, 6)``) for ``q = δq(δθ) ⊗ q̂`` and
        ``q⁺ = δq(δθ⁺) ⊗ q̂⁺``: the derivative of the *discrete* map :meth:`step`
        (renormalisation included), which keeps an EKF consistent with its own propagation.

        Built like the orbit STM of :mod:`odad.dynamics.orbit`: the variational equations
        of the raw 7-state system run through the same RK4 stages (RK methods commute with
        linearisation).  With ``S = [S_q (4×6); S_ω (3×6)] = ∂(q, ω)/∂(δθ, ω)``::

            S(0) = [[½ Ξ(q̂), 0], [0, I₃]]
            Ṡ_q = ½ Ω(ω) S_q + ½ Ξ(q) S_ω
            Ṡ_ω = J⁻¹ ∂τ/∂δθ · 2 Ξ(q/|q|)ᵀ/|q| · S_q + J⁻¹ ([(Jω)×] − [ω×] J + ∂τ/∂ω) S_ω
            Φ = [[2 Ξ(q̂⁺)ᵀ / |q_raw| · S_q(dt)], [S_ω(dt)]]

        (``δθ = 2 Ξ(n)ᵀ q / |q|`` to first order about a unit ``n``).  ``q̂`` must be unit.
        """
        q = np.asarray(q, dtype=float)
        w = np.asarray(w, dtype=float)
        ctx, Q, W = self._layout(q, w)
        n, shape = ctx.n, ctx.shape
        # S in component-major layout: S_q (4, 6, N), S_ω (3, 6, N)
        S0q = np.zeros((4, 6, n))
        S0q[:, :3] = 0.5 * xi_matrix(Q.T).transpose(1, 2, 0)
        S0w = np.zeros((3, 6, n))
        S0w[0, 3] = S0w[1, 4] = S0w[2, 5] = 1.0
        acc = [np.zeros_like(S0q), np.zeros_like(S0w)]
        cur = [S0q, S0w]
        h2 = 0.5 * dt
        stage_next = (h2, h2, dt)
        weights = (1.0, 2.0, 2.0, 1.0)

        def hook(i, Qs, Ws, ts, es):
            Kq, Kw = self._variational_soa(Qs, Ws, ts, es, cur[0], cur[1], ctx)
            acc[0] += weights[i] * Kq
            acc[1] += weights[i] * Kw
            if i < 3:
                cur[0] = S0q + stage_next[i] * Kq
                cur[1] = S0w + stage_next[i] * Kw

        Q_raw, Wn = self._rk4_soa(Q, W, dt, t, r_eci, ctx, hook)
        Qn, nq = self._normalize_soa(Q_raw)
        c = dt / 6.0
        Sq_end = S0q + c * acc[0]
        Sw_end = S0w + c * acc[1]
        P = np.empty((6, 6, n))
        P[0], P[1], P[2] = _xi_t_soa(Qn, Sq_end, 2.0 / nq)
        P[3:] = Sw_end
        Phi = np.ascontiguousarray(P.transpose(2, 0, 1)).reshape(shape + (6, 6))
        return _from_soa(Qn, shape), _from_soa(Wn, shape), Phi

    def _variational_soa(self, Qs, Ws, ts, es, Sq, Sw, ctx):
        """``F₇ S`` at a stage point, component-major (see :meth:`step_with_jacobian`)::

            K_q = ½ (Ω(ω) S_q + Ξ(q) S_ω)
            K_ω = J⁻¹ ([(Jω)×] − [ω×]J + ∂τ/∂ω) S_ω + J⁻¹ ∂τ/∂δθ · 2 Ξ(n)ᵀ/|q| · S_q

        with rows of shape (6, N); returns ``(K_q (4, 6, N), K_ω (3, 6, N))``.
        """
        q1, q2, q3, q4 = Qs
        w1, w2, w3 = Ws
        S0, S1, S2, S3 = Sq
        T0, T1, T2 = Sw
        Kq = np.empty_like(Sq)
        Kq[0] = w3 * S1 - w2 * S2 + w1 * S3 + (q4 * T0 - q3 * T1 + q2 * T2)
        Kq[1] = w1 * S2 - w3 * S0 + w2 * S3 + (q3 * T0 + q4 * T1 - q1 * T2)
        Kq[2] = w2 * S0 - w1 * S1 + w3 * S3 + (q1 * T1 - q2 * T0 + q4 * T2)
        Kq[3] = -(w1 * S0 + w2 * S1 + w3 * S2) - (q1 * T0 + q2 * T1 + q3 * T2)
        Kq *= 0.5
        G = _mv_soa(_gyro_partial_soa(Ws, ctx.J), Sw)
        fn = self.torque_fn
        jac = getattr(fn, "jacobian", None)
        if jac is not None:
            Qn, nq = self._normalize_soa(Qs)
            if ctx.Jgg is not None:
                Tth, Tw = _gg_partial_soa(Qn, es.R, es.k, ctx.Jgg), None
            else:
                Tth_a, Tw_a = self._torque_partials(
                    _from_soa(Qn, ctx.shape), _from_soa(Ws, ctx.shape), ts, es, ctx.shape
                )
                Tth = _mat_soa(Tth_a, ctx.shape, ctx.n)
                Tw = None if Tw_a is None else _mat_soa(Tw_a, ctx.shape, ctx.n)
            D = _mv_soa(Tth, _xi_t_soa(Qn, Sq, 2.0 / nq))
            G = [G[0] + D[0], G[1] + D[1], G[2] + D[2]]
            if Tw is not None:
                E = _mv_soa(Tw, Sw)
                G = [G[0] + E[0], G[1] + E[1], G[2] + E[2]]
        Kw = np.empty_like(Sw)
        Kw[0], Kw[1], Kw[2] = _mv_soa(ctx.Jinv, G)
        return Kq, Kw

    def propagate(
        self, q0: np.ndarray, w0: np.ndarray, dt: float, n_steps: int, r_eci: Any = None, t0: float = 0.0
    ):
        """``n_steps`` RK4 steps; returns ``(q (n+1, ..., 4), ω (n+1, ..., 3))``, time first.

        Same arithmetic as repeated :meth:`step` calls; ``r_eci`` as in :meth:`step` (a
        callable of absolute time is the useful case).  Loops over time, not over trials.
        """
        q = np.asarray(q0, dtype=float)
        w = np.asarray(w0, dtype=float)
        ctx, Q, W = self._layout(q, w)
        n_steps = int(n_steps)
        Qs = np.empty((n_steps + 1, 4, ctx.n))
        Ws = np.empty((n_steps + 1, 3, ctx.n))
        Qs[0], Ws[0] = Q, W
        for k in range(n_steps):
            Q, W = self._rk4_soa(Q, W, dt, t0 + k * dt, r_eci, ctx)
            Q = self._normalize_soa(Q)[0]
            Qs[k + 1], Ws[k + 1] = Q, W
        T = n_steps + 1
        q_out = np.ascontiguousarray(Qs.transpose(0, 2, 1)).reshape((T,) + ctx.shape + (4,))
        w_out = np.ascontiguousarray(Ws.transpose(0, 2, 1)).reshape((T,) + ctx.shape + (3,))
        return q_out, w_out

    # ------------------------------------------------------------ invariants
    def kinetic_energy(self, w: np.ndarray) -> np.ndarray:
        """Rotational kinetic energy ``T = ½ ωᵀ J ω`` [J], shape ``(...)``."""
        w = np.asarray(w, dtype=float)
        return 0.5 * _dot3(w, _matvec(self.inertia, w))

    def angular_momentum_inertial(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Angular momentum in inertial components ``h_I = A(q)ᵀ J ω`` [N·m·s], ``(..., 3)``."""
        w = np.asarray(w, dtype=float)
        return quat_rotate(quat_conjugate(q), _matvec(self.inertia, w))
