"""Compiled trial steps of magnetometer-only orbit determination (``ekf`` and ``ukf``).

:func:`segment` advances every trial of a chunk through steps k0 … k1 − 1 of the trial loop:
the truth orbit (RK4, zonal gravity), the magnetometer sample (body = ECI: field + bias +
σ n), the |B| EKF's prediction (RK4 with the Taylor-2 STM, white-acceleration Q) and update
(Joseph form) — or the UKF's (scaled symmetric sigma points of √((n+λ)P), each propagated by
RK4 / mapped to its |B|, :class:`odad.filters.UnscentedKalmanFilter`) — and the trial loop's
evaluation of every step — divergence (non-finite, a
non-positive variance, the Cholesky test at the output times, the position bound), the frozen
state of a diverged trial, the steady-state sums, and the output rows (RTN errors and 1σ,
NEES).  Exactly the numbers of :class:`odad.estimators.mag_od.MagOrbitFilter` driven by
:class:`odad.estimators.loop.TrialLoop` over an :class:`odad.simulation.OrbitWorld`, to
rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core import (
    CLOCK_MONOTONIC,
    CLOCK_THREAD_CPUTIME,
    FIELD_BLOCK,
    add_estimator_cpu,
    cholesky,
    earth_rotation,
    field,
    field_and_gradient,
    fields_of,
    nees,
    propagate_cov_rows,
    read_clock,
    rk4_orbit,
    rotate,
    rotate_t,
    rtn_matrix,
    sequential_update,
    solve_small,
    symmetrize,
    taylor2_stm,
)

REASON_NAN, REASON_NOT_PD, REASON_BOUND = 1, 2, 3  # indices of estimators.base.DIVERGED_REASONS


@njit(cache=True, error_model="numpy")
def _sigma_points(x, P, c, X):
    """The 2n+1 scaled symmetric points of (x, P) into ``X`` (L, n): x, x ± columns of the
    Cholesky factor of c·P (:class:`odad.filters.sigma_points.MerweScaledSigmaPoints`); False
    when c·P does not factorise (the points are then all x: finite, and the trial is flagged)."""
    n = x.shape[0]
    cP = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            cP[i, j] = c * P[i, j]
    L = np.empty((n, n))
    ok = cholesky(cP, L)
    for j in range(n):
        X[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            d = L[j, i] if ok else 0.0  # row i of the points: column i of L
            X[1 + i, j] = x[j] + d
            X[1 + n + i, j] = x[j] - d
    return ok


@njit(cache=True, error_model="numpy")
def _ukf_step(x, P, Q, dt, g_filter, Wm, Wc, c, X, X1):
    """The UKF's prediction of one trial in place; False when P did not factorise."""
    nL, n = X.shape
    ok = _sigma_points(x, P, c, X)
    for i in range(nL):
        rk4_orbit(X[i], dt, g_filter, X1[i])
    for j in range(n):
        v = 0.0
        for i in range(nL):
            v += Wm[i] * X1[i, j]
        x[j] = v
    for a in range(n):
        for b in range(n):
            v = 0.0
            for i in range(nL):
                v += Wc[i] * (X1[i, a] - x[a]) * (X1[i, b] - x[b])
            P[a, b] = v + Q[a, b]
    symmetrize(P)
    return ok


