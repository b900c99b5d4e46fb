"""Compiled trial steps of formation relative navigation with the USQUE (``relnav-ukf``).

:func:`segment` advances every trial of a chunk through steps k0 … k1 − 1 of the trial loop:

* the truth of :class:`odad.simulation.FormationWorld` — both satellites' gravity-gradient
  torques, both rigid-body attitudes (RK4, principal axes), both orbits (RK4, zonal gravity),
  the relative state (:func:`odad.simulation.formation.relative_truth`) and the camera frame
  (line of sight to each beacon from the true optical centre, QUEST noise from the unit normals
  drawn beforehand, FOV cone and beacon-normal visibility);
* the filter of :class:`odad.estimators.relnav.RelNavFilter` with ``kind: relnav-ukf`` — the
  :class:`odad.filters.UnscentedKalmanFilter` with the GRP quaternion hooks (scaled symmetric
  sigma points of the 12-state error, each carrying δq(δp) ⊗ q̂, propagated through
  :class:`~odad.estimators.relnav.RelativeKinematics`, brought back relative to the propagated
  central point) and its update with the tangent-plane line-of-sight measurements of
  :class:`~odad.estimators.relnav.LineOfSightFrame` (bases fixed at the predicted mean; hidden
  beacons contribute zero rows);
* the trial loop's evaluation of every step (divergence: non-finite, a non-positive variance,
  the Cholesky test at the output times, the filter's own failed factorisation, the position
  bound; the frozen state of a diverged trial; the steady-state sums; the output rows) and the
  estimator's per-step score (posterior CRLB along the truth with the true camera offset,
  per-axis sums, NIS).

The single-frame (snapshot) solver at the output times is not here: the kernel keeps those
frames and their truth, and the runner solves them afterwards with the estimator's own numpy
code (it does not depend on the filter).  Same numbers as the numpy path to rounding; one trial
at a time, no reduction across trials, so bit-identical whatever the chunking.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core import (
    CLOCK_MONOTONIC,
    CLOCK_THREAD_CPUTIME,
    SMALL_ANGLE,
    _qmul4,
    _rotvec_q4,
    add_estimator_cpu,
    attitude_error,
    cholesky,
    nees,
    q_to_dcm,
    read_clock,
    rigid_body_step_into,
    rk4_orbit_into,
    solve_small,
    symmetrize,
)

REASON_NAN, REASON_NOT_PD, REASON_BOUND = 1, 2, 3  # indices of estimators.base.DIVERGED_REASONS
N_SERIES = 25  # 4 groups x 3 axes x (err, sigma) + NEES

# Every function here is compiled with ``error_model="numpy"``: a division by zero gives inf/NaN
# (caught by the loop's evaluation) instead of the Python error model's test before every division,
# which costs a branch each and keeps LLVM from vectorising a loop.
VEC = {"cache": True, "error_model": "numpy"}


@njit(**VEC)
def _qnorm(q1, q2, q3, q4):
    n = math.sqrt(q1 * q1 + q2 * q2 + q3 * q3 + q4 * q4)
    return q1 / n, q2 / n, q3 / n, q4 / n


@njit(**VEC)
def _qrot(x, y, z, w, v1, v2, v3):
    """A(q) v of scalar components (:func:`odad.dynamics.quaternion.quat_rotate`)."""
    t1 = 2.0 * (v2 * z - v3 * y)
    t2 = 2.0 * (v3 * x - v1 * z)
    t3 = 2.0 * (v1 * y - v2 * x)
    return (v1 + w * t1 - (y * t3 - z * t2),
            v2 + w * t2 - (z * t1 - x * t3),
            v3 + w * t3 - (x * t2 - y * t1))


@njit(**VEC)
def quat_from_grp(p0, p1, p2, a, f):
    """δq of generalised Rodrigues parameters (:func:`odad.dynamics.quaternion.quat_from_grp`)."""
    p2_ = p0 * p0 + p1 * p1 + p2 * p2
    q4 = (-a * p2_ + f * math.sqrt(f * f + (1.0 - a * a) * p2_)) / (f * f + p2_)
    k = (a + q4) / f
    return k * p0, k * p1, k * p2, q4


@njit(**VEC)
def grp_error(q, q_ref, a, f, out):
    """GRP of δq = q ⊗ q_ref*, taken with δq4 ≥ 0 (:meth:`QuaternionErrorState.sub`, chart grp)."""
    d0, d1, d2, d3 = _qmul4(q[0], q[1], q[2], q[3], -q_ref[0], -q_ref[1], -q_ref[2], q_ref[3])
    if d3 < 0.0:
        d0, d1, d2, d3 = -d0, -d1, -d2, -d3
    k = f / (a + d3)
    out[0], out[1], out[2] = d0 * k, d1 * k, d2 * k


@njit(**VEC)
def state_add(x, dx, a, f, out):
    """x ⊕ δx of the 13-state [ρ, v, q, ω] with a 12-error [δρ, δv, δp, δω] (GRP chart)."""
    for i in range(6):
        out[i] = x[i] + dx[i]
    d0, d1, d2, d3 = quat_from_grp(dx[6], dx[7], dx[8], a, f)
    q0, q1, q2, q3 = _qnorm(*_qmul4(d0, d1, d2, d3, x[6], x[7], x[8], x[9]))
    out[6], out[7], out[8], out[9] = q0, q1, q2, q3
    for i in range(3):
        out[10 + i] = x[10 + i] + dx[9 + i]


@njit(**VEC)
def kinematics(x, dt, out):
    """:meth:`odad.estimators.relnav.RelativeKinematics.propagate` of one state."""
    d0, d1, d2, d3 = _rotvec_q4(x[10] * dt, x[11] * dt, x[12] * dt)
    r0, r1, r2 = _qrot(d0, d1, d2, d3, x[0] + x[3] * dt, x[1] + x[4] * dt, x[2] + x[5] * dt)
    out[0], out[1], out[2] = r0, r1, r2
    r0, r1, r2 = _qrot(d0, d1, d2, d3, x[3], x[4], x[5])
    out[3], out[4], out[5] = r0, r1, r2
    q0, q1, q2, q3 = _qnorm(*_qmul4(d0, d1, d2, d3, x[6], x[7], x[8], x[9]))
    out[6], out[7], out[8], out[9] = q0, q1, q2, q3
    out[10], out[11], out[12] = x[10], x[11], x[12]


@njit(**VEC)
def kinematics_stm(x, dt, Phi, R):
    """Φ (12, 12) of :meth:`RelativeKinematics.propagate_with_stm` at ``x`` (``R`` (3, 3) scratch)."""
    d0, d1, d2, d3 = _rotvec_q4(x[10] * dt, x[11] * dt, x[12] * dt)
    p0, p1, p2 = _qrot(d0, d1, d2, d3, x[0] + x[3] * dt, x[1] + x[4] * dt, x[2] + x[5] * dt)
    v0, v1, v2 = _qrot(d0, d1, d2, d3, x[3], x[4], x[5])
    dq = np.empty(4)
    dq[0], dq[1], dq[2], dq[3] = d0, d1, d2, d3
    q_to_dcm(dq, R)
    for i in range(12):
        for j in range(12):
            Phi[i, j] = 0.0
    for i in range(3):
        for j in range(3):
            Phi[i, j] = R[i, j]
            Phi[i, 3 + j] = R[i, j] * dt
            Phi[3 + i, 3 + j] = R[i, j]
            Phi[6 + i, 6 + j] = R[i, j]
        Phi[6 + i, 9 + i] = dt
        Phi[9 + i, 9 + i] = 1.0
    for blk in range(2):
        a0, a1, a2 = (p0, p1, p2) if blk == 0 else (v0, v1, v2)
        r0 = 3 * blk
        Phi[r0, 10], Phi[r0, 11] = -a2 * dt, a1 * dt
        Phi[r0 + 1, 9], Phi[r0 + 1, 11] = a2 * dt, -a0 * dt
        Phi[r0 + 2, 9], Phi[r0 + 2, 10] = -a1 * dt, a0 * dt


@njit(**VEC)
def process_noise(x, psd, chief_psd, unit, rot, Q):
    """:meth:`RelativeKinematics.process_noise` at ``x`` (``unit``, ``rot`` its 6×6 blocks)."""
    qa = psd + chief_psd * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    for i in range(12):
        for j in range(12):
            Q[i, j] = 0.0
    for i in range(6):
        for j in range(6):
            Q[i, j] = qa * unit[i, j]
            Q[6 + i, 6 + j] = rot[i, j]


@njit(**VEC)
def line_of_sight(rho, q, b, c):
    """Unit vector from the optical centre ``c`` to beacon ``b`` (chief axes) for the pose
    (ρ, q_DC) and the range |d| (:func:`odad.sensors.beacon_camera.los_vectors`)."""
    a0, a1, a2 = _qrot(q[0], q[1], q[2], q[3], b[0], b[1], b[2])
    d0 = (a0 + rho[0]) - c[0]
    d1 = (a1 + rho[1]) - c[1]
    d2 = (a2 + rho[2]) - c[2]
    r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return d0 / r, d1 / r, d2 / r, r


@njit(**VEC)
def tangent_basis(u0, u1, u2, T, i):
    """Rows 2i, 2i+1 of ``T`` (2N, 3): the tangent-plane basis ⊥ ``u``
    (:func:`odad.sensors.beacon_camera.tangent_basis`)."""
    a0, a1, a2 = abs(u0), abs(u1), abs(u2)
    if a0 <= a1 and a0 <= a2:
        t0, t1, t2 = 0.0, u2, -u1
    elif a1 <= a2:
        t0, t1, t2 = -u2, 0.0, u0
    else:
        t0, t1, t2 = u1, -u0, 0.0
    n = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    t0, t1, t2 = t0 / n, t1 / n, t2 / n
    T[2 * i, 0], T[2 * i, 1], T[2 * i, 2] = t0, t1, t2
    T[2 * i + 1, 0] = u1 * t2 - u2 * t1
    T[2 * i + 1, 1] = u2 * t0 - u0 * t2
    T[2 * i + 1, 2] = u0 * t1 - u1 * t0


@njit(**VEC)
def fisher_pose(rho, q, beacons, c, w_seen, J, H, T, G):
    """Fisher information ``J`` (6, 6) of [δρ, δθ] from one frame at the pose (ρ, q_DC) with
    optical centre ``c``; ``w_seen`` (N,) = σ⁻² where seen, else 0
    (:func:`odad.analysis.fisher.pose_fisher_information`); ``H`` (3, 6), ``T`` (2, 3), ``G``
    (2, 6) scratch."""
    N = beacons.shape[0]
    for i in range(6):
        for j in range(6):
            J[i, j] = 0.0
    for i in range(N):
        a0, a1, a2 = _qrot(q[0], q[1], q[2], q[3], beacons[i, 0], beacons[i, 1], beacons[i, 2])
        d0 = (a0 + rho[0]) - c[0]
        d1 = (a1 + rho[1]) - c[1]
        d2 = (a2 + rho[2]) - c[2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / r, d1 / r, d2 / r
        ir = 1.0 / r
        ua0 = u1 * a2 - u2 * a1  # u × a
        ua1 = u2 * a0 - u0 * a2
        ua2 = u0 * a1 - u1 * a0
        H[0, 0], H[0, 1], H[0, 2] = (1.0 - u0 * u0) * ir, (0.0 - u0 * u1) * ir, (0.0 - u0 * u2) * ir
        H[1, 0], H[1, 1], H[1, 2] = (0.0 - u1 * u0) * ir, (1.0 - u1 * u1) * ir, (0.0 - u1 * u2) * ir
        H[2, 0], H[2, 1], H[2, 2] = (0.0 - u2 * u0) * ir, (0.0 - u2 * u1) * ir, (1.0 - u2 * u2) * ir
        H[0, 3], H[0, 4], H[0, 5] = (0.0 - u0 * ua0) * ir, (-a2 - u0 * ua1) * ir, (a1 - u0 * ua2) * ir
        H[1, 3], H[1, 4], H[1, 5] = (a2 - u1 * ua0) * ir, (0.0 - u1 * ua1) * ir, (-a0 - u1 * ua2) * ir
        H[2, 3], H[2, 4], H[2, 5] = (-a1 - u2 * ua0) * ir, (a0 - u2 * ua1) * ir, (0.0 - u2 * ua2) * ir
        tangent_basis(u0, u1, u2, T, 0)
        for r_ in range(2):
            for m in range(6):
                G[r_, m] = T[r_, 0] * H[0, m] + T[r_, 1] * H[1, m] + T[r_, 2] * H[2, m]
        wi = w_seen[i]
        for k in range(6):
            for m in range(6):
                J[k, m] = J[k, m] + wi * (G[0, k] * G[0, m] + G[1, k] * G[1, m])




# The sigma points of one trial are processed side by side ("SoA": arrays (component, point)), so
# that the per-point arithmetic — the GRP ⊕, the kinematics, the chart's ⊖, the lines of sight —
# is one loop over the points that LLVM turns into vector instructions; each point's operations
# and their order are those of the scalar helpers above, so the numbers are the same bit for bit.


@njit(**VEC)
def _sigma_errors(P, c, cP, L, ES):
    """The scaled symmetric points of the error (0, P) into ``ES`` (n, 2n+1) (column p = point
    p); False when c·P does not factorise (the points are then all zero: finite, and the trial
    is flagged).  ``cP``, ``L`` (n, n) scratch."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            cP[i, j] = c * P[i, j]
    ok = cholesky(cP, L)
    for j in range(n):
        ES[j, 0] = 0.0
        for i in range(n):
            d = L[j, i] if (ok and j >= i) else 0.0
            ES[j, 1 + i] = d
            ES[j, 1 + n + i] = -d
    return ok


