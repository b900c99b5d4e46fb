r"""Batched quaternion algebra for attitude determination (numpy, batch-invariant).

Convention (Markley & Crassidis 2014, *Fundamentals of Spacecraft Attitude Determination
and Control*, ch. 2; Shuster 1993, "A survey of attitude representations")
---------------------------------------------------------------------------------------
* **Scalar last**: ``q = [q1, q2, q3, q4] = [e sin(θ/2), cos(θ/2)]`` with ``q_v = q[..., :3]``
  and ``q4 = q[..., 3]``; arrays of shape ``(..., 4)`` (``(B, 4)`` over trials, or ``(4,)``).
* **Attitude quaternion** ``q_BI``: its attitude matrix maps *inertial components to body
  components*, ``v_B = A(q) v_I``, with (M&C eq. 2.125)

      A(q) = (q4² − |q_v|²) I₃ + 2 q_v q_vᵀ − 2 q4 [q_v×]
           = cos θ I₃ − sin θ [e×] + (1 − cos θ) e eᵀ,

  i.e. the *passive* (frame) rotation by θ about e.  ``[v×]`` is the cross-product matrix,
  ``[v×] w = v × w`` (see :func:`skew`).
* **Composition** in Shuster's "natural" order (M&C eq. 2.82):

      q ⊗ p = [q4 p_v + p4 q_v − q_v × p_v ;  q4 p4 − q_v · p_v],   A(q ⊗ p) = A(q) A(p),

  so ``q_CI = q_CB ⊗ q_BI``.  (Hamilton's product has ``+ q_v × p_v``: ``q ⊗ p`` equals the
  Hamilton product ``p · q``.)
* **Kinematics** with ω the angular velocity of B relative to I, in body components [rad/s]:
  ``q̇ = ½ Ω(ω) q = ½ Ξ(q) ω = ½ [ω; 0] ⊗ q`` (M&C eqs. 3.20-3.21).
* **Multiplicative error** (M&C sec. 6.2): ``q_true = δq(δθ) ⊗ q_est`` with
  ``δq(δθ) ≈ [δθ/2, 1]``; δθ [rad] is a small rotation *in the body frame of the estimate*,
  ``A(q_true) ≈ (I₃ − [δθ×]) A(q_est)``.

Mapping to ``scipy.spatial.transform.Rotation`` (scalar-last, Hamilton, *active*)
--------------------------------------------------------------------------------
scipy reads the same four numbers but as an active rotation matrix
``R = Rotation.from_quat(q).as_matrix() = cos θ I + sin θ [e×] + (1 − cos θ) e eᵀ``, so

    A(q) = R(q)ᵀ = Rotation.from_quat(q).inv().as_matrix(),
    quat_rotate(q, v) = A(q) v = Rotation.from_quat(q).apply(v, inverse=True),
    quat_from_rotvec(φ) == Rotation.from_rotvec(φ).as_quat()        (same numbers),
    q ⊗ p  ↔  Rotation.from_quat(p) * Rotation.from_quat(q)          (order reversed),
    dcm_to_quat(A) == ±Rotation.from_matrix(A.T).as_quat().

These identities are checked in ``tests/test_quaternion.py``.

Batch invariance
----------------
Every product is written element-wise (no BLAS matmul or einsum over the batch), so a
trial's result is bit-identical whatever the number of trials in the call.
"""

from __future__ import annotations

import numpy as np

from .vec3 import stack_last

__all__ = [
    "attitude_error_angle",
    "attitude_error_quat",
    "attitude_error_vector",
    "dcm_to_quat",
    "grp_from_quat",
    "omega_matrix",
    "quat_canonical",
    "quat_conjugate",
    "quat_exp_step",
    "quat_from_grp",
    "quat_from_rotvec",
    "quat_identity",
    "quat_multiply",
    "quat_normalize",
    "quat_rotate",
    "quat_to_dcm",
    "quat_to_rotvec",
    "skew",
    "xi_matrix",
]

# Below this rotation angle [rad] the sin(θ/2)/θ and θ/sin(θ/2) ratios use their Taylor
# series (relative truncation error < 1e-26).
_SMALL_ANGLE = 1e-5


def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _norm3(v: np.ndarray) -> np.ndarray:
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])


_stack = stack_last  # np.stack(np.broadcast_arrays(*c), axis=-1), faster