@njit(cache=True, error_model="numpy")
def _ukf_update(x, P, zmag, R, Rm, f_filter, Wm, Wc, c, X, Z, r_e, Bv):
    """The UKF's |B| update of one trial in place; (ok, y, S, NIS)."""
    nL, n = X.shape
    ok = _sigma_points(x, P, c, X)
    zhat = 0.0
    for i in range(nL):
        rotate(Rm, X[i, :3], r_e)
        field(r_e, f_filter, Bv)
        Z[i] = math.sqrt(Bv[0] * Bv[0] + Bv[1] * Bv[1] + Bv[2] * Bv[2])
        zhat += Wm[i] * Z[i]
    S = R
    for i in range(nL):
        S += Wc[i] * (Z[i] - zhat) * (Z[i] - zhat)
    y = zmag - zhat
    if not (math.isfinite(S) and math.isfinite(y)):
        for a in range(n):
            x[a] = np.nan
        return ok, y, S, np.nan
    K = np.empty(n)
    for a in range(n):
        v = 0.0
        for i in range(nL):
            v += Wc[i] * (X[i, a] - x[a]) * (Z[i] - zhat)
        K[a] = v / S
    for a in range(n):
        x[a] += K[a] * y
    for a in range(n):
        for b in range(n):
            P[a, b] -= K[a] * S * K[b]
    symmetrize(P)
    return ok, y, S, y * y / S