@njit(**VEC)
def _state_add_points(x, ES, a, f, XS):
    """x ⊕ δx_p for every point p (:func:`state_add`): ``ES`` (12, nL) → ``XS`` (13, nL)."""
    nL = ES.shape[1]
    for j in range(6):
        xj = x[j]
        for p in range(nL):
            XS[j, p] = xj + ES[j, p]
    x6, x7, x8, x9 = x[6], x[7], x[8], x[9]
    for p in range(nL):
        d0, d1, d2, d3 = quat_from_grp(ES[6, p], ES[7, p], ES[8, p], a, f)
        q0, q1, q2, q3 = _qnorm(*_qmul4(d0, d1, d2, d3, x6, x7, x8, x9))
        XS[6, p], XS[7, p], XS[8, p], XS[9, p] = q0, q1, q2, q3
    for j in range(3):
        xj = x[10 + j]
        for p in range(nL):
            XS[10 + j, p] = xj + ES[9 + j, p]


@njit(**VEC)
def _kinematics_points(XS, dt, kq, cq, XS1):
    """:func:`kinematics` of every point: ``XS`` (13, nL) → ``XS1``; ``kq``, ``cq`` (nL,) scratch
    (the rotation's sin(θ/2)/θ and cos(θ/2), the only scalar part: libm's sin and cos)."""
    nL = XS.shape[1]
    for p in range(nL):
        p0, p1, p2 = XS[10, p] * dt, XS[11, p] * dt, XS[12, p] * dt
        th = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        if th < SMALL_ANGLE:
            kq[p] = 0.5 - th * th / 48.0
        else:
            kq[p] = math.sin(0.5 * th) / th
        cq[p] = math.cos(0.5 * th)
    for p in range(nL):
        k = kq[p]
        d0, d1, d2, d3 = k * (XS[10, p] * dt), k * (XS[11, p] * dt), k * (XS[12, p] * dt), cq[p]
        r0, r1, r2 = _qrot(d0, d1, d2, d3, XS[0, p] + XS[3, p] * dt, XS[1, p] + XS[4, p] * dt,
                           XS[2, p] + XS[5, p] * dt)
        XS1[0, p], XS1[1, p], XS1[2, p] = r0, r1, r2
        r0, r1, r2 = _qrot(d0, d1, d2, d3, XS[3, p], XS[4, p], XS[5, p])
        XS1[3, p], XS1[4, p], XS1[5, p] = r0, r1, r2
        q0, q1, q2, q3 = _qnorm(*_qmul4(d0, d1, d2, d3, XS[6, p], XS[7, p], XS[8, p], XS[9, p]))
        XS1[6, p], XS1[7, p], XS1[8, p], XS1[9, p] = q0, q1, q2, q3
        XS1[10, p], XS1[11, p], XS1[12, p] = XS[10, p], XS[11, p], XS[12, p]


