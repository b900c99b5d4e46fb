"""Compiled trial steps of orbit + attitude from a magnetometer and a gyro (``serial``,
``parallel``, ``hybrid``, ``multirate``, ``mag-attitude``; the multiplicative EKF).

:func:`segment` advances every trial through steps k0 … k1 − 1 of the trial loop, with the
equations and the order of :class:`odad.simulation.SpacecraftWorld` (attitude under gravity
gradient at every step, the gyro, the orbit and the magnetometer at orbit steps) and
:class:`odad.estimators.mag_gyro.MagGyroFilter` (the attitude block propagated with the gyro at
every step, the orbit block at orbit steps; the serial |B| + attitude updates or the joint
update, or between the multi-rate filter's long periods the Schmidt update of
:func:`_schmidt_update`; the hybrid's switch), then the trial loop's evaluation at orbit steps.
Within a step the world advances every trial first, then the estimator every trial (so that the
estimator's CPU can be timed apart, ``cpu_estimator_s``).  The same numbers as the numpy path, to
rounding.

Error state [δr, δv, δθ, δβ] (12); the covariance kept as the blocks Po (orbit), Pa
(attitude, bias) and Poa; the joint state x = [r, v, q, β].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core import (
    CLOCK_MONOTONIC,
    CLOCK_THREAD_CPUTIME,
    FIELD_BLOCK,
    _qmul4,
    _rotvec_q4,
    add_estimator_cpu,
    attitude_error,
    attitude_reset,
    cholesky,
    earth_rotation,
    field,
    field_and_gradient,
    fields_of,
    gravity_gradient_torque,
    gyro_attitude_stm,
    joseph_update,
    left_mul,
    nees,
    propagate_att_cov_into,
    propagate_cov_into,
    propagate_cov_rows,
    q_from_rotvec,
    q_to_dcm,
    qnormalize,
    qrot,
    read_clock,
    right_mul_att_t,
    right_mul_t,
    rigid_body_step,
    rigid_body_step_into,
    rk4_orbit_into,
    rotate,
    rotate_t,
    rtn_matrix,
    sequential_update,
    skew_into,
    solve_small,
    symmetrize,
    taylor2_stm,
)

REASON_NAN, REASON_NOT_PD, REASON_BOUND = 1, 2, 3
TRIAL_BLOCK = 64  # trials through a segment together (segment)
DEG = math.pi / 180.0
SCALES = (1e-3, 1.0, 1.0 / DEG, 1.0 / (DEG / 3600.0))  # pos km, vel m/s, att deg, bias deg/h


@njit(cache=True, error_model="numpy")
def _field_eci(Rm, r_eci, f, out):
    _field_eci_into(Rm, r_eci, f, out, np.empty(3), np.empty(3))


@njit(cache=True, error_model="numpy")
def _field_eci_into(Rm, r_eci, f, out, r_e, b):
    """The truth field in ECI at ``r_eci`` (its first 3 entries) with the caller's scratch
    ``r_e``, ``b`` (3,)."""
    rotate(Rm, r_eci, r_e)
    field(r_e, f, b)
    rotate_t(Rm, b, out)


@njit(cache=True, error_model="numpy")
def _field_and_gradient_eci(Rm, r_eci, f, B_I, G_I):
    _field_and_gradient_eci_into(Rm, r_eci, f, B_I, G_I, np.empty(3), np.empty(3), np.empty((3, 3)),
                                 np.empty((3, 3)))


@njit(cache=True, error_model="numpy")
def _field_and_gradient_eci_into(Rm, r_eci, f, B_I, G_I, r_e, b, G, tmp):
    """Field and gradient in ECI at ``r_eci`` (its first 3 entries) with the caller's scratch
    ``r_e``, ``b`` (3,), ``G``, ``tmp`` (3, 3)."""
    rotate(Rm, r_eci, r_e)
    field_and_gradient(r_e, f, b, G)
    rotate_t(Rm, b, B_I)
    for i in range(3):  # Rᵀ G R in loops (no BLAS call at 3 × 3)
        for j in range(3):
            tmp[i, j] = Rm[0, i] * G[0, j] + Rm[1, i] * G[1, j] + Rm[2, i] * G[2, j]
    for i in range(3):
        for j in range(3):
            G_I[i, j] = tmp[i, 0] * Rm[0, j] + tmp[i, 1] * Rm[1, j] + tmp[i, 2] * Rm[2, j]


@njit(cache=True, error_model="numpy")
def _gathered_field(F, iu, Rm, B_I, G_I, b, G, tmp):
    """Column ``iu`` of :func:`~odad.kernels.core.field_and_gradient_batch`'s rows ``F`` (8, n)
    as the ECI field ``B_I`` and gradient ``G_I`` (the operations of
    :func:`_field_and_gradient_eci_into` after its field call)."""
    b[0], b[1], b[2] = F[0, iu], F[1, iu], F[2, iu]
    r3, r4, r5, r6, r7 = F[3, iu], F[4, iu], F[5, iu], F[6, iu], F[7, iu]
    G[0, 0], G[0, 1], G[0, 2] = r3, r4, r5
    G[1, 0], G[1, 1], G[1, 2] = r4, r6, r7
    G[2, 0], G[2, 1], G[2, 2] = r5, r7, -(r3 + r6)
    rotate_t(Rm, b, B_I)
    for i in range(3):
        for j in range(3):
            tmp[i, j] = Rm[0, i] * G[0, j] + Rm[1, i] * G[1, j] + Rm[2, i] * G[2, j]
    for i in range(3):
        for j in range(3):
            G_I[i, j] = tmp[i, 0] * Rm[0, j] + tmp[i, 1] * Rm[1, j] + tmp[i, 2] * Rm[2, j]


@njit(cache=True, error_model="numpy")
def _assemble(Po, Pa, Poa, P):
    for i in range(6):
        for j in range(6):
            P[i, j] = Po[i, j]
            P[6 + i, 6 + j] = Pa[i, j]
            P[i, 6 + j] = Poa[i, j]
            P[6 + i, j] = Poa[j, i]


@njit(cache=True, error_model="numpy")
def _dynamic_step(q, w, r_hat, dt, Jf, kk, jinv, mu, Phi):
    """``mag-attitude``: the rate propagated by Euler's equations under the gravity-gradient torque
    at the estimated position, and Φ = I + FΔt + (FΔt)²/2 from the continuous error-state
    matrix F of :meth:`odad.dynamics.attitude.RigidBodyAttitude.error_state_jacobian` with the
    torque's attitude partial (:func:`odad.dynamics.attitude.gravity_gradient_jacobian`), in
    place (:class:`odad.estimators.attitude_models.DynamicAttitudePropagation`)."""
    rb = np.empty(3)
    qrot(q, r_hat, rb)
    r2 = r_hat[0] * r_hat[0] + r_hat[1] * r_hat[1] + r_hat[2] * r_hat[2]
    kg = 3.0 * mu / (r2 * r2 * math.sqrt(r2))
    Jr = np.empty(3)
    Jw = np.empty(3)
    for c in range(3):
        Jr[c] = Jf[c] * rb[c]
        Jw[c] = Jf[c] * w[c]
    Sr = np.zeros((3, 3))
    skew_into(rb, Sr, 0, 0)
    SJr = np.zeros((3, 3))
    skew_into(Jr, SJr, 0, 0)
    Sw = np.zeros((3, 3))
    skew_into(w, Sw, 0, 0)
    SJw = np.zeros((3, 3))
    skew_into(Jw, SJw, 0, 0)
    Mt = np.empty((3, 3))
    G = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            Mt[r, c] = Sr[r, c] * Jf[c] - SJr[r, c]  # [r_B×] J − [(J r_B)×]
            G[r, c] = SJw[r, c] - Sw[r, c] * Jf[c]  # [(Jω)×] − [ω×] J
    Tth = (Mt @ Sr) * kg
    F = np.zeros((6, 6))
    for r in range(3):
        for c in range(3):
            F[r, c] = -Sw[r, c] * dt
            F[3 + r, c] = jinv[r] * Tth[r, c] * dt
            F[3 + r, 3 + c] = jinv[r] * G[r, c] * dt
        F[r, 3 + r] = dt
    FF = F @ F
    for r in range(6):
        for c in range(6):
            Phi[r, c] = 0.5 * FF[r, c] + F[r, c] + (1.0 if r == c else 0.0)
    tau = np.empty(3)
    gravity_gradient_torque(r_hat, q, Jf, mu, tau)
    rigid_body_step(q, w, dt, tau, kk, jinv)


@njit(cache=True, error_model="numpy")
def _apply_joint(xo, q, beta, dx):
    """x ⊕ δx for the joint state (rotation-vector attitude error)."""
    qn = np.empty(4)
    for c in range(6):
        xo[c] += dx[c]
    attitude_reset(q, dx[6:9], qn)
    q[:] = qn
    for c in range(3):
        beta[c] += dx[9 + c]


@njit(cache=True, error_model="numpy")
def _joint_update(xo, q, beta, Po, Pa, Poa, y, H, R, reject, thr):
    """The joint (parallel) EKF update of one trial, written back into the blocks; with
    ``reject`` the prior is kept when the NIS exceeds ``thr`` (χ² rejection).  Returns
    (NIS, S, rejected)."""
    Pj = np.empty((12, 12))
    _assemble(Po, Pa, Poa, Pj)
    dx = np.empty(12)
    diagonal = True
    for i in range(R.shape[0]):
        for j in range(R.shape[0]):
            if i != j and R[i, j] != 0.0:
                diagonal = False
    if diagonal:  # the scalar-sequential form of the same update (O(m n²)); Pj is already a
        nis, S = sequential_update(Pj, y, H, R, dx)  # copy: a rejected update writes nothing back
        if reject and nis > thr:
            return nis, S, True
    else:
        nis, S = joseph_update(dx, Pj, y, H, R, dx)
        if reject and nis > thr:
            return nis, S, True
    _apply_joint(xo, q, beta, dx)
    for r in range(6):
        for c in range(6):
            Po[r, c] = Pj[r, c]
            Pa[r, c] = Pj[6 + r, 6 + c]
            Poa[r, c] = Pj[r, 6 + c]
    return nis, S, False


@njit(cache=True, error_model="numpy")
def _finite_sum(X):
    """True when every entry of ``X`` (2-d) is finite, read as a sum: a finite sum has only
    finite terms; a non-finite one (a NaN, an infinity or an overflow) is checked entry by entry,
    so the answer is exact."""
    n, m = X.shape
    s0 = s1 = 0.0
    for i in range(0, n - 1, 2):
        for j in range(m):
            s0 += X[i, j]
            s1 += X[i + 1, j]
    if n % 2:
        for j in range(m):
            s0 += X[n - 1, j]
    if math.isfinite(s0) and math.isfinite(s1):
        return True
    for i in range(n):
        for j in range(m):
            if not math.isfinite(X[i, j]):
                return False
    return True


@njit(cache=True, error_model="numpy")
def _joint_update_seq(xo, q, beta, Po, Pa, Poa, y, H, R, reject, thr, Pj, PHt, S, a, dx, cols):
    """:func:`_joint_update` for a diagonal ``R``: the scalar-sequential form of
    :func:`~odad.kernels.core.sequential_update` without allocations (the caller's scratch
    ``Pj`` (12, 12), ``PHt`` (m, 12) (P Hᵀ, transposed), ``S`` (m, m), ``a``, ``dx`` (12,),
    ``cols`` (12,) int), written for the compiler to vectorise:

    - H's zero columns skipped (the mag and Sun rows of the parallel filter have 6 and 3
      non-zero columns of 12): the same sums less their exact-zero terms when P and H are finite
      (checked; otherwise — a diverging trial — the dense :func:`_joint_update`, whose NaN-out
      the trial loop marks);
    - P exactly symmetric (the blocks are kept so), so P hᵀ is summed over P's rows (contiguous)
      in the order of the column sums: the same numbers;
    - each scalar step P ← P − (a aᵀ) / s as (aₖ aⱼ) (1/s), which keeps P exactly symmetric (the
      dense form updates (aₖ/s) aⱼ and averages P and Pᵀ at the end: last-bit differences);
    - the NIS as Σ rᵢ² / sᵢ of the scalar steps (algebraically yᵀ S⁻¹ y of the batch form, no
      solve; rounding-level differences), the χ² rejection after the pass (it writes only to
      the scratch until accepted).

    Returns (NIS, S, rejected) as :func:`_joint_update`; ``S`` (the prior's H P Hᵀ + R, for the
    record) is the scratch."""
    n, m = 12, H.shape[0]
    _assemble(Po, Pa, Poa, Pj)
    for j in range(n):  # finiteness of P and H as column sums side by side (exact: below)
        a[j] = 0.0
    for i in range(n):
        for j in range(n):
            a[j] += Pj[i, j]
    for i in range(m):
        for j in range(n):
            a[j] += H[i, j]
    tot = 0.0
    for j in range(n):
        tot += a[j]
    if not math.isfinite(tot):
        for i in range(n):
            for j in range(n):
                if not math.isfinite(Pj[i, j]):
                    return _joint_update(xo, q, beta, Po, Pa, Poa, y, H, R, reject, thr)
        for i in range(m):
            for j in range(n):
                if not math.isfinite(H[i, j]):
                    return _joint_update(xo, q, beta, Po, Pa, Poa, y, H, R, reject, thr)
    nc = 0
    for k in range(n):
        nz = False
        for i in range(m):
            if H[i, k] != 0.0:
                nz = True
        if nz:
            cols[nc] = k
            nc += 1
    for j in range(m):  # (P Hᵀ)ᵀ row j = Σ_k H[j, k] P[k, :] (P symmetric), k in column order
        for i in range(n):
            PHt[j, i] = 0.0
        for c in range(nc):
            k = cols[c]
            hk = H[j, k]
            for i in range(n):
                PHt[j, i] += Pj[k, i] * hk
    for i in range(m):
        for j in range(m):
            v = 0.0
            for c in range(nc):
                k = cols[c]
                v += H[i, k] * PHt[j, k]
            S[i, j] = v + R[i, j]
    symmetrize(S)
    finite = True
    for i in range(m):
        if not math.isfinite(y[i]):
            finite = False
        for j in range(m):
            if not math.isfinite(S[i, j]):
                finite = False
    nis = 0.0
    if finite:
        for k in range(n):
            dx[k] = 0.0
        for i in range(m):
            if i == 0:
                for k in range(n):
                    a[k] = PHt[0, k]  # the same sums as P h₀ᵀ
            else:
                for k in range(n):
                    a[k] = 0.0
                for c in range(nc):
                    j = cols[c]
                    hj = H[i, j]
                    for k in range(n):
                        a[k] += Pj[j, k] * hj
            s_i = R[i, i]
            r_i = y[i]
            for c in range(nc):
                k = cols[c]
                s_i += H[i, k] * a[k]
                r_i -= H[i, k] * dx[k]
            if not (s_i > 0.0 and math.isfinite(s_i)):
                finite = False
                break
            g = r_i / s_i
            nis += r_i * g
            for k in range(n):
                dx[k] += a[k] * g
            inv = 1.0 / s_i
            for k in range(n):
                ak = a[k]
                for j in range(n):
                    Pj[k, j] -= (ak * a[j]) * inv
    if not finite:  # as sequential_update: NaN state correction and covariance
        for i in range(n):
            dx[i] = np.nan
            for j in range(n):
                Pj[i, j] = np.nan
        nis = np.nan
    elif reject and nis > thr:
        return nis, S, True
    for c in range(6):  # x ⊕ δx (_apply_joint; a NaN δx when S or y was not finite)
        xo[c] += dx[c]
    d0, d1, d2, d3 = _rotvec_q4(dx[6], dx[7], dx[8])
    q[0], q[1], q[2], q[3] = _qmul4(d0, d1, d2, d3, q[0], q[1], q[2], q[3])
    qnormalize(q)
    for c in range(3):
        beta[c] += dx[9 + c]
    for r in range(6):
        for c in range(6):
            Po[r, c] = Pj[r, c]
            Pa[r, c] = Pj[6 + r, 6 + c]
            Poa[r, c] = Pj[r, 6 + c]
    return nis, S, False


@njit(cache=True, error_model="numpy")
def _schmidt_update(q, beta, Po, Pa, Poa, y, H, R, reject, thr):
    """The multi-rate filter's short-step update of one trial: the joint update with position and
    velocity as consider states (:class:`odad.filters.SchmidtKalmanFilter` with consider
    indices 0…5), on the blocks only.  With c = [δr, δv] (``Po`` = P_cc, ``Poa`` = P_cs) and
    s = [δθ, δβ] (``Pa`` = P_ss), U = P Hᵀ = [U_c; U_s], S = H P Hᵀ + R and K = [0; K_s],
    K_s = U_s S⁻¹, the Joseph form (I − KH) P (I − KH)ᵀ + K R Kᵀ reduces to

        P_cc⁺ = P_cc,   P_cs⁺ = P_cs − U_c K_sᵀ,   P_ss⁺ = P_ss − U_s K_sᵀ − K_s U_sᵀ + K_s S K_sᵀ

    (the s block kept in its symmetric Joseph shape, equal to P_ss − K_s U_sᵀ for this gain): no
    12 × 12 product, P_cc and the orbit estimate not touched.  S is solved for [U_sᵀ | y]
    together (:func:`~odad.kernels.core.solve_small`, batch, not scalar-sequential: a Schmidt
    update processed one scalar at a time is not the batch one).  χ² rejection and the return
    values as :func:`_joint_update`."""
    m = H.shape[0]
    Uc = np.empty((6, m))
    Us = np.empty((6, m))
    for i in range(6):
        for j in range(m):
            vc = 0.0
            vs = 0.0
            for k in range(6):
                vc += Po[i, k] * H[j, k] + Poa[i, k] * H[j, 6 + k]
                vs += Poa[k, i] * H[j, k] + Pa[i, k] * H[j, 6 + k]
            Uc[i, j] = vc
            Us[i, j] = vs
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            v = R[i, j]
            for k in range(6):
                v += H[i, k] * Uc[k, j] + H[i, 6 + k] * Us[k, j]
            S[i, j] = v
    symmetrize(S)
    finite = np.all(np.isfinite(S)) and np.all(np.isfinite(Us)) and np.all(np.isfinite(Uc)) \
        and np.all(np.isfinite(y))
    sol = np.empty((m, 7))  # [K_sᵀ | S⁻¹ y]
    if finite:
        for i in range(m):
            for j in range(6):
                sol[i, j] = Us[j, i]
            sol[i, 6] = y[i]
        finite = solve_small(S.copy(), sol)
    if not finite:  # a diverging trial (or a singular S): NaN out, the trial loop marks it
        Pa[:, :] = np.nan
        Poa[:, :] = np.nan
        return np.nan, S, False
    nis = 0.0
    for i in range(m):
        nis += y[i] * sol[i, 6]
    if reject and nis > thr:
        return nis, S, True
    dx = np.empty(6)
    for i in range(6):
        v = 0.0
        for j in range(m):
            v += sol[j, i] * y[j]
        dx[i] = v
    KS = np.empty((6, m))  # K_s S
    for i in range(6):
        for j in range(m):
            v = 0.0
            for k in range(m):
                v += sol[k, i] * S[k, j]
            KS[i, j] = v
    for i in range(6):
        for j in range(6):
            vc = 0.0
            vs = 0.0
            for k in range(m):
                vc += Uc[i, k] * sol[k, j]
                vs += KS[i, k] * sol[k, j] - Us[i, k] * sol[k, j] - sol[k, i] * Us[j, k]
            Poa[i, j] -= vc
            Pa[i, j] += vs
    symmetrize(Pa)
    qn = np.empty(4)
    attitude_reset(q, dx[:3], qn)
    q[:] = qn
    for c in range(3):
        beta[c] += dx[3 + c]
    return nis, S, False


@njit(cache=True, error_model="numpy")
def _attitude_update(q, beta, Pa, y, H, R, reject, thr):
    """The serial attitude-bias EKF update of one trial (rotation-vector error), χ² rejection as
    in :func:`_joint_update`."""
    P1 = Pa.copy()
    dx = np.empty(6)
    nis, S = joseph_update(dx, P1, y, H, R, dx)
    if reject and nis > thr:
        return nis, S, True
    qn = np.empty(4)
    attitude_reset(q, dx[:3], qn)
    q[:] = qn
    for c in range(3):
        beta[c] += dx[3 + c]
    Pa[:, :] = P1
    return nis, S, False


@njit(cache=True, error_model="numpy")
def _orbit_update(xo, Po, y, H, R, reject, thr):
    """The serial |B| orbit EKF update of one trial, χ² rejection as in :func:`_joint_update`."""
    P1 = Po.copy()
    dx = np.empty(6)
    nis, S = joseph_update(dx, P1, y, H, R, dx)
    if reject and nis > thr:
        return nis, S, True
    for c in range(6):
        xo[c] += dx[c]
    Po[:, :] = P1
    return nis, S, False


@njit(cache=True, error_model="numpy")
def _note(innov, b, stream, nis, y, S):
    """The innovation of one update for the per-step record: NIS, y (≤ 3), diag S, a flag."""
    m = y.shape[0]
    innov[b, stream, 0] = nis
    for c in range(m):
        innov[b, stream, 1 + c] = y[c]
        innov[b, stream, 4 + c] = S[c, c]
    innov[b, stream, 7] = 1.0


@njit(cache=True, error_model="numpy")
def _finite_state(e, Po, Pa, Poa, b):
    """Are the error ``e`` (12,) and trial b's blocks all finite?  Read as sums (a finite sum has
    only finite terms), entry by entry only when a sum is not finite (a NaN, an infinity or an
    overflow): the exact answer of the per-entry test at a fraction of its cost."""
    s0 = s1 = 0.0
    for c in range(12):
        s0 += e[c]
    for r in range(6):
        for c in range(6):
            s0 += Po[b, r, c] + Poa[b, r, c]
            s1 += Pa[b, r, c]
    if math.isfinite(s0) and math.isfinite(s1):
        return True
    for c in range(12):
        if not math.isfinite(e[c]):
            return False
    for r in range(6):
        for c in range(6):
            if not (math.isfinite(Po[b, r, c]) and math.isfinite(Pa[b, r, c])
                    and math.isfinite(Poa[b, r, c])):
                return False
    return True


def thread_clock():
    """libc's ``clock_gettime`` as a ctypes function (clock id, pointer to a (2,) int64 buffer:
    seconds, nanoseconds), the kernels' CPU clock: passed to :func:`segment` as an argument, so
    the compiled code stays cacheable (a ctypes pointer held as a global would not be)."""
    import ctypes
    import ctypes.util

    f = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").clock_gettime
    f.argtypes = [ctypes.c_int, ctypes.c_void_p]
    f.restype = ctypes.c_int
    return f


@njit(cache=True, error_model="numpy")
def _load_trial(b, xo, q, beta, Po, Pa, Poa, xl, ql, bl, Pol, Pal, Poal):
    """Trial ``b``'s estimate into the local arrays the step works on (no views in the loops)."""
    for c in range(6):
        xl[c] = xo[b, c]
    for c in range(4):
        ql[c] = q[b, c]
    for c in range(3):
        bl[c] = beta[b, c]
    for r in range(6):
        for c in range(6):
            Pol[r, c] = Po[b, r, c]
            Pal[r, c] = Pa[b, r, c]
            Poal[r, c] = Poa[b, r, c]