@njit(cache=True, nogil=True, error_model="numpy")
def segment(k0, k1, do_step, do_eval, dt, xt, x, P, P0, Q, g_truth, g_filter, f_truth, f_filter,
            earth, mag_due, mag_noise, mag_sigma, mag_bias, R_mag, ukf, Wm, Wc, c_ukf, draw_bad,
            out_every, ss_start, pos_bound2,
            ss_sumsq, nees_sum, nees_count, diverged, diverged_t, reason, series, j_out, innov,
            clk, clock_buf, cpu_est):
    """Steps k0 … k1 − 1 for every trial (see the module docstring).

    ``earth`` = (GMST at the epoch [rad], rotation rate [rad/s]) of the ECI→ECEF rotation (as
    :class:`odad.dynamics.timeframes.EarthRotation`).  Per step (index i = k − k0):
    ``mag_due[i]`` a sample at k,
    ``mag_noise`` (B, n, 3) the unit normals of the samples of the segment in order.  Recorder
    arrays as in :class:`odad.estimators.base.ErrorRecorder`: ``ss_sumsq`` (2, B), ``series``
    (13, B, T) in the order pos r,t,n err/sigma, vel r,t,n err/sigma, nees.  ``innov`` (B, 3):
    the last |B| innovation, its S and NIS (NaN without an update).  Returns the number of
    steps inside the steady-state window and the next output index.

    Each step runs the world (truth, magnetometer sample) for every trial, then the estimator
    (prediction, update) and the evaluation for every trial.  ``cpu_est`` (1,) gets the
    estimator's CPU seconds (``cpu_estimator_s``): the thread CPU clock (``clk``,
    :func:`odad.kernels.attitude.thread_clock`, into ``clock_buf`` (2,) int64; a system call of
    ≈ 0.6 µs on this VM) is read at the segment's ends only, the estimator part of each step
    timed on the monotonic clock, and the segment's CPU apportioned by those times.
    """
    B = xt.shape[0]
    zmag_b = np.zeros(B)
    ss_steps = 0
    xn = np.empty(6)
    Phi = np.empty((6, 6))
    Pn = np.empty((6, 6))
    Pt1 = np.empty((6, 6))
    Pt2 = np.empty((6, 6))
    r_e = np.empty(3)
    Bv = np.empty(3)
    H = np.zeros((1, 6))
    y = np.empty(1)
    dx = np.empty(6)
    e = np.empty(6)
    M = np.empty((3, 3))
    L = np.empty((6, 6))
    w = np.empty(6)
    er = np.empty(3)
    j = j_out
    n_draw = -1  # index of the current sample in mag_noise
    Rm = np.zeros((3, 3))
    nL = Wm.shape[0]
    X = np.empty((nL, 6))
    X1 = np.empty((nL, 6))
    Z = np.empty(nL)
    # the fields of all trials side by side (core.field_batch): ECEF positions (3, B) in, the
    # truth's field (3, B) / the filter's field and gradient rows (8, B) out
    R_t = np.empty((3, B))
    F_t = np.empty((3, B))
    T_t = np.empty((f_truth[8].shape[0], 2, min(B, FIELD_BLOCK)))
    R_f = np.empty((3, B))
    F_f = np.empty((8, B))
    T_f = np.empty((f_filter[8].shape[0], 2, min(B, FIELD_BLOCK)))
    Gm = np.empty((3, 3))
    cpu_seg0 = read_clock(clk, CLOCK_THREAD_CPUTIME, clock_buf)
    wall_seg0 = read_clock(clk, CLOCK_MONOTONIC, clock_buf)
    wall_est = 0.0
    for k in range(k0, k1):
        i = k - k0
        t = k * dt
        earth_rotation(earth, t, Rm)
        due = mag_due[i]
        if due:
            n_draw += 1
        if do_step:  # the world: truth and the magnetometer sample (body = ECI), its magnitude
            for b in range(B):
                rk4_orbit(xt[b], dt, g_truth, xn)
                xt[b] = xn
            if due:  # the truth field of all trials side by side
                for b in range(B):
                    rotate(Rm, xt[b, :3], r_e)
                    for c in range(3):
                        R_t[c, b] = r_e[c]
                fields_of(R_t, 0, B, f_truth, T_t, F_t, False, er, Bv, Gm)
                for b in range(B):
                    for c in range(3):
                        Bv[c] = F_t[c, b]
                    rotate_t(Rm, Bv, er)
                    zz = 0.0
                    for c in range(3):
                        zc = er[c] + mag_bias[c] + mag_sigma * mag_noise[b, n_draw, c]
                        zz += zc * zc
                    zmag_b[b] = math.sqrt(zz)
        c_start = read_clock(clk, CLOCK_MONOTONIC, clock_buf)  # the estimator's part of the step from here
        if do_step:
            for b in range(B):
                innov[b, 0] = innov[b, 1] = innov[b, 2] = np.nan
                # filter prediction
                if ukf:
                    draw_bad[b] = not _ukf_step(x[b], P[b], Q, dt, g_filter, Wm, Wc, c_ukf, X, X1)
                else:
                    taylor2_stm(x[b], dt, g_filter, Phi)
                    rk4_orbit(x[b], dt, g_filter, xn)
                    x[b] = xn
                    propagate_cov_rows(Phi, P[b], Q, Pn, Pt1, Pt2)
                    P[b] = Pn
            if due and not ukf:  # the filter's field and gradient (ECEF) at every estimate
                for b in range(B):
                    rotate(Rm, x[b, :3], r_e)
                    for c in range(3):
                        R_f[c, b] = r_e[c]
                fields_of(R_f, 0, B, f_filter, T_f, F_f, True, er, Bv, Gm)
            for b in range(B):
                if not due:
                    break
                zmag = zmag_b[b]
                if ukf:
                    ok, yu, Su, nis = _ukf_update(x[b], P[b], zmag, R_mag[0, 0], Rm, f_filter, Wm, Wc,
                                                  c_ukf, X, Z, r_e, Bv)
                    draw_bad[b] = not ok
                    innov[b, 0], innov[b, 1], innov[b, 2] = yu, Su, nis
                    continue
                # the |B| update (the gradient's rows as core.field_and_gradient assembles them)
                Bv[0], Bv[1], Bv[2] = F_f[0, b], F_f[1, b], F_f[2, b]
                r3, r4, r5, r6, r7 = F_f[3, b], F_f[4, b], F_f[5, b], F_f[6, b], F_f[7, b]
                Gm[0, 0], Gm[0, 1], Gm[0, 2] = r3, r4, r5
                Gm[1, 0], Gm[1, 1], Gm[1, 2] = r4, r6, r7
                Gm[2, 0], Gm[2, 1], Gm[2, 2] = r5, r7, -(r3 + r6)
                mag = math.sqrt(Bv[0] * Bv[0] + Bv[1] * Bv[1] + Bv[2] * Bv[2])
                for c in range(3):
                    er[c] = (Bv[0] * Gm[0, c] + Bv[1] * Gm[1, c] + Bv[2] * Gm[2, c]) / mag
                rotate_t(Rm, er, r_e)
                H[0, 0], H[0, 1], H[0, 2] = r_e[0], r_e[1], r_e[2]
                y[0] = zmag - mag
                nis, S = sequential_update(P[b], y, H, R_mag, dx)
                for c in range(6):
                    x[b, c] += dx[c]
                innov[b, 0], innov[b, 1], innov[b, 2] = y[0], S[0, 0], nis
        if not do_eval:
            wall_est += read_clock(clk, CLOCK_MONOTONIC, clock_buf) - c_start
            continue
        output = k % out_every == 0
        in_window = t >= ss_start - 1e-9
        if in_window:
            ss_steps += 1
        for b in range(B):
            finite = True
            for c in range(6):
                e[c] = x[b, c] - xt[b, c]
                if not math.isfinite(e[c]):
                    finite = False
                for d in range(6):
                    if not math.isfinite(P[b, c, d]):
                        finite = False
            sq_p = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
            sq_v = e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
            newly = False
            if not diverged[b]:
                why = 0
                if not finite:
                    why = REASON_NAN
                else:
                    pd = True
                    for c in range(6):
                        if not P[b, c, c] > 0.0:
                            pd = False
                    if pd and output:
                        pd = cholesky(P[b], L)
                    if ukf and draw_bad[b]:  # the filter's own factorisation failed (UKF.ok)
                        pd = False
                    if not pd:
                        why = REASON_NOT_PD
                    elif sq_p > pos_bound2:
                        why = REASON_BOUND
                if why:
                    diverged[b] = True
                    diverged_t[b] = t
                    reason[b] = why
                    newly = True
            if newly:
                x[b] = xt[b]
                P[b] = P0
            if in_window:
                ss_sumsq[0, b] += sq_p
                ss_sumsq[1, b] += sq_v
            if output:
                for c in range(6):
                    e[c] = x[b, c] - xt[b, c]
                rtn_matrix(xt[b], M)
                for grp in range(2):
                    o = 3 * grp
                    for a in range(3):
                        series[6 * grp + 2 * a, b, j] = (M[a, 0] * e[o] + M[a, 1] * e[o + 1]
                                                         + M[a, 2] * e[o + 2]) * (1e-3 if grp == 0 else 1.0)
                        v = 0.0
                        for p in range(3):
                            for q in range(3):
                                v += M[a, p] * P[b, o + p, o + q] * M[a, q]
                        scale = 1e-3 if grp == 0 else 1.0
                        series[6 * grp + 2 * a + 1, b, j] = math.sqrt(max(v, 0.0)) * scale
                ne = nees(e, P[b], L, w)
                if diverged[b]:
                    ne = np.nan
                series[12, b, j] = ne
                if in_window and math.isfinite(ne):
                    nees_sum[b] += ne
                    nees_count[b] += 1.0
        if output:
            j += 1
        wall_est += read_clock(clk, CLOCK_MONOTONIC, clock_buf) - c_start
    add_estimator_cpu(clk, clock_buf, cpu_seg0, wall_seg0, wall_est, cpu_est)
    return ss_steps, j