@njit(**VEC)
def _errors_from_central(XS1, a, f, E1):
    """Each point's 12-error ⊖ the central point 0 (:func:`grp_error` for the attitude), into
    ``E1`` (nL, 12) (point-major, for the sums over points)."""
    nL = XS1.shape[1]
    r0, r1, r2, r3 = XS1[6, 0], XS1[7, 0], XS1[8, 0], XS1[9, 0]
    for p in range(nL):
        for j in range(6):
            E1[p, j] = XS1[j, p] - XS1[j, 0]
        d0, d1, d2, d3 = _qmul4(XS1[6, p], XS1[7, p], XS1[8, p], XS1[9, p], -r0, -r1, -r2, r3)
        if d3 < 0.0:
            d0, d1, d2, d3 = -d0, -d1, -d2, -d3
        k = f / (a + d3)
        E1[p, 6], E1[p, 7], E1[p, 8] = d0 * k, d1 * k, d2 * k
        for j in range(3):
            E1[p, 9 + j] = XS1[10 + j, p] - XS1[10 + j, 0]


@njit(**VEC)
def ukf_scratch(nL, m):
    """Work arrays of :func:`ukf_predict` and :func:`ukf_update`, in order: ``cP``, ``L`` (12, 12);
    ``ES`` (12, nL); ``XS``, ``XS1`` (13, nL); ``E1`` (nL, 12); ``kq``, ``cq`` (nL,); ``Q`` (12, 12);
    ``e`` (12,); ``T`` (m, 3); ``z``, ``zhat``, ``yv``, ``dz`` (m,); ``ZS`` (m, nL); ``ZA`` (nL, m);
    ``S``, ``Sf`` (m, m); ``Pxz`` (12, m); ``rhs`` (m, 13); ``dx`` (12,); ``KPzx`` (12, 13); ``x0`` (13,)."""
    return (np.empty((12, 12)), np.empty((12, 12)), np.empty((12, nL)), np.empty((13, nL)),
            np.empty((13, nL)), np.empty((nL, 12)), np.empty(nL), np.empty(nL), np.empty((12, 12)),
            np.empty(12), np.empty((m, 3)), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
            np.empty((m, nL)), np.empty((nL, m)), np.empty((m, m)), np.empty((m, m)), np.empty((12, m)),
            np.empty((m, 13)), np.empty(12), np.empty((12, 13)), np.empty(13))


@njit(**VEC)
def ukf_predict(x, P, dt, Wm, Wc, c, ga, gf, psd, chief_psd, unit, rot, W):
    """The USQUE prediction of one trial in place; False when P did not factorise.  ``W`` the
    work arrays of :func:`ukf_scratch`."""
    cP, L, ES, XS, XS1, E1, kq, cq, Q, e = W[0], W[1], W[2], W[3], W[4], W[5], W[6], W[7], W[8], W[9]
    nL = ES.shape[1]
    ok = _sigma_errors(P, c, cP, L, ES)
    process_noise(x, psd, chief_psd, unit, rot, Q)
    _state_add_points(x, ES, ga, gf, XS)
    _kinematics_points(XS, dt, kq, cq, XS1)
    _errors_from_central(XS1, ga, gf, E1)
    for j in range(12):
        v = 0.0
        for i in range(nL):
            v += Wm[i] * E1[i, j]
        e[j] = v
    state_add(XS1[:, 0], e, ga, gf, x)
    for i in range(nL):
        for j in range(12):
            E1[i, j] -= e[j]
    for a in range(12):
        for b in range(a, 12):
            P[a, b] = 0.0
    for i in range(nL):  # Σᵢ Wᵢ Dᵢ Dᵢᵀ, each entry summed over i in order
        wi = Wc[i]
        for a in range(12):
            ea = E1[i, a] * wi
            for b in range(a, 12):
                P[a, b] += ea * E1[i, b]
    for a in range(12):
        for b in range(a, 12):
            v = P[a, b]
            P[a, b] = v + Q[a, b]
            P[b, a] = v + Q[b, a]
    symmetrize(P)
    return ok