@njit(cache=True, error_model="numpy")
def _store_trial(b, xl, ql, bl, Pol, Pal, Poal, xo, q, beta, Po, Pa, Poa):
    """The local arrays back into trial ``b``'s estimate."""
    for c in range(6):
        xo[b, c] = xl[c]
    for c in range(4):
        q[b, c] = ql[c]
    for c in range(3):
        beta[b, c] = bl[c]
    for r in range(6):
        for c in range(6):
            Po[b, r, c] = Pol[r, c]
            Pa[b, r, c] = Pal[r, c]
            Poa[b, r, c] = Poal[r, c]


@njit(cache=True, nogil=True, error_model="numpy")
def segment(k0, k1, do_step, do_eval, dt, orbit_every, mode, consts,
            xt, qt, wt, bt, omega, xo, q, beta, Po, Pa, Poa, P0o, P0a, Qa, Qo,
            g_truth, g_filter, f_truth, f_filter, earth,
            gyro_due, gyro_noise, mag_due, mag_noise, mag_scale, mag_nfac, mag_extra, mag_avail, mag_outlier,
            sun_due, sun_dir, sun_noise,
            parallel, switch_t, streak, frozen, detections, win_z, win_act,
            out_every, ss_start, pos_bound2,
            ss_sumsq, nees_sum, nees_count, diverged, diverged_t, reason, series, j_out, innov,
            clk, clock_buf, cpu_est):
    """Steps k0 … k1 − 1 for every trial (module docstring).

    ``mode`` 0 serial, 1 parallel, 2 hybrid.  ``consts`` = (J1, J2, J3, k1, k2, k3, torque x, y, z,
    mu, gyro σ_v (rate noise), gyro σ_u step, mag σ, mag bias x, y, z, hybrid position-σ
    threshold, NIS bound, consecutive, batch steps, reject (0/1), χ²₁ and χ²₃ rejection
    thresholds, Sun σ [rad], cos of the Sun sensor's half FOV (−2: whole sky), its boresight
    x, y, z, Earth radius, dynamic (``mag-attitude``: the rate in place of the gyro bias), the
    filter's principal moments (3), the scale of the fourth error group, the multi-rate filter's
    long period in steps (1: every joint update is the unified one; else the joint updates of a
    step k with k mod it ≠ 0 are Schmidt updates, :func:`_schmidt_update`)).  Truth: ``xt`` (B, 6),
    ``qt`` (B, 4), ``wt`` and ``bt`` (B, 3),
    ``omega`` the held gyro reading (B, 3); estimate ``xo``, ``q``, ``beta``, ``Po``, ``Pa``,
    ``Poa``.  Per segment, in sample order: ``gyro_noise`` (B, n, 6) (arw | rrw); ``mag_noise``
    (B, n, 3) with the faults of each sample (time-only ``mag_scale``, ``mag_nfac``,
    ``mag_extra`` (n, 3), ``mag_avail``; per trial ``mag_outlier`` (B, n, 3)); ``sun_dir``
    (n, 3) the ECI Sun direction of each Sun sample, ``sun_noise`` (B, n, 3).
    ``win_z``/``win_act`` (B, n_batch + 1): the |z| of the batch-start window by orbit step.
    Recorder arrays as the orbit kernel's, 4 groups.  ``innov`` (B, 4, 8): per stream
    (|B|, serial vector, joint vector, Sun) the last NIS, innovation, diag S and a flag.

    CPU accounting: each step runs the world (truth, gyro, Sun sensor and magnetometer samples)
    for every trial of a block of ``TRIAL_BLOCK``, then the estimator (propagation, updates) and
    the evaluation for every trial of it; ``clk`` (libc's ``clock_gettime``,
    :func:`thread_clock`) reads this thread's CPU clock into ``clock_buf`` (2,) int64 at the
    segment's ends, and the monotonic clock around each step's estimator part; the segment's CPU
    seconds times the estimator parts' share of its monotonic time are added to ``cpu_est``
    (1,).  (The thread CPU clock is a system call on this kind of virtual machine, ≈ 600 ns a
    read: twice a step it cost ≈ 1.2 µs a step, 15 % of a one-trial step; the monotonic clock
    is read in user space, ≈ 25 ns.)  No number of the filter depends on it.

    Trials run in blocks of ``TRIAL_BLOCK``, each block through all the segment's steps before
    the next (the same numbers: trials are independent), and from ``FIELD_BLOCK_MIN`` trials on a step
    evaluates the truth field and the filter's field and gradient of all trials of its block
    side by side (:func:`~odad.kernels.core.field_batch`, bit-identical to the per-trial sums).
    """
    B = xt.shape[0]
    J = consts[0:3]
    kk = consts[3:6]
    jinv = np.empty(3)
    for i in range(3):
        jinv[i] = 1.0 / J[i]
    torque = consts[6:9]
    mu, sv, su_step, mag_sigma = consts[9], consts[10], consts[11], consts[12]
    mag_bias = consts[13:16]
    sw_pos, nis_bound, consecutive, batch_steps = consts[16], consts[17], consts[18], int(consts[19])
    reject, thr1, thr3 = consts[20] > 0.5, consts[21], consts[22]
    sun_sigma, sun_cos_fov = consts[23], consts[24]
    boresight = consts[25:28]
    r_earth = consts[28]
    dynamic = consts[29] > 0.5
    Jf = consts[30:33]
    kf = np.empty(3)
    jfinv = np.empty(3)
    kf[0], kf[1], kf[2] = (Jf[1] - Jf[2]) / Jf[0], (Jf[2] - Jf[0]) / Jf[1], (Jf[0] - Jf[1]) / Jf[2]
    for c in range(3):
        jfinv[c] = 1.0 / Jf[c]
    aux_scale = consts[33]
    long_every = int(consts[34])
    sun_z = np.zeros((B, 3))
    sun_seen = np.zeros(B, dtype=np.bool_)
    mag_z = np.zeros((B, 3))
    mag_zn = np.zeros(B)
    dt_orbit = orbit_every * dt
    ss_steps = 0
    j = j_out
    Rm = np.zeros((3, 3))
    tau = np.empty(3)
    w_prev = np.empty(3)
    xn = np.empty(6)
    Phi_o = np.empty((6, 6))
    Phi_a = np.empty((6, 6))
    tmp6 = np.empty((6, 6))
    w_hat = np.empty(3)
    dth = np.empty(3)
    qn = np.empty(4)
    B_I = np.empty(3)
    G_I = np.empty((3, 3))
    h = np.empty(3)
    A = np.empty((3, 3))
    z = np.empty(3)
    y3 = np.empty(3)
    y1 = np.empty(1)
    H1 = np.zeros((1, 6))
    Ha = np.zeros((3, 6))
    Hj = np.zeros((3, 12))
    Ra = np.empty((3, 3))
    R1 = np.empty((1, 1))
    R1[0, 0] = mag_sigma * mag_sigma
    Rj = np.zeros((3, 3))
    Rs = np.zeros((3, 3))
    for i in range(3):
        Rj[i, i] = mag_sigma * mag_sigma
        Rs[i, i] = sun_sigma * sun_sigma
    sI = np.empty(3)
    sb = np.empty(3)
    dqn = np.empty(4)
    Pj = np.empty((12, 12))
    e = np.empty(12)
    M = np.empty((3, 3))
    L = np.empty((12, 12))
    wv = np.empty(12)
    sq = np.zeros(4)
    # scratch of the per-trial helpers (no allocation inside the loops) and the trial's state
    # held in locals while it is worked on (no array view, hence no reference counting, per call)
    S_rk4 = np.empty((6, 6))  # (not used by the scalar RK4s: their signature)
    S_rb = np.empty((10, 4))
    fr_e = np.empty(3)
    R_t = np.empty((3, B))
    F_t = np.empty((3, B))
    T_t = np.empty((f_truth[8].shape[0], 2, min(B, FIELD_BLOCK, TRIAL_BLOCK)))
    R_f = np.empty((3, B))
    F_f = np.empty((8, B))
    T_f = np.empty((f_filter[8].shape[0], 2, min(B, FIELD_BLOCK, TRIAL_BLOCK)))
    upd = np.empty(B, dtype=np.int64)
    fb = np.empty(3)
    fG = np.empty((3, 3))
    fT = np.empty((3, 3))
    tmp6b = np.empty((6, 6))
    tmp6c = np.empty((6, 6))
    PHt = np.empty((3, 12))
    S_j = np.empty((3, 3))
    a_j = np.empty(12)
    dx_j = np.empty(12)
    cols_j = np.empty(12, dtype=np.int64)
    xl = np.empty(6)
    ql = np.empty(4)
    wl = np.empty(3)
    bl = np.empty(3)
    Pol = np.empty((6, 6))
    Pal = np.empty((6, 6))
    Poal = np.empty((6, 6))
    g_dn = -1
    m_dn = -1
    s_dn = -1
    # CPU accounting: the thread's CPU clock (a system call here) is read at the segment's ends
    # only; each step's estimator part is timed on the monotonic clock (vDSO) and the segment's
    # CPU apportioned by it (the docstring)
    cpu_seg0 = read_clock(clk, CLOCK_THREAD_CPUTIME, clock_buf)
    wall_seg0 = read_clock(clk, CLOCK_MONOTONIC, clock_buf)
    wall_est = 0.0
    # the trials in blocks of TRIAL_BLOCK, each through all steps of the segment before the next
    # (trials are independent: the same numbers; a block's per-trial arrays and random streams
    # stay in the caches); the step counters restart with each block
    for b_lo in range(0, B, TRIAL_BLOCK):
        b_hi = min(B, b_lo + TRIAL_BLOCK)
        ss_steps = 0
        j = j_out
        g_dn = -1
        m_dn = -1
        s_dn = -1
        for k in range(k0, k1):
            i = k - k0
            t = k * dt
            orbit_step = k % orbit_every == 0
            long_step = k % long_every == 0
            if gyro_due[i]:
                g_dn += 1
            mdue = mag_due[i]
            if mdue:
                m_dn += 1
            sdue = sun_due[i]
            if sdue:
                s_dn += 1
                for c in range(3):
                    sI[c] = sun_dir[s_dn, c]
            if do_step:
                if orbit_step:
                    earth_rotation(earth, t, Rm)
                # ---- the world: truth attitude, gyro, Sun sensor, truth orbit and magnetometer
                for b in range(b_lo, b_hi):
                    for c in range(6):
                        xl[c] = xt[b, c]
                    for c in range(4):
                        ql[c] = qt[b, c]
                    for c in range(3):
                        wl[c] = wt[b, c]
                    gravity_gradient_torque(xl, ql, J, mu, tau)
                    for c in range(3):
                        tau[c] += torque[c]
                        w_prev[c] = wl[c]
                    rigid_body_step_into(ql, wl, dt, tau, kk, jinv, S_rb)
                    if gyro_due[i]:
                        for c in range(3):
                            bn = bt[b, c] + su_step * gyro_noise[b, g_dn, 3 + c]
                            omega[b, c] = 0.5 * (w_prev[c] + wl[c]) + 0.5 * (bt[b, c] + bn) \
                                + sv * gyro_noise[b, g_dn, c]
                            bt[b, c] = bn
                    if sdue:  # no data in eclipse or outside the FOV
                        qrot(ql, sI, sb)
                        proj = xl[0] * sI[0] + xl[1] * sI[1] + xl[2] * sI[2]
                        r2 = xl[0] * xl[0] + xl[1] * xl[1] + xl[2] * xl[2]
                        seen = not (proj < 0.0 and r2 - proj * proj < r_earth * r_earth)
                        if sun_cos_fov > -1.5:
                            seen = seen and (sb[0] * boresight[0] + sb[1] * boresight[1]
                                             + sb[2] * boresight[2] >= sun_cos_fov)
                        sun_seen[b] = seen
                        if seen:
                            for c in range(3):
                                dth[c] = sun_sigma * sun_noise[b, s_dn, c]
                            q_from_rotvec(dth, dqn)
                            qrot(dqn, sb, z)  # the measured body-frame Sun vector
                            for c in range(3):
                                sun_z[b, c] = z[c]
                    if orbit_step:
                        rk4_orbit_into(xl, dt_orbit, g_truth, xn, S_rk4)
                        for c in range(6):
                            xl[c] = xn[c]
                        if mdue:
                            rotate(Rm, xl, fr_e)  # ECEF position, for the field of all trials below
                            for c in range(3):
                                R_t[c, b] = fr_e[c]
                    for c in range(6):
                        xt[b, c] = xl[c]
                    for c in range(4):
                        qt[b, c] = ql[c]
                    for c in range(3):
                        wt[b, c] = wl[c]
                if orbit_step and mdue:  # the magnetometer: the truth field of all trials side by side
                    fields_of(R_t, b_lo, b_hi, f_truth, T_t, F_t, False, fr_e, fb, fG)
                    nf = mag_sigma * mag_nfac[m_dn]
                    for b in range(b_lo, b_hi):
                        for c in range(3):
                            fb[c] = F_t[c, b]
                        rotate_t(Rm, fb, B_I)
                        for c in range(4):
                            ql[c] = qt[b, c]
                        qrot(ql, B_I, h)
                        zz = 0.0
                        for c in range(3):
                            z[c] = (h[c] * mag_scale[m_dn] + mag_bias[c] + mag_extra[m_dn, c]
                                    + nf * mag_noise[b, m_dn, c] + mag_outlier[b, m_dn, c])
                            zz += z[c] * z[c]
                            mag_z[b, c] = z[c]
                        mag_zn[b] = math.sqrt(zz)
            c_start = read_clock(clk, CLOCK_MONOTONIC, clock_buf)  # the estimator's part of the step
            if do_step:
                n_upd = 0
                for b in range(b_lo, b_hi):
                    for s_ in range(4):
                        for c in range(8):
                            innov[b, s_, c] = np.nan
                    _load_trial(b, xo, q, beta, Po, Pa, Poa, xl, ql, bl, Pol, Pal, Poal)
                    for _once in range(1):  # the trial's estimator step ("break" ends it)
                        # ---- filter: attitude block, every step (gyro-driven, or the rate by the dynamics)
                        if dynamic:
                            _dynamic_step(ql, bl, xl, dt, Jf, kf, jfinv, mu, Phi_a)
                        else:
                            for c in range(3):
                                w_hat[c] = omega[b, c] - bl[c]
                                dth[c] = w_hat[c] * dt
                            attitude_reset(ql, dth, qn)
                            for c in range(4):
                                ql[c] = qn[c]
                            gyro_attitude_stm(w_hat, dt, Phi_a)
                        if dynamic:
                            propagate_cov_into(Phi_a, Pal, Qa, tmp6, tmp6b)
                            for r in range(6):
                                for c in range(6):
                                    Pal[r, c] = tmp6[r, c]
                            right_mul_t(Poal, Phi_a, tmp6)
                        else:  # Φ_a = [[Φ_θθ, Φ_θβ], [0, I]]: only its attitude rows multiplied
                            propagate_att_cov_into(Phi_a, Pal, Qa, tmp6, tmp6b)
                            for r in range(6):
                                for c in range(6):
                                    Pal[r, c] = tmp6[r, c]
                            right_mul_att_t(Poal, Phi_a)
                        # ---- Sun sensor update
                        if sdue and sun_seen[b]:
                            qrot(ql, sI, h)
                            for c in range(3):
                                y3[c] = sun_z[b, c] - h[c]
                            if parallel[b]:
                                Hj[:, :] = 0.0
                                skew_into(h, Hj, 0, 6)
                                if long_step:
                                    nis, S, rej = _joint_update_seq(xl, ql, bl, Pol, Pal, Poal, y3, Hj, Rs,
                                                                    reject, thr3, Pj, PHt, S_j,
                                                                    a_j, dx_j, cols_j)
                                else:
                                    nis, S, rej = _schmidt_update(ql, bl, Pol, Pal, Poal, y3, Hj, Rs,
                                                                  reject, thr3)
                            else:
                                Ha[:, :] = 0.0
                                skew_into(h, Ha, 0, 0)
                                nis, S, rej = _attitude_update(ql, bl, Pal, y3, Ha, Rs, reject, thr3)
                            detections[b] += rej
                            _note(innov, b, 3, nis, y3, S)
                        if not orbit_step:
                            break
                        # ---- filter orbit block
                        taylor2_stm(xl, dt_orbit, g_filter, Phi_o)
                        rk4_orbit_into(xl, dt_orbit, g_filter, xn, S_rk4)
                        for c in range(6):
                            xl[c] = xn[c]
                        propagate_cov_rows(Phi_o, Pol, Qo, tmp6, tmp6b, tmp6c)
                        for r in range(6):
                            for c in range(6):
                                Pol[r, c] = tmp6[r, c]
                        left_mul(Phi_o, Poal, tmp6)
                        if not mdue:
                            break
                        for c in range(3):
                            z[c] = mag_z[b, c]
                        zmag = mag_zn[b]
                        available = mag_avail[m_dn]
                        m_orbit = k // orbit_every
                        if batch_steps > 0 and m_orbit <= batch_steps:
                            win_z[b, m_orbit] = zmag
                            win_act[b, m_orbit] = available
                        if not available:  # no update; the hybrid's streak stays as it is
                            break
                        rotate(Rm, xl, fr_e)  # to update: its ECEF position for phase B
                        for c in range(3):
                            R_f[c, n_upd] = fr_e[c]
                        upd[n_upd] = b
                        n_upd += 1
                    _store_trial(b, xl, ql, bl, Pol, Pal, Poal, xo, q, beta, Po, Pa, Poa)
                # the filter's field and gradient of the trials to update, side by side
                fields_of(R_f, 0, n_upd, f_filter, T_f, F_f, True, fr_e, fb, fG)
                # ---- the magnetometer updates (phase C)
                for iu in range(n_upd):
                    b = upd[iu]
                    _load_trial(b, xo, q, beta, Po, Pa, Poa, xl, ql, bl, Pol, Pal, Poal)
                    for c in range(3):
                        z[c] = mag_z[b, c]
                    zmag = mag_zn[b]
                    nis_att = np.nan
                    if not parallel[b]:
                        # serial: orbit from |B| ...
                        _gathered_field(F_f, iu, Rm, B_I, G_I, fb, fG, fT)
                        mag = math.sqrt(B_I[0] * B_I[0] + B_I[1] * B_I[1] + B_I[2] * B_I[2])
                        # ∂|B|/∂r in ECI: (B_Eᵀ G_E / |B|) R = B_Iᵀ G_I / |B| (R orthogonal)
                        for c in range(3):
                            H1[0, c] = (B_I[0] * G_I[0, c] + B_I[1] * G_I[1, c] + B_I[2] * G_I[2, c]) / mag
                        y1[0] = zmag - mag
                        nis1, S1, rej = _orbit_update(xl, Pol, y1, H1, R1, reject, thr1)
                        detections[b] += rej
                        _note(innov, b, 0, nis1, y1, S1)
                        # ... then attitude from the body vector against the field at the estimated position
                        _field_and_gradient_eci_into(Rm, xl, f_filter, B_I, G_I, fr_e, fb, fG, fT)
                        qrot(ql, B_I, h)
                        Ha[:, :] = 0.0
                        skew_into(h, Ha, 0, 0)
                        q_to_dcm(ql, A)
                        GPG = G_I @ np.ascontiguousarray(Pol[:3, :3]) @ G_I.T
                        AGPGA = A @ GPG @ A.T
                        for r in range(3):
                            for c in range(3):
                                Ra[r, c] = AGPGA[r, c] + (mag_sigma * mag_sigma if r == c else 0.0)
                        for c in range(3):
                            y3[c] = z[c] - h[c]
                        nis_att, S3, rej = _attitude_update(ql, bl, Pal, y3, Ha, Ra, reject, thr3)
                        detections[b] += rej
                        Poal[:, :] = 0.0
                        _note(innov, b, 1, nis_att, y3, S3)
                    else:
                        # joint update with the body-frame field vector
                        _gathered_field(F_f, iu, Rm, B_I, G_I, fb, fG, fT)
                        qrot(ql, B_I, h)
                        q_to_dcm(ql, A)
                        for r in range(3):
                            for c in range(12):
                                Hj[r, c] = 0.0
                        for r in range(3):
                            for c in range(3):
                                Hj[r, c] = A[r, 0] * G_I[0, c] + A[r, 1] * G_I[1, c] + A[r, 2] * G_I[2, c]
                        skew_into(h, Hj, 0, 6)
                        for c in range(3):
                            y3[c] = z[c] - h[c]
                        if long_step:
                            nis3, S3, rej = _joint_update_seq(xl, ql, bl, Pol, Pal, Poal, y3, Hj, Rj,
                                                              reject, thr3, Pj, PHt, S_j,
                                                              a_j, dx_j, cols_j)
                        else:  # multi-rate short step: the orbit a consider state
                            nis3, S3, rej = _schmidt_update(ql, bl, Pol, Pal, Poal, y3, Hj, Rj,
                                                            reject, thr3)
                        detections[b] += rej
                        _note(innov, b, 2, nis3, y3, S3)
                    if mode == 2 and not parallel[b]:
                        pos_sig = math.sqrt(Pol[0, 0] + Pol[1, 1] + Pol[2, 2])
                        if pos_sig < sw_pos and nis_att <= nis_bound:
                            streak[b] += 1
                        else:
                            streak[b] = 0
                        if streak[b] >= consecutive:
                            parallel[b] = True
                            switch_t[b] = t
                    _store_trial(b, xl, ql, bl, Pol, Pal, Poal, xo, q, beta, Po, Pa, Poa)
            if not (do_eval and orbit_step):
                wall_est += read_clock(clk, CLOCK_MONOTONIC, clock_buf) - c_start
                continue
            output = k % out_every == 0
            in_window = t >= ss_start - 1e-9
            if in_window:
                ss_steps += 1
            for b in range(b_lo, b_hi):
                for c in range(6):
                    e[c] = xo[b, c] - xt[b, c]
                attitude_error(qt[b], q[b], y3)
                for c in range(3):
                    e[6 + c] = y3[c]
                    e[9 + c] = beta[b, c] - (wt[b, c] if dynamic else bt[b, c])
                finite = _finite_state(e, Po, Pa, Poa, b)
                for grp in range(4):
                    o = 3 * grp
                    sq[grp] = e[o] * e[o] + e[o + 1] * e[o + 1] + e[o + 2] * e[o + 2]
                newly = False
                if not diverged[b]:
                    why = 0
                    if not finite:
                        why = REASON_NAN
                    else:
                        pd = True
                        for c in range(6):
                            if not (Po[b, c, c] > 0.0 and Pa[b, c, c] > 0.0):
                                pd = False
                        if pd and output:
                            _assemble(Po[b], Pa[b], Poa[b], Pj)
                            pd = cholesky(Pj, L)
                        if not pd:
                            why = REASON_NOT_PD
                        elif sq[0] > pos_bound2:
                            why = REASON_BOUND
                    if why:
                        diverged[b] = True
                        diverged_t[b] = t
                        reason[b] = why
                        newly = True
                if newly:
                    xo[b] = xt[b]
                    q[b] = qt[b]
                    beta[b] = wt[b] if dynamic else bt[b]
                    Po[b] = P0o
                    Pa[b] = P0a
                    Poa[b, :, :] = 0.0
                    frozen[b] = True
                if in_window:
                    for grp in range(4):
                        ss_sumsq[grp, b] += sq[grp]
                if output:
                    _assemble(Po[b], Pa[b], Poa[b], Pj)
                    for c in range(6):
                        e[c] = xo[b, c] - xt[b, c]
                    attitude_error(qt[b], q[b], y3)
                    for c in range(3):
                        e[6 + c] = y3[c]
                        e[9 + c] = beta[b, c] - (wt[b, c] if dynamic else bt[b, c])
                    rtn_matrix(xt[b], M)
                    for grp in range(4):
                        o = 3 * grp
                        scale = aux_scale if grp == 3 else SCALES[grp]
                        for a in range(3):
                            if grp < 2:  # orbit groups in RTN
                                ev = M[a, 0] * e[o] + M[a, 1] * e[o + 1] + M[a, 2] * e[o + 2]
                                v = 0.0
                                for p in range(3):
                                    for r in range(3):
                                        v += M[a, p] * Pj[o + p, o + r] * M[a, r]
                            else:  # attitude and bias in body axes
                                ev = e[o + a]
                                v = Pj[o + a, o + a]
                            series[6 * grp + 2 * a, b, j] = ev * scale
                            series[6 * grp + 2 * a + 1, b, j] = math.sqrt(max(v, 0.0)) * scale
                    ne = nees(e, Pj, L, wv)
                    if diverged[b]:
                        ne = np.nan
                    series[24, b, j] = ne
                    if in_window and math.isfinite(ne):
                        nees_sum[b] += ne
                        nees_count[b] += 1.0
            if output:
                j += 1
            wall_est += read_clock(clk, CLOCK_MONOTONIC, clock_buf) - c_start
    add_estimator_cpu(clk, clock_buf, cpu_seg0, wall_seg0, wall_est, cpu_est)
    return ss_steps, j