@njit(cache=True, error_model="numpy")
def _magnitude_and_jacobian(Rm, x, f_filter, r_e, Bv, Gm, er, H):
    """|B| at the ECI position of ``x`` and its Jacobian row ``H`` (6,) (FieldMagnitudeModel)."""
    rotate(Rm, x[:3], r_e)
    field_and_gradient(r_e, f_filter, Bv, Gm)
    mag = math.sqrt(Bv[0] * Bv[0] + Bv[1] * Bv[1] + Bv[2] * Bv[2])
    for c in range(3):
        er[c] = (Bv[0] * Gm[0, c] + Bv[1] * Gm[1, c] + Bv[2] * Gm[2, c]) / mag
    rotate_t(Rm, er, r_e)
    for c in range(3):
        H[c] = r_e[c]
        H[3 + c] = 0.0
    return mag


@njit(cache=True, nogil=True, error_model="numpy")
def batch_fit(x0_prior, info0, L0, Q, dt, n_steps, due, t_of, win_z, win_act, R, iterations,
              max_step_sigma, g_filter, f_filter, earth, x_out, P_out):
    """The batch start's Gauss–Newton MAP fit of every trial
    (:func:`odad.estimators.orbit_batch.batch_orbit_fit`, same steps, same order): ``info0``
    = P₀⁻¹ and ``L0`` its Cholesky factor (from numpy), ``due[m]`` a |B| sample at orbit step
    m of the window (time ``t_of[m]``, values ``win_z[:, m]``, availability ``win_act[:, m]``),
    ``R`` its variance.  Writes the state and covariance at the end of the window."""
    B = x0_prior.shape[0]
    Rm = np.zeros((3, 3))
    Phi_s = np.empty((6, 6))
    xn = np.empty(6)
    r_e = np.empty(3)
    Bv = np.empty(3)
    Gm = np.empty((3, 3))
    er = np.empty(3)
    Hrow = np.empty(6)
    J = np.empty(6)
    eye = np.eye(6)
    for b in range(B):
        x0 = x0_prior[b].copy()
        x = np.empty(6)
        Phi = np.empty((6, 6))
        A = np.empty((6, 6))
        Pq = np.zeros((6, 6))
        for it in range(iterations + 1):
            last = it == iterations
            x[:] = x0
            Phi[:, :] = eye
            A[:, :] = info0
            g = np.zeros(6)
            for i in range(6):
                v = 0.0
                for j in range(6):
                    v += info0[i, j] * (x0_prior[b, j] - x0[j])
                g[i] = v
            Pq[:, :] = 0.0
            for m in range(1, n_steps + 1):
                taylor2_stm(x, dt, g_filter, Phi_s)
                rk4_orbit(x, dt, g_filter, xn)
                x[:] = xn
                Phi[:, :] = Phi_s @ Phi
                if last:
                    Pq[:, :] = Phi_s @ Pq @ Phi_s.T + Q
                if not due[m]:
                    continue
                earth_rotation(earth, t_of[m], Rm)
                h = _magnitude_and_jacobian(Rm, x, f_filter, r_e, Bv, Gm, er, Hrow)
                for j in range(6):
                    v = 0.0
                    for k in range(6):
                        v += Hrow[k] * Phi[k, j]
                    J[j] = v
                if win_act[b, m]:
                    w = 1.0 / R
                    r = win_z[b, m] - h
                    for i in range(6):
                        for j in range(6):
                            A[i, j] += (w * J[i]) * J[j]
                        g[i] += (w * r) * J[i]
            if last:
                break
            sol = g.reshape(6, 1).copy()
            if not solve_small(A.copy(), sol):
                x0[:] = np.nan
                continue
            dx = sol[:, 0]
            # trust region in the prior's metric: |L0⁻¹ dx| ≤ max_step_sigma · √6 (shortened only)
            u = np.empty(6)
            s2 = 0.0
            for i in range(6):
                v = dx[i]
                for k in range(i):
                    v -= L0[i, k] * u[k]
                u[i] = v / L0[i, i]
                s2 += u[i] * u[i]
            size = math.sqrt(s2) / (max_step_sigma * math.sqrt(6.0))
            div = max(size, 1.0)
            for i in range(6):
                x0[i] = x0[i] + dx[i] / div
        Ainv = eye.copy()
        if not solve_small(A.copy(), Ainv):
            Ainv[:, :] = np.nan
        Pe = Phi @ Ainv @ Phi.T + Pq
        for i in range(6):
            x_out[b, i] = x[i]
            for j in range(6):
                P_out[b, i, j] = 0.5 * (Pe[i, j] + Pe[j, i])