@njit(**VEC)
def _los_points(XS, beacons, c_f, T, seen, ZS):
    """The tangent-plane coordinates of every point's lines of sight (:func:`line_of_sight`),
    hidden beacons' rows zero: ``XS`` (13, nL) → ``ZS`` (2N, nL)."""
    nL = XS.shape[1]
    N = beacons.shape[0]
    c0, c1, c2 = c_f[0], c_f[1], c_f[2]  # locals: loaded inside the loop they would keep it scalar
    for i in range(N):
        b0, b1, b2 = beacons[i, 0], beacons[i, 1], beacons[i, 2]
        s = 1.0 if seen[i] else 0.0
        ta0, ta1, ta2 = T[2 * i, 0], T[2 * i, 1], T[2 * i, 2]
        tb0, tb1, tb2 = T[2 * i + 1, 0], T[2 * i + 1, 1], T[2 * i + 1, 2]
        for p in range(nL):
            a0, a1, a2 = _qrot(XS[6, p], XS[7, p], XS[8, p], XS[9, p], b0, b1, b2)
            d0 = (a0 + XS[0, p]) - c0
            d1 = (a1 + XS[1, p]) - c1
            d2 = (a2 + XS[2, p]) - c2
            r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            u0, u1, u2 = d0 / r, d1 / r, d2 / r
            ZS[2 * i, p] = (ta0 * u0 + ta1 * u1 + ta2 * u2) * s
            ZS[2 * i + 1, p] = (tb0 * u0 + tb1 * u1 + tb2 * u2) * s


@njit(**VEC)
def ukf_update(x, P, y_meas, seen, beacons, c_f, sigma2, Wm, Wc, c, ga, gf, W, innov):
    """The USQUE line-of-sight update of one trial in place (tangent bases at the prior mean);
    writes (NIS, y (2N), diag S (2N)) into ``innov``; returns whether P factorised.  ``W`` the
    work arrays of :func:`ukf_scratch`."""
    cP, L, ES, XS = W[0], W[1], W[2], W[3]
    T, z, zhat, yv, dz, ZS, ZA, S, Sf, Pxz, rhs, dx, KPzx, x0 = (W[10], W[11], W[12], W[13], W[14], W[15],
                                                                 W[16], W[17], W[18], W[19], W[20], W[21],
                                                                 W[22], W[23])
    nL = ES.shape[1]
    N = beacons.shape[0]
    m = 2 * N
    for i in range(N):
        u0, u1, u2, _ = line_of_sight(x[:3], x[6:10], beacons[i], c_f)
        tangent_basis(u0, u1, u2, T, i)
        s = 1.0 if seen[i] else 0.0
        yi = y_meas[i]
        for r in range(2):
            k = 2 * i + r
            z[k] = (T[k, 0] * yi[0] + T[k, 1] * yi[1] + T[k, 2] * yi[2]) * s
    ok = _sigma_errors(P, c, cP, L, ES)
    _state_add_points(x, ES, ga, gf, XS)
    _los_points(XS, beacons, c_f, T, seen, ZS)
    for k in range(m):
        v = 0.0
        for p in range(nL):
            v += Wm[p] * ZS[k, p]
        zhat[k] = v
    for p in range(nL):
        for k in range(m):
            ZA[p, k] = ZS[k, p] - zhat[k]
    for a in range(m):
        for b in range(m):
            S[a, b] = 0.0
    for p in range(nL):  # each entry summed over the points in order
        wp = Wc[p]
        for a in range(m):
            za = ZA[p, a] * wp
            for b in range(a, m):
                S[a, b] += za * ZA[p, b]
    # Pxz = Σ_p W_p E_p (Z_p − ẑ)ᵀ with E_0 = 0, E_{1+i} = −E_{1+n+i} (the symmetric set):
    # Σ_i W_i E_{1+i} (Z_{1+i} − Z_{1+n+i})ᵀ, half the products
    n = ES.shape[0]
    for j in range(12):
        for k in range(m):
            Pxz[j, k] = 0.0
    for i in range(n):
        wi = Wc[1 + i]
        for k in range(m):
            dz[k] = ZA[1 + i, k] - ZA[1 + n + i, k]
        for j in range(12):
            ej = ES[j, 1 + i] * wi
            for k in range(m):
                Pxz[j, k] += ej * dz[k]
    for a in range(m):
        for b in range(a + 1, m):
            S[b, a] = S[a, b]
        S[a, a] += sigma2
    for k in range(m):  # [Pxzᵀ | y]
        for j in range(12):
            rhs[k, j] = Pxz[j, k]
        yv[k] = z[k] - zhat[k]
        rhs[k, 12] = yv[k]
    if cholesky(S, Sf):
        # S = L Lᵀ: W = L⁻¹ [Pxzᵀ | y] by forward substitution (in place in ``rhs``); then
        # K y = W[:, :12]ᵀ W[:, 12], the NIS |W[:, 12]|², K S Kᵀ = W[:, :12]ᵀ W[:, :12]
        for r in range(m):
            for k in range(r):
                f = Sf[r, k]
                for j in range(13):
                    rhs[r, j] -= f * rhs[k, j]
            d = Sf[r, r]
            for j in range(13):
                rhs[r, j] /= d
        nis = 0.0
        for k in range(m):
            nis += rhs[k, 12] * rhs[k, 12]
        for j in range(12):
            dx[j] = 0.0
        for k in range(m):
            wy = rhs[k, 12]
            for j in range(12):
                dx[j] += rhs[k, j] * wy
        for a in range(12):
            for b in range(12):
                KPzx[a, b] = 0.0
        for k in range(m):
            for a in range(12):
                wa = rhs[k, a]
                for b in range(a, 12):
                    KPzx[a, b] += wa * rhs[k, b]
        for a in range(12):
            for b in range(a, 12):
                v = P[a, b] - KPzx[a, b]
                P[a, b] = v
                P[b, a] = v
    else:  # S not positive definite (a negative central weight can do that): pivoted elimination
        for a in range(m):
            for b in range(m):
                Sf[a, b] = S[a, b]
        if not solve_small(Sf, rhs):
            for j in range(13):
                x[j] = np.nan
            innov[0] = np.nan
            return ok
        sol = rhs
        nis = 0.0
        for k in range(m):
            nis += yv[k] * sol[k, 12]
        for j in range(12):  # dx = K y with K = solᵀ[:, :12]
            v = 0.0
            for k in range(m):
                v += sol[k, j] * yv[k]
            dx[j] = v
        # P ← P − K S Kᵀ = P − K Pxzᵀ (K S = Pxz; the same to rounding)
        for a in range(12):
            for b in range(13):
                KPzx[a, b] = 0.0
        for a in range(12):
            for k in range(m):
                f = Pxz[a, k]
                for b in range(13):
                    KPzx[a, b] += f * sol[k, b]
        for a in range(12):
            for b in range(a, 12):
                v = 0.5 * (KPzx[a, b] + KPzx[b, a])
                P[a, b] -= v
                if b != a:
                    P[b, a] -= v
    symmetrize(P)
    for j in range(13):
        x0[j] = x[j]
    state_add(x0, dx, ga, gf, x)
    innov[0] = nis
    for k in range(m):
        innov[1 + k] = yv[k]
        innov[1 + m + k] = S[k, k]
    return ok