def quat_identity(batch_shape: int | tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternion ``[0, 0, 0, 1]`` of shape ``batch_shape + (4,)``."""
    shape = (batch_shape,) if isinstance(batch_shape, int) else tuple(batch_shape)
    q = np.zeros(shape + (4,))
    q[..., 3] = 1.0
    return q


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v×]`` (``(..., 3, 3)``) with ``[v×] w = v × w``::

        [v×] = [[  0, −v3,  v2],
                [ v3,   0, −v1],
                [−v2,  v1,   0]]

    (Markley & Crassidis 2014, ch. 2.)
    """
    v = _f(v)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def quat_multiply(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Shuster product ``q ⊗ p`` (``(..., 4)``, broadcasting), with ``A(q ⊗ p) = A(q) A(p)``::

        q ⊗ p = [q4 p_v + p4 q_v − q_v × p_v ;  q4 p4 − q_v · p_v]

    (M&C eq. 2.82; Shuster 1993.)
    """
    q, p = _f(q), _f(p)
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    p1, p2, p3, p4 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    return _stack(
        q4 * p1 + p4 * q1 - (q2 * p3 - q3 * p2),
        q4 * p2 + p4 * q2 - (q3 * p1 - q1 * p3),
        q4 * p3 + p4 * q3 - (q1 * p2 - q2 * p1),
        q4 * p4 - (q1 * p1 + q2 * p2 + q3 * p3),
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate ``q* = [−q_v, q4]``; for a unit quaternion the inverse, ``A(q*) = A(q)ᵀ``."""
    q = _f(q)
    out = -q
    out[..., 3] = q[..., 3]
    return out


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """``q / |q|`` (``(..., 4)``).  A zero quaternion gives NaN (a diverged trial, not a crash)."""
    q = _f(q)
    n = np.sqrt(q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3])
    with np.errstate(invalid="ignore", divide="ignore"):
        return q / n[..., None]


def quat_canonical(q: np.ndarray) -> np.ndarray:
    """``q`` or ``−q`` (the same attitude), chosen with ``q4 ≥ 0`` (rotation angle ≤ π)."""
    q = _f(q)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Attitude matrix ``A(q)`` (``(..., 3, 3)``), ``v_B = A v_I`` (M&C eq. 2.125)::

        A = (q4² − |q_v|²) I₃ + 2 q_v q_vᵀ − 2 q4 [q_v×]

    ``q`` should be unit; a non-unit ``q`` gives ``|q|²`` times a rotation.
    """
    q = _f(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    A = np.empty(q.shape[:-1] + (3, 3))
    A[..., 0, 0] = ww + xx - yy - zz
    A[..., 0, 1] = 2.0 * (xy + wz)
    A[..., 0, 2] = 2.0 * (xz - wy)
    A[..., 1, 0] = 2.0 * (xy - wz)
    A[..., 1, 1] = ww - xx + yy - zz
    A[..., 1, 2] = 2.0 * (yz + wx)
    A[..., 2, 0] = 2.0 * (xz + wy)
    A[..., 2, 1] = 2.0 * (yz - wx)
    A[..., 2, 2] = ww - xx - yy + zz
    return A


def dcm_to_quat(A: np.ndarray) -> np.ndarray:
    """Unit quaternion (``q4 ≥ 0``) of an attitude matrix ``A`` (``(..., 3, 3)``), Shepperd's method.

    From the entries of :func:`quat_to_dcm`::

        4 q4² = 1 + tr A,          4 q_i² = 1 + 2 A_ii − tr A,
        4 q4 q1 = A23 − A32,       4 q1 q2 = A12 + A21,
        4 q4 q2 = A31 − A13,       4 q1 q3 = A13 + A31,
        4 q4 q3 = A12 − A21,       4 q2 q3 = A23 + A32.

    The column built from the largest of ``(tr A, A11, A22, A33)`` (the largest |q_i|) is
    used and normalised, which is well conditioned for every attitude (Shepperd 1978,
    J. Guidance Control 1(3); M&C sec. 2.9.3).  A slightly non-orthogonal ``A`` gives the
    quaternion of a nearby rotation.
    """
    A = _f(A)
    a11, a12, a13 = A[..., 0, 0], A[..., 0, 1], A[..., 0, 2]
    a21, a22, a23 = A[..., 1, 0], A[..., 1, 1], A[..., 1, 2]
    a31, a32, a33 = A[..., 2, 0], A[..., 2, 1], A[..., 2, 2]
    tr = a11 + a22 + a33
    # candidate (unnormalised) quaternions, each equal to 4 q_k * q
    c4 = _stack(a23 - a32, a31 - a13, a12 - a21, 1.0 + tr)
    c1 = _stack(1.0 + 2.0 * a11 - tr, a12 + a21, a13 + a31, a23 - a32)
    c2 = _stack(a12 + a21, 1.0 + 2.0 * a22 - tr, a23 + a32, a31 - a13)
    c3 = _stack(a13 + a31, a23 + a32, 1.0 + 2.0 * a33 - tr, a12 - a21)
    k = np.argmax(np.stack([a11, a22, a33, tr], axis=-1), axis=-1)[..., None]
    q = np.where(k == 0, c1, np.where(k == 1, c2, np.where(k == 2, c3, c4)))
    return quat_canonical(quat_normalize(q))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A(q) v`` (``(..., 3)``): inertial components ``v`` → body components, unit ``q``.

    Evaluated without forming A (M&C eq. 2.124 rearranged)::

        A(q) v = v + 2 q4 (v × q_v) + 2 q_v × (q_v × v)
    """
    q, v = _f(q), _f(v)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    v1, v2, v3 = v[..., 0], v[..., 1], v[..., 2]
    # t = 2 (v × q_v)
    t1 = 2.0 * (v2 * z - v3 * y)
    t2 = 2.0 * (v3 * x - v1 * z)
    t3 = 2.0 * (v1 * y - v2 * x)
    # A v = v + q4 t − q_v × t      (since 2 q_v × (q_v × v) = −q_v × t)
    return _stack(
        v1 + w * t1 - (y * t3 - z * t2),
        v2 + w * t2 - (z * t1 - x * t3),
        v3 + w * t3 - (x * t2 - y * t1),
    )


def quat_from_rotvec(phi: np.ndarray) -> np.ndarray:
    """Quaternion of the rotation vector ``φ = θ e`` [rad] (``(..., 3)`` → ``(..., 4)``)::

        δq(φ) = [sin(θ/2) φ/θ ;  cos(θ/2)],   A(δq(φ)) = I − sin θ [e×] + (1 − cos θ)[e×]²

    so ``A(δq(φ)) ≈ I₃ − [φ×]`` for small φ.  Small-angle safe (Taylor series of
    ``sin(θ/2)/θ`` below 1e-5 rad; exact identity at φ = 0).
    """
    phi = _f(phi)
    th = _norm3(phi)
    small = th < _SMALL_ANGLE
    th_safe = np.where(small, 1.0, th)
    t2 = th * th
    k = np.where(small, 0.5 - t2 / 48.0, np.sin(0.5 * th_safe) / th_safe)
    return _stack(k * phi[..., 0], k * phi[..., 1], k * phi[..., 2], np.cos(0.5 * th))


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector ``φ = θ e`` [rad] (|φ| ≤ π) of a unit quaternion; inverse of
    :func:`quat_from_rotvec` (``q`` and ``−q`` give the same φ)::

        θ = 2 atan2(|q_v|, |q4|),   φ = sign(q4) θ q_v / |q_v|

    Small-angle safe: ``θ/|q_v| → 2/q4 (1 − |q_v|²/(3 q4²))`` below ``|q_v| < 5e-6``.
    """
    q = quat_canonical(q)
    s = _norm3(q)
    c = q[..., 3]
    small = s < 0.5 * _SMALL_ANGLE
    s_safe = np.where(small, 1.0, s)
    c_safe = np.where(small, c, 1.0)
    series = (2.0 / c_safe) * (1.0 - s * s / (3.0 * c_safe * c_safe))
    k = np.where(small, series, 2.0 * np.arctan2(s, c) / s_safe)
    return q[..., :3] * k[..., None]


def omega_matrix(omega: np.ndarray) -> np.ndarray:
    """``Ω(ω)`` (``(..., 4, 4)``) with ``q̇ = ½ Ω(ω) q``::

        Ω(ω) = [[−[ω×], ω],
                [ −ωᵀ,  0]]

    (M&C eq. 3.21.)
    """
    w = _f(omega)
    O = np.zeros(w.shape[:-1] + (4, 4))
    O[..., :3, :3] = -skew(w)
    O[..., :3, 3] = w
    O[..., 3, :3] = -w
    return O


def xi_matrix(q: np.ndarray) -> np.ndarray:
    """``Ξ(q)`` (``(..., 4, 3)``) with ``q̇ = ½ Ξ(q) ω`` (M&C eq. 3.20)::

        Ξ(q) = [[q4 I₃ + [q_v×]],
                [      −q_vᵀ   ]]

    For unit ``q``: ``Ξᵀ Ξ = I₃`` and ``Ξᵀ q = 0``; ``2 Ξ(q̂)ᵀ q`` is the first-order
    multiplicative error vector of ``q`` relative to ``q̂`` (vector part of ``q ⊗ q̂*`` × 2).
    """
    q = _f(q)
    X = np.zeros(q.shape[:-1] + (4, 3))
    X[..., :3, :] = skew(q[..., :3])
    X[..., 0, 0] = X[..., 1, 1] = X[..., 2, 2] = q[..., 3]
    X[..., 3, :] = -q[..., :3]
    return X


def quat_exp_step(q: np.ndarray, omega: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
    """Exact propagation of ``q̇ = ½ Ω(ω) q`` over ``dt`` [s] for a constant body rate ω [rad/s]::

        q⁺ = [cos(|ω|Δt/2) I₄ + sin(|ω|Δt/2)/|ω| Ω(ω)] q = δq(ω Δt) ⊗ q

    (M&C eq. 3.26; the matrix exponential of ½ Ω(ω) Δt), evaluated as a quaternion product
    with :func:`quat_from_rotvec`, so it is small-rate safe and keeps ``|q|``.
    ``q`` ``(..., 4)``, ``omega`` ``(..., 3)``, ``dt`` scalar or broadcastable to ``(...)``.
    """
    phi = _f(omega) * np.asarray(dt, dtype=float)[..., None]
    return quat_multiply(quat_from_rotvec(phi), q)


def attitude_error_quat(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Error quaternion ``δq = q_true ⊗ q_est*`` (so ``q_true = δq ⊗ q_est``), canonical (``δq4 ≥ 0``)."""
    return quat_canonical(quat_multiply(q_true, quat_conjugate(q_est)))


def attitude_error_vector(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Multiplicative attitude error δθ [rad] (``(..., 3)``), body frame of the estimate.

    Defined by ``q_true = δq(δθ) ⊗ q_est`` (M&C sec. 6.2): ``δθ`` is the rotation vector of
    ``δq = q_true ⊗ q_est*`` (exact, |δθ| ≤ π), so ``A(q_true) ≈ (I₃ − [δθ×]) A(q_est)`` and
    a filter's correction is applied as ``q_est ← δq(δθ) ⊗ q_est``.
    """
    return quat_to_rotvec(attitude_error_quat(q_est, q_true))


def attitude_error_angle(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Total rotation angle [rad, in [0, π]] between two attitudes, ``|δθ|``, shape ``(...)``.

    ``2 atan2(|δq_v|, |δq4|)`` -- accurate for small and large angles alike.
    """
    dq = attitude_error_quat(q_est, q_true)
    return 2.0 * np.arctan2(_norm3(dq), np.abs(dq[..., 3]))


def _grp_f(a: float, f: float | None) -> tuple[float, float]:
    a = float(a)
    f = 2.0 * (a + 1.0) if f is None else float(f)
    if f <= 0.0 or not 0.0 <= a <= 1.0:
        raise ValueError(f"generalised Rodrigues parameters need 0 <= a <= 1 and f > 0, got a={a}, f={f}")
    return a, f


def grp_from_quat(dq: np.ndarray, a: float = 1.0, f: float | None = None) -> np.ndarray:
    """Generalised Rodrigues parameters of an (error) quaternion (Crassidis & Markley 2003,
    "Unscented filtering for spacecraft attitude estimation", J. Guid. Control Dyn. 26(4),
    eq. 14)::

        δp = f δq_v / (a + δq4),      f = 2 (a + 1) by default,

    so that ``δp ≈ δθ`` for small errors (``a = 0, f = 1``: Gibbs vector; ``a = 1, f = 1``:
    modified Rodrigues parameters; the USQUE default ``a = 1, f = 4`` gives ``4 tan(θ/4) e``).
    ``δq`` is used as given (not sign-flipped); it must not be ``δq4 = −a``.
    """
    a, f = _grp_f(a, f)
    dq = _f(dq)
    return dq[..., :3] * (f / (a + dq[..., 3]))[..., None]


def quat_from_grp(p: np.ndarray, a: float = 1.0, f: float | None = None) -> np.ndarray:
    """Inverse of :func:`grp_from_quat` (Crassidis & Markley 2003, eq. 16)::

        δq4 = (−a |δp|² + f √(f² + (1 − a²)|δp|²)) / (f² + |δp|²)
        δq_v = (a + δq4) δp / f

    Round trip ``quat_from_grp(grp_from_quat(q)) = q`` holds for every unit ``q`` with
    ``q4 > −a`` when the root above is the one taken, i.e. for ``q4 ≥ 0`` (all a) and for
    every ``q4 > −1`` when ``a = 1``.
    """
    a, f = _grp_f(a, f)
    p = _f(p)
    p2 = p[..., 0] * p[..., 0] + p[..., 1] * p[..., 1] + p[..., 2] * p[..., 2]
    q4 = (-a * p2 + f * np.sqrt(f * f + (1.0 - a * a) * p2)) / (f * f + p2)
    k = (a + q4) / f
    return _stack(k * p[..., 0], k * p[..., 1], k * p[..., 2], q4)