@njit(**VEC)
def relative_truth(xc, xd, qC, wC, qD, wD, rel):
    """(ρ, v, q_DC, ω) into ``rel`` (13) (:func:`odad.simulation.formation.relative_truth`)."""
    q0, q1, q2, q3 = _qmul4(qD[0], qD[1], qD[2], qD[3], -qC[0], -qC[1], -qC[2], qC[3])
    r0, r1, r2 = _qrot(qD[0], qD[1], qD[2], qD[3], xc[0] - xd[0], xc[1] - xd[1], xc[2] - xd[2])
    c0, c1, c2 = _qrot(q0, q1, q2, q3, wC[0], wC[1], wC[2])
    v0, v1, v2 = _qrot(qD[0], qD[1], qD[2], qD[3], xc[3] - xd[3], xc[4] - xd[4], xc[5] - xd[5])
    rel[0], rel[1], rel[2] = r0, r1, r2
    rel[3] = v0 - (c1 * r2 - c2 * r1)
    rel[4] = v1 - (c2 * r0 - c0 * r2)
    rel[5] = v2 - (c0 * r1 - c1 * r0)
    rel[6], rel[7], rel[8], rel[9] = _qnorm(q0, q1, q2, q3)
    rel[10], rel[11], rel[12] = wD[0] - c0, wD[1] - c1, wD[2] - c2


@njit(**VEC)
def gg_torque(r, q, J, mu):
    """Gravity-gradient torque (:func:`odad.kernels.core.gravity_gradient_torque`, the same
    operations, as scalars)."""
    b0, b1, b2 = _qrot(q[0], q[1], q[2], q[3], r[0], r[1], r[2])
    r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    k = 3.0 * mu / (r2 * r2 * math.sqrt(r2))
    j0, j1, j2 = J[0] * b0, J[1] * b1, J[2] * b2
    return (b1 * j2 - b2 * j1) * k, (b2 * j0 - b0 * j2) * k, (b0 * j1 - b1 * j0) * k


@njit(**VEC)
def camera_frame(rel, beacons, normals, c_t, boresight, cos_fov, sigma, noise, y, seen):
    """The world's camera frame at the relative truth ``rel``: ``y`` (N, 3) and ``seen`` (N,)
    (:meth:`odad.sensors.beacon_camera.BeaconCamera.measure`); ``noise`` (3N,) unit normals."""
    N = beacons.shape[0]
    q0, q1, q2, q3 = rel[6], rel[7], rel[8], rel[9]
    for i in range(N):
        a0, a1, a2 = _qrot(q0, q1, q2, q3, beacons[i, 0], beacons[i, 1], beacons[i, 2])
        d0 = (a0 + rel[0]) - c_t[0]
        d1 = (a1 + rel[1]) - c_t[1]
        d2 = (a2 + rel[2]) - c_t[2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / r, d1 / r, d2 / r
        n0, n1, n2 = noise[3 * i], noise[3 * i + 1], noise[3 * i + 2]
        nu = n0 * u0 + n1 * u1 + n2 * u2
        e0, e1, e2 = sigma * (n0 - nu * u0), sigma * (n1 - nu * u1), sigma * (n2 - nu * u2)
        y0, y1, y2 = u0 + e0, u1 + e1, u2 + e2
        ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        y[i, 0], y[i, 1], y[i, 2] = y0 / ny, y1 / ny, y2 / ny
        ok = r > 0.0
        rs = r if ok else 1.0
        if cos_fov > -1.5:
            ok = ok and ((d0 / rs) * boresight[0] + (d1 / rs) * boresight[1] + (d2 / rs) * boresight[2]
                         >= cos_fov)
        nrm = normals[i]
        if not (nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2] == 0.0):
            n0, n1, n2 = _qrot(q0, q1, q2, q3, nrm[0], nrm[1], nrm[2])
            ok = ok and (n0 * d0 + n1 * d1 + n2 * d2 < 0.0)
        seen[i] = ok


@njit(**VEC)
def _phi_c_phit(Phi, C, T1, out):
    """``out`` = Φ C Φᵀ (12, 12), skipping Φ's structural zeros (about two thirds of it); ``T1``
    scratch."""
    n = C.shape[0]
    T1[:, :] = 0.0
    for i in range(n):
        for k in range(n):
            f = Phi[i, k]
            if f != 0.0:
                for j in range(n):
                    T1[i, j] += f * C[k, j]
    out[:, :] = 0.0
    for i in range(n):
        for k in range(n):
            f = Phi[i, k]
            if f != 0.0:
                for j in range(n):
                    out[j, i] += T1[j, k] * f


@njit(**VEC)
def _pcrb_step(prev, rel, C, dt, psd, chief_psd, unit, rot, beacons, c_t, w_seen, W12, W6, W3, PE, R, idx):
    """One step of the posterior CRLB in covariance form, in place (``RelNavFilter._advance_pcrb``);
    ``W12`` (4, 12, 12), ``W6`` (2, 6, 6), ``W3`` (4, 3, 6), ``PE`` (12, 6), ``R`` (6, 12) scratch,
    ``idx`` the pose rows (0, 1, 2, 6, 7, 8)."""
    Phi, Q, Pp, T1 = W12[0], W12[1], W12[2], W12[3]
    J6, M = W6[0], W6[1]
    kinematics_stm(prev, dt, Phi, W3[0, :, :3])
    process_noise(prev, psd, chief_psd, unit, rot, Q)
    fisher_pose(rel[:3], rel[6:10], beacons, c_t, w_seen, J6, W3[1], W3[2, :2, :3], W3[3, :2])
    _phi_c_phit(Phi, C, T1, Pp)
    for i in range(12):
        for j in range(12):
            Pp[i, j] += Q[i, j]
    for i in range(12):
        for j in range(6):
            PE[i, j] = Pp[i, idx[j]]
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += J6[i, k] * PE[idx[k], j]
            M[i, j] = v + (1.0 if i == j else 0.0)
    for i in range(6):  # R = J6 PEᵀ
        for j in range(12):
            v = 0.0
            for k in range(6):
                v += J6[i, k] * PE[j, k]
            R[i, j] = v
    finite = True
    for i in range(6):
        for j in range(6):
            if not math.isfinite(M[i, j]):
                finite = False
        for j in range(12):
            if not math.isfinite(R[i, j]):
                finite = False
    ok = finite and solve_small(M, R)
    for i in range(12):
        for j in range(12):
            if ok:
                v = 0.0
                for k in range(6):
                    v += PE[i, k] * R[k, j]
                C[i, j] = Pp[i, j] - v
            else:
                C[i, j] = np.nan
    symmetrize(C)


@njit(nogil=True, **VEC)
def segment(k0, k1, do_step, do_eval, dt, consts, Wm, Wc, unit, rot, beacons, normals, g_truth,
            xc, xd, qC, wC, qD, wD, rel, x, P, P0, draw_bad, cam_noise, frame_y, frame_seen,
            out_y, out_seen, out_rel, pcrb_C, pcrb_prev, pcrb_on, nis,
            out_every, ss_start, pos_bound2,
            ss_sumsq, nees_sum, nees_count, diverged, diverged_t, reason, series, j_out,
            axes_pos, axes_att, nis_sum, nis_n, pcrb_pos, pcrb_att, pcrb_n, innov, clk, clock_buf, cpu_est):
    """Steps k0 … k1 − 1 for every trial (module docstring).

    ``consts``: (c_ukf, GRP a, GRP f, accel PSD, chief angular-acceleration PSD, σ [rad],
    cos of the FOV half angle (< −1.5: no FOV), μ, chief J (3), chief k (3), chief 1/J (3),
    deputy J, k, 1/J, true camera offset (3), filter camera offset (3), boresight (3)).
    ``cam_noise`` (B, n, 3N) the camera's unit normals of the segment's steps; ``frame_y``
    (B, N, 3) / ``frame_seen`` (B, N) the last frame; ``out_y``, ``out_seen``, ``out_rel``
    the frames and relative truths at the segment's output steps, in order.  Recorder arrays
    as in :class:`odad.estimators.base.ErrorRecorder` (``ss_sumsq`` (4, B), ``series`` (25, B,
    T)) and the estimator's score sums.  Returns (steps in the steady-state window, next output
    index).

    CPU accounting: each step runs the world (truth, camera frame) for every trial, then the
    USQUE (prediction, update) for every trial, then the posterior CRLB, then the loop's
    evaluation.  ``cpu_est`` (1,) gets the filter's and the evaluation's CPU seconds
    (``cpu_estimator_s``; not the world, not the CRLB, an analysis of the truth): ``clk``
    (:func:`odad.kernels.attitude.thread_clock`, into ``clock_buf`` (2,) int64) reads the thread
    CPU clock at the segment's ends, those parts are timed on the monotonic clock, and the
    segment's CPU is apportioned by them.
    """
    B = xc.shape[0]
    N = beacons.shape[0]
    c_ukf, ga, gf, psd, chief_psd, sigma, cos_fov, mu = (consts[0], consts[1], consts[2], consts[3],
                                                         consts[4], consts[5], consts[6], consts[7])
    JC, kkC, jiC = consts[8:11], consts[11:14], consts[14:17]
    JD, kkD, jiD = consts[17:20], consts[20:23], consts[23:26]
    c_t, c_f, bs = consts[26:29], consts[29:32], consts[32:35]
    nL = Wm.shape[0]
    Wk = ukf_scratch(nL, 2 * N)
    xn = np.empty(6)
    tau = np.empty(3)
    S_rb, S_orb = np.empty((10, 4)), np.empty((6, 6))
    W12, W6, W3 = np.empty((4, 12, 12)), np.empty((2, 6, 6)), np.empty((4, 3, 6))
    PE, Rw = np.empty((12, 6)), np.empty((6, 12))
    idx = np.array([0, 1, 2, 6, 7, 8])
    e = np.empty(12)
    L = np.empty((12, 12))
    w = np.empty(12)
    w_seen = np.empty(N)
    sigma2 = sigma * sigma
    inv_s2 = 1.0 / sigma2
    ss_steps = 0
    j = j_out
    n_out = 0
    cpu_seg0 = read_clock(clk, CLOCK_THREAD_CPUTIME, clock_buf)
    wall_seg0 = read_clock(clk, CLOCK_MONOTONIC, clock_buf)
    wall_est = 0.0
    for k in range(k0, k1):
        i_seg = k - k0
        t = k * dt
        output = k % out_every == 0
        if do_step:
            for b in range(B):
                # truth: torques of the state at the step's start, both attitudes, both orbits
                tau[0], tau[1], tau[2] = gg_torque(xc[b], qC[b], JC, mu)
                rigid_body_step_into(qC[b], wC[b], dt, tau, kkC, jiC, S_rb)
                tau[0], tau[1], tau[2] = gg_torque(xd[b], qD[b], JD, mu)
                rigid_body_step_into(qD[b], wD[b], dt, tau, kkD, jiD, S_rb)
                rk4_orbit_into(xc[b], dt, g_truth, xn, S_orb)
                xc[b] = xn
                rk4_orbit_into(xd[b], dt, g_truth, xn, S_orb)
                xd[b] = xn
                relative_truth(xc[b], xd[b], qC[b], wC[b], qD[b], wD[b], rel[b])
                camera_frame(rel[b], beacons, normals, c_t, bs, cos_fov, sigma, cam_noise[b, i_seg],
                             frame_y[b], frame_seen[b])
                if output:
                    out_y[b, n_out] = frame_y[b]
                    out_seen[b, n_out] = frame_seen[b]
                    out_rel[b, n_out] = rel[b]
            c_start = read_clock(clk, CLOCK_MONOTONIC, clock_buf)  # the filter of every trial
            for b in range(B):
                ukf_predict(x[b], P[b], dt, Wm, Wc, c_ukf, ga, gf, psd, chief_psd, unit, rot, Wk)
                ok = ukf_update(x[b], P[b], frame_y[b], frame_seen[b], beacons, c_f, sigma2, Wm, Wc, c_ukf,
                                ga, gf, Wk, innov[b])
                draw_bad[b] = not ok
                nis[b] = innov[b, 0]
            wall_est += read_clock(clk, CLOCK_MONOTONIC, clock_buf) - c_start
            if output:
                n_out += 1
        if not do_eval:
            continue
        in_window = t >= ss_start - 1e-9
        if in_window:
            ss_steps += 1
        for b in range(B):  # the estimator's score: the posterior CRLB along the truth
            if pcrb_on[b]:
                for c in range(N):
                    w_seen[c] = inv_s2 if frame_seen[b, c] else 0.0
                _pcrb_step(pcrb_prev[b], rel[b], pcrb_C[b], dt, psd, chief_psd, unit, rot, beacons, c_t,
                           w_seen, W12, W6, W3, PE, Rw, idx)
            pcrb_on[b] = True
            pcrb_prev[b] = rel[b]
        c_start = read_clock(clk, CLOCK_MONOTONIC, clock_buf)  # the loop's evaluation
        for b in range(B):
            xb, Pb, rb = x[b], P[b], rel[b]
            for c in range(6):
                e[c] = xb[c] - rb[c]
            attitude_error(rb[6:10], xb[6:10], e[6:9])
            for c in range(3):
                e[9 + c] = xb[10 + c] - rb[10 + c]
            finite = True
            for c in range(12):
                if not math.isfinite(e[c]):
                    finite = False
                for d in range(12):
                    if not math.isfinite(Pb[c, d]):
                        finite = False
            newly = False
            if not diverged[b]:
                why = 0
                if not finite:
                    why = REASON_NAN
                else:
                    pd = True
                    for c in range(12):
                        if not Pb[c, c] > 0.0:
                            pd = False
                    if pd and output:
                        pd = cholesky(Pb, L)
                    if draw_bad[b]:
                        pd = False
                    if not pd:
                        why = REASON_NOT_PD
                    elif e[0] * e[0] + e[1] * e[1] + e[2] * e[2] > pos_bound2:
                        why = REASON_BOUND
                if why:
                    diverged[b] = True
                    diverged_t[b] = t
                    reason[b] = why
                    newly = True
            if newly:
                x[b] = rb
                P[b] = P0[b]
                for c in range(6):
                    e[c] = xb[c] - rb[c]
                attitude_error(rb[6:10], xb[6:10], e[6:9])
                for c in range(3):
                    e[9 + c] = xb[10 + c] - rb[10 + c]
            if in_window:
                for g in range(4):
                    o = 3 * g
                    ss_sumsq[g, b] += e[o] * e[o] + e[o + 1] * e[o + 1] + e[o + 2] * e[o + 2]
            if in_window:  # the score's sums (the posterior CRLB's step above)
                Cb = pcrb_C[b]
                okc = True
                for c in range(12):
                    for d in range(12):
                        if not math.isfinite(Cb[c, d]):
                            okc = False
                if okc:
                    pcrb_pos[b] += Cb[0, 0] + Cb[1, 1] + Cb[2, 2]
                    pcrb_att[b] += Cb[6, 6] + Cb[7, 7] + Cb[8, 8]
                    pcrb_n[b] += 1.0
                for c in range(3):
                    axes_pos[b, c] += e[c] * e[c]
                    axes_att[b, c] += e[6 + c] * e[6 + c]
                if math.isfinite(nis[b]):
                    nis_sum[b] += nis[b]
                    nis_n[b] += 1.0
            if output:
                for g in range(4):
                    scale = 1.0 if g < 2 else 1.0 / (math.pi / 180.0)  # the groups' scale 1/DEG
                    for a in range(3):
                        series[6 * g + 2 * a, b, j] = e[3 * g + a] * scale
                        var = P[b, 3 * g + a, 3 * g + a]
                        series[6 * g + 2 * a + 1, b, j] = math.sqrt(max(var, 0.0)) * scale
                ne = nees(e, P[b], L, w)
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


# ---------------------------------------------------------------- the single-frame (snapshot) solver


@njit(**VEC)
def _los_jacobian(rho, q, beacons, c, U, Hs):
    """Lines of sight ``U`` (N, 3) and their Jacobians ``Hs`` (N, 3, 6) w.r.t. [δρ, δθ] at the
    pose (ρ, q_DC), optical centre ``c`` (:func:`odad.sensors.beacon_camera.los_jacobian`)."""
    for i in range(beacons.shape[0]):
        a0, a1, a2 = _qrot(q[0], q[1], q[2], q[3], beacons[i, 0], beacons[i, 1], beacons[i, 2])
        d0 = (a0 + rho[0]) - c[0]
        d1 = (a1 + rho[1]) - c[1]
        d2 = (a2 + rho[2]) - c[2]
        r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        u0, u1, u2 = d0 / r, d1 / r, d2 / r
        U[i, 0], U[i, 1], U[i, 2] = u0, u1, u2
        ir = 1.0 / r
        ua0 = u1 * a2 - u2 * a1
        ua1 = u2 * a0 - u0 * a2
        ua2 = u0 * a1 - u1 * a0
        H = Hs[i]
        H[0, 0], H[0, 1], H[0, 2] = (1.0 - u0 * u0) * ir, (0.0 - u0 * u1) * ir, (0.0 - u0 * u2) * ir
        H[1, 0], H[1, 1], H[1, 2] = (0.0 - u1 * u0) * ir, (1.0 - u1 * u1) * ir, (0.0 - u1 * u2) * ir
        H[2, 0], H[2, 1], H[2, 2] = (0.0 - u2 * u0) * ir, (0.0 - u2 * u1) * ir, (1.0 - u2 * u2) * ir
        H[0, 3], H[0, 4], H[0, 5] = (0.0 - u0 * ua0) * ir, (-a2 - u0 * ua1) * ir, (a1 - u0 * ua2) * ir
        H[1, 3], H[1, 4], H[1, 5] = (a2 - u1 * ua0) * ir, (0.0 - u1 * ua1) * ir, (-a0 - u1 * ua2) * ir
        H[2, 3], H[2, 4], H[2, 5] = (-a1 - u2 * ua0) * ir, (a0 - u2 * ua1) * ir, (0.0 - u2 * ua2) * ir


@njit(**VEC)
def _normal_equations(y, U, Hs, w, g):
    """Loss Σ wᵢ |yᵢ − uᵢ|² and gradient ``g`` = Σ wᵢ Hᵢᵀ (yᵢ − uᵢ) (pose_solver._normal_equations)."""
    cost = 0.0
    for k in range(6):
        g[k] = 0.0
    for i in range(w.shape[0]):
        if w[i] > 0.0:
            r0, r1, r2 = y[i, 0] - U[i, 0], y[i, 1] - U[i, 1], y[i, 2] - U[i, 2]
        else:
            r0, r1, r2 = 0.0, 0.0, 0.0
        cost = cost + w[i] * (r0 * r0 + r1 * r1 + r2 * r2)
        H = Hs[i]
        for k in range(6):
            g[k] = g[k] + w[i] * (H[0, k] * r0 + H[1, k] * r1 + H[2, k] * r2)
    return cost


@njit(**VEC)
def _fisher(U, Hs, w, J, T, G):
    """Σ wᵢ (Tᵢ Hᵢ)ᵀ (Tᵢ Hᵢ) (:func:`odad.analysis.fisher.fisher_information`)."""
    for a in range(6):
        for b in range(6):
            J[a, b] = 0.0
    for i in range(w.shape[0]):
        tangent_basis(U[i, 0], U[i, 1], U[i, 2], T, 0)
        H = Hs[i]
        for r in range(2):
            for m in range(6):
                G[r, m] = T[r, 0] * H[0, m] + T[r, 1] * H[1, m] + T[r, 2] * H[2, m]
        for a in range(6):
            for b in range(6):
                J[a, b] = J[a, b] + w[i] * (G[0, a] * G[0, b] + G[1, a] * G[1, b])


@njit(**VEC)
def _eig_equilibrated(J, s):
    """(λ, V, finite) of S⁻¹ J S⁻¹, S = diag(√J_aa) into ``s`` (pose_solver._eig_equilibrated)."""
    finite = True
    for a in range(6):
        for b in range(6):
            if not math.isfinite(J[a, b]):
                finite = False
    Js = np.empty((6, 6))
    for a in range(6):
        for b in range(6):
            if finite:
                Js[a, b] = 0.5 * (J[a, b] + J[b, a])
            else:
                Js[a, b] = 1.0 if a == b else 0.0
    for a in range(6):
        dg = Js[a, a]
        s[a] = math.sqrt(dg if dg > 0.0 else 1.0)
    for a in range(6):
        for b in range(6):
            Js[a, b] = Js[a, b] / (s[a] * s[b])
    lam, V = np.linalg.eigh(Js)
    return lam, V, finite


@njit(**VEC)
def _lm_step(lam, V, s, g, mu, rcond, dx):
    """S⁻¹ V diag(1/(λ + μ)) Vᵀ S⁻¹ g, 1/λ → 0 below rcond·λ_max when μ = 0 (pose_solver._step)."""
    cvec = np.empty(6)
    for k in range(6):
        v = V[0, k] * (g[0] / s[0])
        for j in range(1, 6):
            v = v + V[j, k] * (g[j] / s[j])
        keep = lam[k] > rcond * lam[5]
        den = lam[k] + mu
        if keep or mu > 0.0:
            cvec[k] = v / (den if den > 0.0 else 1.0)
        else:
            cvec[k] = 0.0
    for a in range(6):
        v = V[a, 0] * cvec[0]
        for j in range(1, 6):
            v = v + V[a, j] * cvec[j]
        dx[a] = v / s[a]


@njit(**VEC)
def _spd_ok(J, rcond):
    """The verdict of :func:`odad.analysis.fisher.spd_inverse` (finite, positive diagonal,
    λ_min/λ_max ≥ rcond of the equilibrated J)."""
    s = np.empty(6)
    lam, V, finite = _eig_equilibrated(J, s)
    pos = finite
    for a in range(6):
        if not 0.5 * (J[a, a] + J[a, a]) > 0.0:
            pos = False
    lmax = lam[5]
    rc = lam[0] / lmax if lmax > 0.0 else 0.0
    if not finite:
        rc = 0.0
    return pos and rc >= rcond


@njit(nogil=True, **VEC)
def solve_poses(y, seen, rho0, q0, beacons, c, sigma, tol, max_iter, rcond, rho_out, q_out, good):
    """Levenberg–Marquardt single-frame poses of every trial: :func:`odad.analysis.pose_solver.
    solve_pose` (``method="lm"``), one trial at a time; ``good`` = converged to an observable pose.
    ``y`` (B, N, 3), ``seen`` (B, N), starts ``rho0`` (B, 3), ``q0`` (B, 4)."""
    B, N = seen.shape
    w = np.empty(N)
    U, Hs = np.empty((N, 3)), np.empty((N, 3, 6))
    Uc, Hc = np.empty((N, 3)), np.empty((N, 3, 6))
    g, gc = np.empty(6), np.empty(6)
    dx0, dx = np.empty(6), np.empty(6)
    s = np.empty(6)
    J = np.empty((6, 6))
    T, G = np.empty((2, 3)), np.empty((2, 6))
    rho, rho_c = np.empty(3), np.empty(3)
    q, q_c = np.empty(4), np.empty(4)
    inv = 1.0 / (sigma * sigma)
    for b in range(B):
        for i in range(N):
            w[i] = inv if seen[b, i] else 0.0
        for k in range(3):
            rho[k] = rho0[b, k]
        q[0], q[1], q[2], q[3] = _qnorm(q0[b, 0], q0[b, 1], q0[b, 2], q0[b, 3])
        _los_jacobian(rho, q, beacons, c, U, Hs)
        cost = _normal_equations(y[b], U, Hs, w, g)
        mu = 1e-3
        active = math.isfinite(cost)
        converged = False
        for it in range(max_iter + 1):
            if not active:
                break
            _fisher(U, Hs, w, J, T, G)
            lam, V, finite = _eig_equilibrated(J, s)
            _lm_step(lam, V, s, g, 0.0, rcond, dx0)
            gd = g[0] * dx0[0]
            for k in range(1, 6):
                gd = gd + g[k] * dx0[k]
            done = finite and gd < tol
            active = finite
            if it == max_iter:
                converged = converged or done
                break
            if done:
                dx[:] = dx0
            else:
                _lm_step(lam, V, s, g, mu, rcond, dx)
            for k in range(3):
                rho_c[k] = rho[k] + dx[k]
            d0, d1, d2, d3 = _rotvec_q4(dx[3], dx[4], dx[5])
            q_c[0], q_c[1], q_c[2], q_c[3] = _qmul4(d0, d1, d2, d3, q[0], q[1], q[2], q[3])
            _los_jacobian(rho_c, q_c, beacons, c, Uc, Hc)
            cost_c = _normal_equations(y[b], Uc, Hc, w, gc)
            accept = active and math.isfinite(cost_c) and cost_c <= cost
            if accept:
                rho[:] = rho_c
                q[:] = q_c
                U[:, :] = Uc
                Hs[:, :, :] = Hc
                cost = cost_c
                g[:] = gc
            converged = converged or done
            active = active and not done
            if accept:
                mu = max(mu * 0.1, 1e-12)
            elif active:
                mu = mu * 10.0
            active = active and mu < 1e12
        _fisher(U, Hs, w, J, T, G)
        observable = _spd_ok(J, rcond)
        sgn = -1.0 if q[3] < 0.0 else 1.0
        for k in range(3):
            rho_out[b, k] = rho[k]
        for k in range(4):
            q_out[b, k] = sgn * q[k]
        good[b] = converged and math.isfinite(cost) and observable


@njit(nogil=True, **VEC)
def frame_bounds(rho, q, seen, beacons, c, sigma, rcond, observable, trace_pos, trace_att, cov_pos):
    """The single-frame CRLB of every trial's frame at its pose (``rho`` (B, 3), ``q`` (B, 4)),
    what was seen ``seen`` (B, N), optical centre ``c``: :func:`odad.analysis.fisher.crlb` of
    :func:`~odad.analysis.fisher.pose_fisher_information` — ``observable``, the position and
    attitude traces and the position block ``cov_pos`` (B, 3, 3) (``inf`` where unobservable)."""
    B, N = seen.shape
    w = np.empty(N)
    J = np.empty((6, 6))
    H, T, G = np.empty((3, 6)), np.empty((2, 3)), np.empty((2, 6))
    s = np.empty(6)
    C = np.empty((6, 6))
    inv = 1.0 / (sigma * sigma)
    for b in range(B):
        for i in range(N):
            w[i] = inv if seen[b, i] else 0.0
        fisher_pose(rho[b], q[b], beacons, c, w, J, H, T, G)
        lam, V, finite = _eig_equilibrated(J, s)
        pos = finite
        for a in range(6):
            if not 0.5 * (J[a, a] + J[a, a]) > 0.0:
                pos = False
        lmax = lam[5]
        rc = lam[0] / lmax if lmax > 0.0 else 0.0
        if not finite:
            rc = 0.0
        ok = pos and rc >= rcond
        for a in range(6):
            for bb in range(6):
                v = 0.0
                for k in range(6):
                    v += (V[a, k] / (lam[k] if ok else 1.0)) * V[bb, k]
                C[a, bb] = v / (s[a] * s[bb])
        for a in range(6):
            for bb in range(a, 6):
                v = 0.5 * (C[a, bb] + C[bb, a])
                C[a, bb] = v
                C[bb, a] = v
        observable[b] = ok
        if ok:
            trace_pos[b] = C[0, 0] + C[1, 1] + C[2, 2]
            trace_att[b] = C[3, 3] + C[4, 4] + C[5, 5]
        else:
            trace_pos[b] = trace_att[b] = np.inf
        for a in range(3):
            for bb in range(3):
                cov_pos[b, a, bb] = C[a, bb] if ok else np.inf
