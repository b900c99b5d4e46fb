"""Compiled physics and filter primitives, one trial at a time (numba, ``nopython``).

Each function works on the arrays of *one* trial (vectors ``(3,)``, ``(6,)``, matrices
``(n, n)``); the segment kernels of :mod:`odad.kernels.orbit` and :mod:`odad.kernels.attitude`
loop over the trials of a chunk and call them, so there is no reduction across trials and a
trial's numbers do not depend on the batch it runs in.  The equations are those of the numpy
reference implementations they mirror (named in each docstring); results agree with them to
rounding (tested), not bit for bit (another order of the same floating-point operations).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---------------------------------------------------------------- gravity (odad.dynamics.gravity)


@njit(cache=True, error_model="numpy")
def zonal_terms(zeta, eps, deg, c2, c3, c4, derivs):
    """P, Q (and A, P_zeta, Q_zeta) of :meth:`odad.dynamics.gravity.ZonalGravity._terms`, p0 = 1."""
    z2 = zeta * zeta
    e2 = eps * eps
    t = c2 * e2
    T2 = t * (1.0 - 5.0 * z2)
    P = T2 + 1.0
    Q = t * zeta * (3.0 - 5.0 * z2) + zeta
    A3 = 5.0 * T2 + 3.0
    Pz = t * (-10.0 * zeta)
    Qz = t * (3.0 - 15.0 * z2) + 1.0
    if deg >= 3:
        t3 = c3 * e2 * eps
        T3 = t3 * zeta * (3.0 - 7.0 * z2)
        P += T3
        Q += t3 * (z2 * (6.0 - 7.0 * z2) - 0.6)
        if derivs:
            A3 += 6.0 * T3
            Pz += t3 * (3.0 - 21.0 * z2)
            Qz += t3 * zeta * (12.0 - 28.0 * z2)
    if deg >= 4:
        t4 = c4 * e2 * e2
        T4 = t4 * (1.0 + z2 * (21.0 * z2 - 14.0))
        P += T4
        Q += t4 * zeta * (5.0 + z2 * (21.0 * z2 - 70.0 / 3.0))
        if derivs:
            A3 += 7.0 * T4
            Pz += t4 * zeta * (84.0 * z2 - 28.0)
            Qz += t4 * (5.0 + z2 * (105.0 * z2 - 70.0))
    return P, Q, A3 + zeta * Pz, Pz, Qz


@njit(cache=True, error_model="numpy")
def zonal_acc(r, g, out):
    """Acceleration [m/s²] of zonal gravity at ``r`` (3,) [m] into ``out`` (3,).  ``g`` =
    (degree, mu, r_ref, c2, c3, c4)."""
    out[0], out[1], out[2] = _zonal_acc3(r[0], r[1], r[2], g)


@njit(cache=True, error_model="numpy")
def _zonal_acc3(x, y, z, g):
    """:func:`zonal_acc` on scalars (a tuple)."""
    deg, mu, rref, c2, c3, c4 = int(g[0]), g[1], g[2], g[3], g[4], g[5]
    rho = 1.0 / math.sqrt(x * x + y * y + z * z)
    if deg < 2:
        f3 = -mu * rho * rho * rho
        return x * f3, y * f3, z * f3
    zeta = z * rho
    P, Q, _, _, _ = zonal_terms(zeta, rref * rho, deg, c2, c3, c4, False)
    f2 = -mu * rho * rho
    fP = f2 * rho * P
    return x * fP, y * fP, f2 * Q


@njit(cache=True, error_model="numpy")
def zonal_gradient(r, g, grad):
    """Gravity gradient da/dr (3, 3) [1/s²] at ``r`` (closed form of ``ZonalGravity``)."""
    zonal_gradient_at(r[0], r[1], r[2], g, grad, 0, 0)


@njit(cache=True, error_model="numpy")
def zonal_gradient_at(x, y, z, g, grad, r0, c0):
    """:func:`zonal_gradient` at the scalars (x, y, z) into ``grad[r0:r0+3, c0:c0+3]`` (no view)."""
    deg, mu, rref, c2, c3, c4 = int(g[0]), g[1], g[2], g[3], g[4], g[5]
    rho = 1.0 / math.sqrt(x * x + y * y + z * z)
    ux, uy, uz = x * rho, y * rho, z * rho
    f3 = -mu * rho * rho * rho
    if deg < 2:
        fP = f3
        w = -3.0 * f3
        s = w * uz
        fQz = f3
    else:
        P, Q, A, Pz, Qz = zonal_terms(uz, rref * rho, deg, c2, c3, c4, True)
        fP = f3 * P
        w = -f3 * A
        s = f3 * Pz + w * uz
        fQz = f3 * Qz
    grad[r0, c0] = fP + w * ux * ux
    grad[r0 + 1, c0 + 1] = fP + w * uy * uy
    grad[r0 + 2, c0 + 2] = fQz + s * uz
    grad[r0, c0 + 1] = grad[r0 + 1, c0] = w * ux * uy
    grad[r0, c0 + 2] = grad[r0 + 2, c0] = s * ux
    grad[r0 + 1, c0 + 2] = grad[r0 + 2, c0 + 1] = s * uy


@njit(cache=True, error_model="numpy")
def rk4_orbit_into(x, dt, g, out, S):
    """:func:`rk4_orbit`; ``S`` (6, 6), the scratch of an earlier version, is not used (kept for
    callers)."""
    rk4_orbit(x, dt, g, out)


@njit(cache=True, error_model="numpy")
def rk4_orbit(x, dt, g, out):
    """One RK4 step of ``x = [r, v]`` (6,) under zonal gravity (``OrbitDynamics.step``) into
    ``out``, the stages held in scalars (no scratch arrays, no array views)."""
    h2 = 0.5 * dt
    x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
    a0, a1, a2 = _zonal_acc3(x0, x1, x2, g)  # k1 = (x3, x4, x5, a0, a1, a2)
    t0, t1, t2 = x0 + h2 * x3, x1 + h2 * x4, x2 + h2 * x5
    t3, t4, t5 = x3 + h2 * a0, x4 + h2 * a1, x5 + h2 * a2
    b0, b1, b2 = _zonal_acc3(t0, t1, t2, g)  # k2 = (t3, t4, t5, b0, b1, b2)
    u0, u1, u2 = x0 + h2 * t3, x1 + h2 * t4, x2 + h2 * t5
    u3, u4, u5 = x3 + h2 * b0, x4 + h2 * b1, x5 + h2 * b2
    c0, c1, c2 = _zonal_acc3(u0, u1, u2, g)  # k3 = (u3, u4, u5, c0, c1, c2)
    v0, v1, v2 = x0 + dt * u3, x1 + dt * u4, x2 + dt * u5
    v3, v4, v5 = x3 + dt * c0, x4 + dt * c1, x5 + dt * c2
    d0, d1, d2 = _zonal_acc3(v0, v1, v2, g)  # k4 = (v3, v4, v5, d0, d1, d2)
    f = dt / 6.0
    out[0] = x0 + (x3 + 2.0 * t3 + 2.0 * u3 + v3) * f
    out[1] = x1 + (x4 + 2.0 * t4 + 2.0 * u4 + v4) * f
    out[2] = x2 + (x5 + 2.0 * t5 + 2.0 * u5 + v5) * f
    out[3] = x3 + (a0 + 2.0 * b0 + 2.0 * c0 + d0) * f
    out[4] = x4 + (a1 + 2.0 * b1 + 2.0 * c1 + d1) * f
    out[5] = x5 + (a2 + 2.0 * b2 + 2.0 * c2 + d2) * f


@njit(cache=True, error_model="numpy")
def taylor2_stm(x, dt, g, Phi):
    """Φ = I + AΔt + (AΔt)²/2, A = [[0, I], [∂a/∂r, 0]] at ``x`` (``OrbitProcessModel``, no drag).
    The gradient G is written into Φ's lower-left block first (no scratch array) and read back."""
    zonal_gradient_at(x[0], x[1], x[2], g, Phi, 3, 0)
    # A dt = [[0, I dt], [G dt, 0]];  (A dt)^2 = [[G dt^2, 0], [0, G dt^2]]
    for i in range(3):
        for j in range(3):
            gij = Phi[3 + i, j]
            gd2 = 0.5 * gij * dt * dt
            d = 1.0 if i == j else 0.0
            Phi[i, j] = d + gd2
            Phi[3 + i, 3 + j] = d + gd2
            Phi[i, 3 + j] = dt if i == j else 0.0
            Phi[3 + i, j] = gij * dt


# ---------------------------------------------------------------- geomagnetic field (odad.dynamics.geomag)


@njit(cache=True, error_model="numpy")
def _tri(n, m):
    return n * (n + 1) // 2 + m


@njit(cache=True, error_model="numpy")
def harmonics(r, a, n_rec, gamma, t):
    """Scaled solid harmonics ``t`` (K, 2) at ECEF ``r`` (3,) [m] to degree ``n_rec`` by the
    Cunningham recursion of :class:`odad.dynamics.geomag._SolidHarmonicField`; ``gamma`` the
    recursion coefficients indexed by the packed (n, m)."""
    X, Y, Z = r[0] / a, r[1] / a, r[2] / a
    ir2 = 1.0 / (X * X + Y * Y + Z * Z)
    xr, yr, zr = X * ir2, Y * ir2, Z * ir2
    rinv = math.sqrt(ir2)
    qr, qi = rinv, 0.0  # q^n / rho
    t[0, 0], t[0, 1] = qr, qi
    for n in range(1, n_rec + 1):
        qr, qi = qr * xr - qi * yr, qr * yr + qi * xr
        k = _tri(n, n)
        t[k, 0], t[k, 1] = qr, qi
        km = _tri(n - 1, n - 1)
        ks = _tri(n, n - 1)
        t[ks, 0], t[ks, 1] = t[km, 0] * zr, t[km, 1] * zr
    for n in range(2, n_rec + 1):
        o0, o1, o2 = _tri(n, 0), _tri(n - 1, 0), _tri(n - 2, 0)
        for m in range(n - 1):
            gm = gamma[o0 + m] * ir2
            t[o0 + m, 0] = t[o1 + m, 0] * zr - gm * t[o2 + m, 0]
            t[o0 + m, 1] = t[o1 + m, 1] * zr - gm * t[o2 + m, 1]


@njit(cache=True, error_model="numpy")
def field(r, f, out):
    """Field B [T] (3,) at ECEF ``r`` [m]; ``f`` a :class:`FieldTables` tuple."""
    a, n_b, low_b, mat_b, _, _, _, gamma, t = f
    harmonics(r, a, n_b, gamma, t)
    K = _tri(n_b, n_b) + 1
    s0 = s1 = s2 = 0.0  # the three sums side by side: the same additions in the same order
    for k in range(low_b, K):
        c = 2 * (k - low_b)
        t0, t1 = t[k, 0], t[k, 1]
        s0 += mat_b[0, c] * t0 + mat_b[0, c + 1] * t1
        s1 += mat_b[1, c] * t0 + mat_b[1, c + 1] * t1
        s2 += mat_b[2, c] * t0 + mat_b[2, c + 1] * t1
    out[0], out[1], out[2] = s0, s1, s2


@njit(cache=True, error_model="numpy")
def field_and_gradient(r, f, B, G):
    """Field B [T] (3,) and gradient G = ∂B/∂r (3, 3) [T/m] at ECEF ``r`` (symmetric, trace-free)."""
    a, _, _, _, n_g, low_g, mat_g, gamma, t = f
    harmonics(r, a, n_g, gamma, t)
    K = _tri(n_g, n_g) + 1
    r0 = r1 = r2 = r3 = r4 = r5 = r6 = r7 = 0.0  # the 8 sums side by side (same order of additions)
    for k in range(low_g, K):
        c = 2 * (k - low_g)
        t0, t1 = t[k, 0], t[k, 1]
        r0 += mat_g[0, c] * t0 + mat_g[0, c + 1] * t1
        r1 += mat_g[1, c] * t0 + mat_g[1, c + 1] * t1
        r2 += mat_g[2, c] * t0 + mat_g[2, c + 1] * t1
        r3 += mat_g[3, c] * t0 + mat_g[3, c + 1] * t1
        r4 += mat_g[4, c] * t0 + mat_g[4, c + 1] * t1
        r5 += mat_g[5, c] * t0 + mat_g[5, c + 1] * t1
        r6 += mat_g[6, c] * t0 + mat_g[6, c + 1] * t1
        r7 += mat_g[7, c] * t0 + mat_g[7, c + 1] * t1
    B[0], B[1], B[2] = r0, r1, r2
    G[0, 0], G[0, 1], G[0, 2] = r3, r4, r5
    G[1, 0], G[1, 1], G[1, 2] = r4, r6, r7
    G[2, 0], G[2, 1], G[2, 2] = r5, r7, -(r3 + r6)


def field_tables(model):
    """The compiled evaluator's tables of an :class:`odad.dynamics.geomag.IGRFModel` (or any
    model built on ``_SolidHarmonicField``): ``(a, n_b, low_b, mat_b, n_g, low_g, mat_g, gamma,
    scratch)``; None for a model the kernels do not know."""
    eng = getattr(model, "_engine", None)
    if eng is None or not hasattr(eng, "_mat_bg"):
        return None
    n_max = eng._n
    n_top = n_max + 2
    d = np.zeros(_tri(n_top, n_top) + 1)
    d[0] = 1.0
    gamma = np.zeros_like(d)
    for n in range(1, n_top + 1):
        d[_tri(n, n)] = (2 * n - 1) * d[_tri(n - 1, n - 1)]
        d[_tri(n, n - 1)] = (2 * n - 1) * d[_tri(n - 1, n - 1)]
        for m in range(n - 1):
            d[_tri(n, m)] = (2 * n - 1) / (n - m) * d[_tri(n - 1, m)]
            gamma[_tri(n, m)] = (n + m - 1) / (n - m) * d[_tri(n - 2, m)] / d[_tri(n, m)]
    scratch = np.zeros((_tri(n_top, n_top) + 1, 2))
    return (float(eng._a), n_max + 1, int(eng._low_b), np.ascontiguousarray(eng._mat_b), n_top,
            int(eng._low_bg), np.ascontiguousarray(eng._mat_bg), gamma, scratch)


def gravity_params(gravity) -> np.ndarray:
    """``(degree, mu, r_ref, c2, c3, c4)`` of a :class:`~odad.dynamics.gravity.ZonalGravity` (with
    its point mass) for :func:`zonal_acc`; None for another model."""
    if not getattr(gravity, "central", False):
        return None
    return np.array([gravity.max_degree, gravity.mu, gravity.r_ref, gravity._c2, gravity._c3, gravity._c4])


@njit(cache=True, error_model="numpy")
def earth_rotation(earth, t, R):
    """ECI → ECEF rotation R3(GMST) at ``t`` [s], ``earth`` = (GMST at the epoch, rate) as
    :class:`odad.dynamics.timeframes.EarthRotation` (uniform rotation)."""
    th = (earth[0] + earth[1] * t) % (2.0 * math.pi)
    c, s = math.cos(th), math.sin(th)
    R[0, 0], R[0, 1], R[1, 0], R[1, 1] = c, s, -s, c
    R[2, 2] = 1.0


# ---------------------------------------------------------------- small linear algebra


@njit(cache=True, error_model="numpy")
def rotate(M, v, out):
    for i in range(3):
        out[i] = M[i, 0] * v[0] + M[i, 1] * v[1] + M[i, 2] * v[2]


@njit(cache=True, error_model="numpy")
def rotate_t(M, v, out):
    for i in range(3):
        out[i] = M[0, i] * v[0] + M[1, i] * v[1] + M[2, i] * v[2]


@njit(cache=True, error_model="numpy")
def symmetrize(P):
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s


@njit(cache=True, error_model="numpy")
def cholesky(P, L):
    """Lower Cholesky factor of P into L; False (L partly filled) when P is not positive definite."""
    n = P.shape[0]
    for j in range(n):
        s = P[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            s = P[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def nees(e, P, L, w):
    """eᵀ P⁻¹ e through the Cholesky factor; NaN when P does not factorise."""
    n = e.shape[0]
    if not cholesky(P, L):
        return np.nan
    s = 0.0
    for i in range(n):
        v = e[i]
        for k in range(i):
            v -= L[i, k] * w[k]
        w[i] = v / L[i, i]
        s += w[i] * w[i]
    return s


@njit(cache=True, error_model="numpy")
def propagate_cov(Phi, P, Q, out):
    """out = Φ P Φᵀ + Q, symmetrised: plain loops up to 6 × 6 (where a BLAS call and its
    temporaries cost more than the 432 multiply-adds; `benchmarks/bench_block_propagation.py`),
    numba's BLAS products above (at 12 × 12 the loops took ≈ 2× as long)."""
    n = P.shape[0]
    if n > 6:
        res = (Phi @ P) @ Phi.T
        for i in range(n):
            for j in range(n):
                out[i, j] = res[i, j] + Q[i, j]
        symmetrize(out)
        return
    propagate_cov_into(Phi, P, Q, out, np.empty((n, n)))


@njit(cache=True, error_model="numpy")
def propagate_cov_into(Phi, P, Q, out, tmp):
    """:func:`propagate_cov`'s loops (any n) with the caller's scratch ``tmp`` (n, n)."""
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            v = 0.0
            for k in range(n):
                v += Phi[i, k] * P[k, j]
            tmp[i, j] = v
    for i in range(n):
        for j in range(n):
            v = 0.0
            for k in range(n):
                v += tmp[i, k] * Phi[j, k]
            out[i, j] = v + Q[i, j]
    symmetrize(out)


@njit(cache=True, error_model="numpy")
def propagate_cov_rows(Phi, P, Q, out, tmp, PhiT):
    """:func:`propagate_cov_into` for 6 × 6 with both products as row updates (out[i, :] +=
    a · row) over constant bounds, which the compiler unrolls and vectorises (≈ 1.4× faster
    measured): every entry the same sum in the same order of k, so the same numbers; ``PhiT``
    (6, 6) scratch for Φᵀ."""
    for i in range(6):
        for j in range(6):
            PhiT[j, i] = Phi[i, j]
    for i in range(6):
        for j in range(6):
            tmp[i, j] = 0.0
        for k in range(6):
            f = Phi[i, k]
            for j in range(6):
                tmp[i, j] += f * P[k, j]
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
        for k in range(6):
            f = tmp[i, k]
            for j in range(6):
                out[i, j] += f * PhiT[k, j]
        for j in range(6):
            out[i, j] = out[i, j] + Q[i, j]
    symmetrize(out)


@njit(cache=True, error_model="numpy")
def propagate_att_cov(Phi, P, Q, out):
    """out = Φ P Φᵀ + Q, symmetrised, for the gyro-driven attitude STM of
    :func:`gyro_attitude_stm`, Φ = [[Φ_θθ, Φ_θβ], [0, I]] (6, 6): only the rows and columns
    of the attitude error are multiplied (Φ P = [Φ_θ P; P_β], (Φ P) Φᵀ = [· Φ_θᵀ | (Φ P)_β]),
    about half the flops of :func:`propagate_cov` and the same products where Φ is not 0 or 1."""
    propagate_att_cov_into(Phi, P, Q, out, np.empty((6, 6)))


@njit(cache=True, error_model="numpy")
def propagate_att_cov_into(Phi, P, Q, out, tmp):
    """:func:`propagate_att_cov` with the caller's scratch ``tmp`` (6, 6)."""
    for i in range(3):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += Phi[i, k] * P[k, j]
            tmp[i, j] = v
            tmp[3 + i, j] = P[3 + i, j]
    for i in range(6):
        for j in range(3):
            v = 0.0
            for k in range(6):
                v += tmp[i, k] * Phi[j, k]
            out[i, j] = v + Q[i, j]
            out[i, 3 + j] = tmp[i, 3 + j] + Q[i, 3 + j]
    symmetrize(out)


@njit(cache=True, error_model="numpy")
def right_mul_att_t(X, Phi):
    """X ← X Φᵀ in place for X (6, 6) and the gyro-driven Φ of :func:`propagate_att_cov`
    (the last three columns of X unchanged)."""
    for i in range(X.shape[0]):
        v0 = v1 = v2 = 0.0  # the three sums side by side (each in its order of k)
        for k in range(6):
            xk = X[i, k]
            v0 += xk * Phi[0, k]
            v1 += xk * Phi[1, k]
            v2 += xk * Phi[2, k]
        X[i, 0], X[i, 1], X[i, 2] = v0, v1, v2


@njit(cache=True, error_model="numpy")
def right_mul_t(X, Phi, tmp):
    """X ← X Φᵀ in place (X (n, 6), Φ (6, 6), scratch ``tmp`` like X)."""
    for i in range(X.shape[0]):
        for j in range(6):
            v = 0.0
            for k in range(6):
                v += X[i, k] * Phi[j, k]
            tmp[i, j] = v
    for i in range(X.shape[0]):
        for j in range(6):
            X[i, j] = tmp[i, j]


@njit(cache=True, error_model="numpy")
def left_mul(Phi, X, tmp):
    """X ← Φ X in place (Φ (6, 6), X (6, n), scratch ``tmp`` like X)."""
    for i in range(6):
        for j in range(X.shape[1]):
            v = 0.0
            for k in range(6):
                v += Phi[i, k] * X[k, j]
            tmp[i, j] = v
    for i in range(6):
        for j in range(X.shape[1]):
            X[i, j] = tmp[i, j]


@njit(cache=True, error_model="numpy")
def solve_small(A, Bm):
    """Solve ``A X = Bm`` in place for a small ``A`` (m, m) and right-hand sides ``Bm`` (m, r) by
    Gaussian elimination with partial pivoting (LAPACK gesv's method, without its call and
    copies); ``A`` is overwritten by its factors, ``Bm`` by X.  False for a singular ``A``."""
    m, r = Bm.shape
    for c in range(m):
        piv, big = c, abs(A[c, c])
        for i in range(c + 1, m):
            if abs(A[i, c]) > big:
                piv, big = i, abs(A[i, c])
        if not big > 0.0:
            return False
        if piv != c:
            for j in range(m):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
            for j in range(r):
                Bm[c, j], Bm[piv, j] = Bm[piv, j], Bm[c, j]
        for i in range(c + 1, m):
            f = A[i, c] / A[c, c]
            for j in range(c + 1, m):
                A[i, j] -= f * A[c, j]
            for j in range(r):
                Bm[i, j] -= f * Bm[c, j]
    for c in range(m - 1, -1, -1):
        for j in range(r):
            v = Bm[c, j]
            for k in range(c + 1, m):
                v -= A[c, k] * Bm[k, j]
            Bm[c, j] = v / A[c, c]
    return True


@njit(cache=True, error_model="numpy")
def _innovation_covariance(P, H, R):
    """``PHᵀ`` (n, m) and the symmetrised ``S = H P Hᵀ + R`` (m, m), as loops (products of size
    n·m: cheaper than numba's BLAS calls at these sizes)."""
    n, m = P.shape[0], H.shape[0]
    PHt = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            v = 0.0
            for k in range(n):
                v += P[i, k] * H[j, k]
            PHt[i, j] = v
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            v = 0.0
            for k in range(n):
                v += H[i, k] * PHt[k, j]
            S[i, j] = v + R[i, j]
    symmetrize(S)
    return PHt, S


@njit(cache=True, error_model="numpy")
def _nan_out(P, dx):
    """A diverging trial's update: NaN state correction and covariance (the loop marks it)."""
    for i in range(P.shape[0]):
        dx[i] = np.nan
        for j in range(P.shape[0]):
            P[i, j] = np.nan


@njit(cache=True, error_model="numpy")
def joseph_update(x, P, y, H, R, dx_out):
    """The EKF's Kalman update (Joseph form) of ``P`` (n, n) in place for residuals ``y`` (m,),
    ``H`` (m, n), ``R`` (m, m); returns the NIS and S, and writes the correction into ``dx_out``
    (n,) (the caller applies it to the state, on a manifold if need be).  ``S`` is solved for
    the right-hand sides [PHᵀᵀ | y] together, not inverted (mirrors
    :func:`odad.filters.ekf.gain_and_nis`), by :func:`solve_small` — numba's ``np.linalg.solve``
    copies and calls LAPACK per call, which costs more than the arithmetic at m ≤ 3."""
    n, m = P.shape[0], H.shape[0]
    PHt, S = _innovation_covariance(P, H, R)
    finite = np.all(np.isfinite(S)) and np.all(np.isfinite(PHt)) and np.all(np.isfinite(y))
    sol = np.empty((m, n + 1))
    if finite:
        for i in range(m):
            for j in range(n):
                sol[i, j] = PHt[j, i]
            sol[i, n] = y[i]
        if m == 1:
            for j in range(n + 1):
                sol[0, j] = sol[0, j] / S[0, 0]
        else:
            finite = solve_small(S.copy(), sol)
    if not finite:  # a diverging trial (or a singular S): NaN out, the trial loop marks it
        _nan_out(P, dx_out)
        return np.nan, S
    nis = 0.0
    for i in range(m):
        nis += y[i] * sol[i, n]
    # K = solᵀ (n, m)
    for i in range(n):
        v = 0.0
        for j in range(m):
            v += sol[j, i] * y[j]
        dx_out[i] = v
    IKH = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            v = 0.0
            for k in range(m):
                v += sol[k, i] * H[k, j]
            IKH[i, j] = -v
        IKH[i, i] += 1.0
    KR = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            v = 0.0
            for k in range(m):
                v += sol[k, i] * R[k, j]
            KR[i, j] = v
    P1 = (IKH @ P) @ IKH.T
    for i in range(n):
        for j in range(n):
            v = 0.0
            for k in range(m):
                v += KR[i, k] * sol[k, j]
            P[i, j] = P1[i, j] + v
    symmetrize(P)
    return nis, S


@njit(cache=True, error_model="numpy")
def sequential_update(P, y, H, R, dx_out):
    """The Kalman update of ``P`` (n, n) in place for a diagonal ``R`` (m, m), one scalar
    measurement after another (Bierman 1977, ch. V): for each row hᵢ, a = P hᵢᵀ,
    s = hᵢ a + rᵢ, δx += a (yᵢ − hᵢ δx) / s, P ← P − a aᵀ / s — algebraically the batch update
    of :func:`joseph_update` (the Joseph and the standard form coincide for the optimal gain),
    at O(m n²) instead of O(n³).  Returns the batch NIS yᵀ S⁻¹ y and S = H P Hᵀ + R of the
    prior (for the χ² test and the record); a non-finite S or y NaNs P and δx out."""
    n, m = P.shape[0], H.shape[0]
    a = np.empty(n)
    _, S = _innovation_covariance(P, H, R)
    finite = np.all(np.isfinite(S)) and np.all(np.isfinite(y))
    sol = np.empty((m, 1))
    if finite:
        for i in range(m):
            sol[i, 0] = y[i]
        finite = solve_small(S.copy(), sol)
    if not finite:
        _nan_out(P, dx_out)
        return np.nan, S
    nis = 0.0
    for i in range(m):
        nis += y[i] * sol[i, 0]
    for i in range(n):
        dx_out[i] = 0.0
    for i in range(m):
        for k in range(n):
            v = 0.0
            for j in range(n):
                v += P[k, j] * H[i, j]
            a[k] = v
        s_i = R[i, i]
        r_i = y[i]
        for k in range(n):
            s_i += H[i, k] * a[k]
            r_i -= H[i, k] * dx_out[k]
        g = r_i / s_i
        for k in range(n):
            dx_out[k] += a[k] * g
        for k in range(n):
            ak = a[k] / s_i
            for j in range(n):
                P[k, j] -= ak * a[j]
    symmetrize(P)
    return nis, S


@njit(cache=True, error_model="numpy")
def rtn_matrix(x, M):
    """ECI → RTN rotation (3, 3) of an orbit state (rows: radial, along-track, cross-track)."""
    r0, r1, r2 = x[0], x[1], x[2]
    rn = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    h0 = r1 * x[5] - r2 * x[4]
    h1 = r2 * x[3] - r0 * x[5]
    h2 = r0 * x[4] - r1 * x[3]
    hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    M[0, 0], M[0, 1], M[0, 2] = r0 / rn, r1 / rn, r2 / rn
    M[2, 0], M[2, 1], M[2, 2] = h0 / hn, h1 / hn, h2 / hn
    M[1, 0] = M[2, 1] * M[0, 2] - M[2, 2] * M[0, 1]
    M[1, 1] = M[2, 2] * M[0, 0] - M[2, 0] * M[0, 2]
    M[1, 2] = M[2, 0] * M[0, 1] - M[2, 1] * M[0, 0]


# ---------------------------------------------------------------- quaternions (odad.dynamics.quaternion)
# scalar-last q = [q1, q2, q3, q4], q ⊗ p the Shuster product, A(q) v the inertial → body rotation

SMALL_ANGLE = 1e-5


@njit(cache=True, error_model="numpy")
def _qmul4(q1, q2, q3, q4, p1, p2, p3, p4):
    """q ⊗ p on scalars (a tuple): :func:`qmul`'s operations."""
    return (q4 * p1 + p4 * q1 - (q2 * p3 - q3 * p2),
            q4 * p2 + p4 * q2 - (q3 * p1 - q1 * p3),
            q4 * p3 + p4 * q3 - (q1 * p2 - q2 * p1),
            q4 * p4 - (q1 * p1 + q2 * p2 + q3 * p3))


@njit(cache=True, error_model="numpy")
def qmul(q, p, out):
    out[0], out[1], out[2], out[3] = _qmul4(q[0], q[1], q[2], q[3], p[0], p[1], p[2], p[3])


@njit(cache=True, error_model="numpy")
def qnormalize(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] = q[i] / n


@njit(cache=True, error_model="numpy")
def _qrot3(q, v1, v2, v3):
    """A(q) v on scalars (a tuple): :func:`qrot`'s operations."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    t1 = 2.0 * (v2 * z - v3 * y)
    t2 = 2.0 * (v3 * x - v1 * z)
    t3 = 2.0 * (v1 * y - v2 * x)
    return (v1 + w * t1 - (y * t3 - z * t2),
            v2 + w * t2 - (z * t1 - x * t3),
            v3 + w * t3 - (x * t2 - y * t1))


@njit(cache=True, error_model="numpy")
def qrot(q, v, out):
    """A(q) v without forming A (as :func:`odad.dynamics.quaternion.quat_rotate`)."""
    out[0], out[1], out[2] = _qrot3(q, v[0], v[1], v[2])


@njit(cache=True, error_model="numpy")
def _rotvec_q4(p0, p1, p2):
    """q_from_rotvec on scalars (a tuple)."""
    th = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    if th < SMALL_ANGLE:
        k = 0.5 - th * th / 48.0
    else:
        k = math.sin(0.5 * th) / th
    return k * p0, k * p1, k * p2, math.cos(0.5 * th)


@njit(cache=True, error_model="numpy")
def q_from_rotvec(phi, out):
    out[0], out[1], out[2], out[3] = _rotvec_q4(phi[0], phi[1], phi[2])


@njit(cache=True, error_model="numpy")
def _q_rotvec3(q0, q1, q2, q3, out):
    """q_to_rotvec of the scalars (q0, q1, q2, q3) into ``out`` (3,)."""
    sgn = -1.0 if q3 < 0.0 else 1.0
    a, b, c, d = sgn * q0, sgn * q1, sgn * q2, sgn * q3
    s = math.sqrt(a * a + b * b + c * c)
    if s < 0.5 * SMALL_ANGLE:
        k = (2.0 / d) * (1.0 - s * s / (3.0 * d * d))
    else:
        k = 2.0 * math.atan2(s, d) / s
    out[0], out[1], out[2] = a * k, b * k, c * k


@njit(cache=True, error_model="numpy")
def q_to_rotvec(q, out):
    """Rotation vector of a unit quaternion, |φ| ≤ π (q and −q give the same φ)."""
    _q_rotvec3(q[0], q[1], q[2], q[3], out)


@njit(cache=True, error_model="numpy")
def attitude_error(q_ref, q, out):
    """δθ with q = δq(δθ) ⊗ q_ref: the rotation vector of q ⊗ q_ref*
    (:func:`odad.dynamics.quaternion.attitude_error_vector` (q_ref, q))."""
    d0, d1, d2, d3 = _qmul4(q[0], q[1], q[2], q[3], -q_ref[0], -q_ref[1], -q_ref[2], q_ref[3])
    _q_rotvec3(d0, d1, d2, d3, out)


@njit(cache=True, error_model="numpy")
def attitude_reset(q, dtheta, out):
    """q⁺ = δq(δθ) ⊗ q, normalised."""
    d0, d1, d2, d3 = _rotvec_q4(dtheta[0], dtheta[1], dtheta[2])
    out[0], out[1], out[2], out[3] = _qmul4(d0, d1, d2, d3, q[0], q[1], q[2], q[3])
    qnormalize(out)


@njit(cache=True, error_model="numpy")
def q_to_dcm(q, A):
    x, y, z, w = q[0], q[1], q[2], q[3]
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    A[0, 0] = ww + xx - yy - zz
    A[0, 1] = 2.0 * (xy + wz)
    A[0, 2] = 2.0 * (xz - wy)
    A[1, 0] = 2.0 * (xy - wz)
    A[1, 1] = ww - xx + yy - zz
    A[1, 2] = 2.0 * (yz + wx)
    A[2, 0] = 2.0 * (xz + wy)
    A[2, 1] = 2.0 * (yz - wx)
    A[2, 2] = ww - xx - yy + zz


@njit(cache=True, error_model="numpy")
def skew_into(v, S, r0, c0):
    """[v×] written into S[r0:r0+3, c0:c0+3]."""
    S[r0, c0], S[r0, c0 + 1], S[r0, c0 + 2] = 0.0, -v[2], v[1]
    S[r0 + 1, c0], S[r0 + 1, c0 + 1], S[r0 + 1, c0 + 2] = v[2], 0.0, -v[0]
    S[r0 + 2, c0], S[r0 + 2, c0 + 1], S[r0 + 2, c0 + 2] = -v[1], v[0], 0.0


# ---------------------------------------------------------------- attitude dynamics and the gyro


@njit(cache=True, error_model="numpy")
def _rb_f(q, w, tau, kk, jinv, dq, dw):
    dq[0], dq[1], dq[2], dq[3], dw[0], dw[1], dw[2] = _rb_f7(q[0], q[1], q[2], q[3], w[0], w[1], w[2],
                                                              tau, kk, jinv)


@njit(cache=True, error_model="numpy")
def _rb_f7(q0, q1, q2, q3, w0, w1, w2, tau, kk, jinv):
    """:func:`_rb_f` on scalars: (dq (4), dw (3)) as a tuple."""
    return (0.5 * (q3 * w0 + q1 * w2 - q2 * w1),
            0.5 * (q3 * w1 + q2 * w0 - q0 * w2),
            0.5 * (q3 * w2 + q0 * w1 - q1 * w0),
            -0.5 * (q0 * w0 + q1 * w1 + q2 * w2),
            kk[0] * w1 * w2 + jinv[0] * tau[0],
            kk[1] * w2 * w0 + jinv[1] * tau[1],
            kk[2] * w0 * w1 + jinv[2] * tau[2])


@njit(cache=True, error_model="numpy")
def rigid_body_step(q, w, dt, tau, kk, jinv):
    """One RK4 step of a rigid body in principal axes under a torque held over the step, in
    place (:class:`odad.dynamics.principal_body.PrincipalAxisRigidBody`); ``kk`` = ((J2−J3)/J1,
    (J3−J1)/J2, (J1−J2)/J3), ``jinv`` = 1/J."""
    _rigid_body_rk4(q, w, dt, tau, kk, jinv)


@njit(cache=True, error_model="numpy")
def rigid_body_step_into(q, w, dt, tau, kk, jinv, S):
    """:func:`rigid_body_step`; ``S`` (10, 4), the scratch of an earlier version, is not used
    (kept for callers)."""
    _rigid_body_rk4(q, w, dt, tau, kk, jinv)


@njit(cache=True, error_model="numpy")
def _rigid_body_rk4(q, w, dt, tau, kk, jinv):
    """:func:`rigid_body_step`'s RK4 with the stages held in scalars (no scratch arrays, no
    array views)."""
    h = 0.5 * dt
    q0, q1, q2, q3, w0, w1, w2 = q[0], q[1], q[2], q[3], w[0], w[1], w[2]
    a0, a1, a2, a3, aw0, aw1, aw2 = _rb_f7(q0, q1, q2, q3, w0, w1, w2, tau, kk, jinv)
    b0, b1, b2, b3, bw0, bw1, bw2 = _rb_f7(q0 + h * a0, q1 + h * a1, q2 + h * a2, q3 + h * a3,
                                           w0 + h * aw0, w1 + h * aw1, w2 + h * aw2, tau, kk, jinv)
    c0, c1, c2, c3, cw0, cw1, cw2 = _rb_f7(q0 + h * b0, q1 + h * b1, q2 + h * b2, q3 + h * b3,
                                           w0 + h * bw0, w1 + h * bw1, w2 + h * bw2, tau, kk, jinv)
    d0, d1, d2, d3, dw0, dw1, dw2 = _rb_f7(q0 + dt * c0, q1 + dt * c1, q2 + dt * c2, q3 + dt * c3,
                                           w0 + dt * cw0, w1 + dt * cw1, w2 + dt * cw2, tau, kk, jinv)
    c = dt / 6.0
    q[0] = q0 + c * (a0 + 2.0 * (b0 + c0) + d0)
    q[1] = q1 + c * (a1 + 2.0 * (b1 + c1) + d1)
    q[2] = q2 + c * (a2 + 2.0 * (b2 + c2) + d2)
    q[3] = q3 + c * (a3 + 2.0 * (b3 + c3) + d3)
    w[0] = w0 + c * (aw0 + 2.0 * (bw0 + cw0) + dw0)
    w[1] = w1 + c * (aw1 + 2.0 * (bw1 + cw1) + dw1)
    w[2] = w2 + c * (aw2 + 2.0 * (bw2 + cw2) + dw2)
    qnormalize(q)


@njit(cache=True, error_model="numpy")
def gravity_gradient_torque(r, q, J, mu, out):
    """τ = 3μ/|r|⁵ r_B × (J r_B), r_B = A(q) r, principal inertia ``J`` (3,) [N m]."""
    rb0, rb1, rb2 = _qrot3(q, r[0], r[1], r[2])
    r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    k = 3.0 * mu / (r2 * r2 * math.sqrt(r2))
    j0, j1, j2 = J[0] * rb0, J[1] * rb1, J[2] * rb2
    out[0] = (rb1 * j2 - rb2 * j1) * k
    out[1] = (rb2 * j0 - rb0 * j2) * k
    out[2] = (rb0 * j1 - rb1 * j0) * k


@njit(cache=True, error_model="numpy")
def gyro_attitude_stm(w, dt, Phi):
    """Φ (6, 6) of [δθ, δβ] over ``dt`` for the estimated rate ``w`` (3,)
    (:func:`odad.estimators.attitude_models.gyro_attitude_stm`, Crassidis & Junkins eq. 7.45).
    [w×] and [w×]² as tuples (no scratch arrays), the same products as with arrays."""
    wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    wt = wn * dt
    w2 = wn * wn
    if wt < 1e-4:
        c1 = dt - w2 * dt**3 / 6.0
        c2 = dt * dt / 2.0 - w2 * dt**4 / 24.0
        c3 = dt**3 / 6.0 - w2 * dt**5 / 120.0
    else:
        s = math.sin(wt)
        c1 = s / wn
        c2 = (1.0 - math.cos(wt)) / w2
        c3 = (wt - s) / (w2 * wn)
    W = ((0.0, -w[2], w[1]), (w[2], 0.0, -w[0]), (-w[1], w[0], 0.0))
    for i in range(3):
        for j in range(3):
            W2ij = W[i][0] * W[0][j] + W[i][1] * W[1][j] + W[i][2] * W[2][j]
            d = 1.0 if i == j else 0.0
            Phi[i, j] = d - W[i][j] * c1 + W2ij * c2
            Phi[i, 3 + j] = W[i][j] * c2 - d * dt - W2ij * c3
            Phi[3 + i, j] = 0.0
            Phi[3 + i, 3 + j] = d


# ---------------------------------------------------------------- the field of many trials side by side
FIELD_BLOCK, FIELD_BLOCK_MIN = 64, 16  # positions side by side in the field sums, and the fewest worth it


@njit(cache=True, error_model="numpy")
def harmonics_batch(R, b0, nb, a, n_rec, gamma, T):
    """:func:`harmonics` of the ``nb`` ECEF positions ``R[:, b0:b0 + nb]`` [m] side by side:
    ``T`` (K, 2, nb+) with the trials last, so that each operation runs over the trials in one
    vectorisable loop (every trial's operations those of :func:`harmonics`, in its order).  Rows
    are taken as 1-D views before the loops (indexed inside them, from arrays LLVM cannot prove
    distinct, they measured slower)."""
    X = np.empty(nb)
    Y = np.empty(nb)
    Z = np.empty(nb)
    I2 = np.empty(nb)
    R0, R1, R2 = R[0], R[1], R[2]
    t00, t01 = T[0, 0], T[0, 1]
    for b in range(nb):
        Xb, Yb, Zb = R0[b0 + b] / a, R1[b0 + b] / a, R2[b0 + b] / a
        ir2 = 1.0 / (Xb * Xb + Yb * Yb + Zb * Zb)
        X[b], Y[b], Z[b], I2[b] = Xb * ir2, Yb * ir2, Zb * ir2, ir2
        t00[b] = math.sqrt(ir2)
        t01[b] = 0.0
    for n in range(1, n_rec + 1):
        tk0, tk1 = T[_tri(n, n), 0], T[_tri(n, n), 1]
        tm0, tm1 = T[_tri(n - 1, n - 1), 0], T[_tri(n - 1, n - 1), 1]
        ts0, ts1 = T[_tri(n, n - 1), 0], T[_tri(n, n - 1), 1]
        for b in range(nb):
            qr, qi = tm0[b], tm1[b]
            xr, yr, zr = X[b], Y[b], Z[b]
            tk0[b] = qr * xr - qi * yr
            tk1[b] = qr * yr + qi * xr
            ts0[b] = qr * zr
            ts1[b] = qi * zr
    for n in range(2, n_rec + 1):
        o0, o1, o2 = _tri(n, 0), _tri(n - 1, 0), _tri(n - 2, 0)
        for m in range(n - 1):
            g = gamma[o0 + m]
            d0, d1 = T[o0 + m, 0], T[o0 + m, 1]
            u0, u1 = T[o1 + m, 0], T[o1 + m, 1]
            w0, w1 = T[o2 + m, 0], T[o2 + m, 1]
            for b in range(nb):
                gm = g * I2[b]
                zr = Z[b]
                d0[b] = u0[b] * zr - gm * w0[b]
                d1[b] = u1[b] * zr - gm * w1[b]


@njit(cache=True, error_model="numpy")
def field_batch(R, b0, nb, f, T, out):
    """:func:`field` of the ECEF positions ``R[:, b0:b0 + nb]`` into ``out[:, b0:b0 + nb]``,
    the trials side by side (scratch ``T`` (K, 2, nb+)); bit-identical to :func:`field` per
    trial (a trial's three sums in one pass over the harmonics, each in its order)."""
    a, n_b, low_b, mat_b, _, _, _, gamma, _ = f
    harmonics_batch(R, b0, nb, a, n_b, gamma, T)
    K = _tri(n_b, n_b) + 1
    acc = np.zeros((3, nb))
    s0, s1, s2 = acc[0], acc[1], acc[2]
    for k in range(low_b, K):
        c = 2 * (k - low_b)
        m00, m01, m10, m11, m20, m21 = (mat_b[0, c], mat_b[0, c + 1], mat_b[1, c], mat_b[1, c + 1],
                                        mat_b[2, c], mat_b[2, c + 1])
        tk0, tk1 = T[k, 0], T[k, 1]
        for b in range(nb):
            t0, t1 = tk0[b], tk1[b]
            s0[b] += m00 * t0 + m01 * t1
            s1[b] += m10 * t0 + m11 * t1
            s2[b] += m20 * t0 + m21 * t1
    for r in range(3):
        for b in range(nb):
            out[r, b0 + b] = acc[r, b]


@njit(cache=True, error_model="numpy")
def field_and_gradient_batch(R, b0, nb, f, T, out):
    """:func:`field_and_gradient` of the ECEF positions ``R[:, b0:b0 + nb]``, the trials side by
    side (scratch ``T`` (K, 2, nb+)): ``out[:, b0:b0 + nb]`` the rows B (3) and the gradient's
    independent entries G00, G01, G02, G11, G12 (G22 = −(G00 + G11)); bit-identical to
    :func:`field_and_gradient` per trial (its 8 sums in one pass over the harmonics, each in its
    order: one read of a harmonic for all 8, not one loop per row)."""
    a, _, _, _, n_g, low_g, mat_g, gamma, _ = f
    harmonics_batch(R, b0, nb, a, n_g, gamma, T)
    K = _tri(n_g, n_g) + 1
    acc = np.zeros((8, nb))
    r0, r1, r2, r3, r4, r5, r6, r7 = acc[0], acc[1], acc[2], acc[3], acc[4], acc[5], acc[6], acc[7]
    for k in range(low_g, K):
        c = 2 * (k - low_g)
        a0, c0 = mat_g[0, c], mat_g[0, c + 1]
        a1, c1 = mat_g[1, c], mat_g[1, c + 1]
        a2, c2 = mat_g[2, c], mat_g[2, c + 1]
        a3, c3 = mat_g[3, c], mat_g[3, c + 1]
        a4, c4 = mat_g[4, c], mat_g[4, c + 1]
        a5, c5 = mat_g[5, c], mat_g[5, c + 1]
        a6, c6 = mat_g[6, c], mat_g[6, c + 1]
        a7, c7 = mat_g[7, c], mat_g[7, c + 1]
        tk0, tk1 = T[k, 0], T[k, 1]
        for b in range(nb):
            t0, t1 = tk0[b], tk1[b]
            r0[b] += a0 * t0 + c0 * t1
            r1[b] += a1 * t0 + c1 * t1
            r2[b] += a2 * t0 + c2 * t1
            r3[b] += a3 * t0 + c3 * t1
            r4[b] += a4 * t0 + c4 * t1
            r5[b] += a5 * t0 + c5 * t1
            r6[b] += a6 * t0 + c6 * t1
            r7[b] += a7 * t0 + c7 * t1
    for r in range(8):
        for b in range(nb):
            out[r, b0 + b] = acc[r, b]


@njit(cache=True, error_model="numpy")
def fields_of(R, b_lo, b_hi, f, T, out, gradient, r, Bv, G):
    """The field at the ECEF positions ``R[:, b_lo:b_hi]`` into ``out[:3, b_lo:b_hi]`` (with
    ``gradient`` the rows of :func:`field_and_gradient_batch`): side by side in blocks of
    ``FIELD_BLOCK`` from ``FIELD_BLOCK_MIN`` positions on, one at a time below (the same numbers);
    ``r``, ``Bv`` (3,) and ``G`` (3, 3) scratch of the one-at-a-time calls."""
    if b_hi - b_lo >= FIELD_BLOCK_MIN:
        for b0 in range(b_lo, b_hi, FIELD_BLOCK):
            nb = min(FIELD_BLOCK, b_hi - b0)
            if gradient:
                field_and_gradient_batch(R, b0, nb, f, T, out)
            else:
                field_batch(R, b0, nb, f, T, out)
        return
    for b in range(b_lo, b_hi):
        for c in range(3):
            r[c] = R[c, b]
        if gradient:
            field_and_gradient(r, f, Bv, G)
            out[3, b], out[4, b], out[5, b] = G[0, 0], G[0, 1], G[0, 2]
            out[6, b], out[7, b] = G[1, 1], G[1, 2]
        else:
            field(r, f, Bv)
        out[0, b], out[1, b], out[2, b] = Bv[0], Bv[1], Bv[2]


# ---------------------------------------------------------------- the kernels' CPU accounting
# The thread CPU clock is a system call on this kind of virtual machine (≈ 0.6–0.8 µs a read),
# CLOCK_MONOTONIC is read in user space (vDSO, ≈ 25 ns): a kernel reads the thread clock at its
# segment's ends only, times its estimator part of each step on the monotonic clock and
# apportions the segment's CPU by that share.
CLOCK_THREAD_CPUTIME, CLOCK_MONOTONIC = 3, 1  # Linux's clock ids (time.CLOCK_THREAD_CPUTIME_ID, …)


@njit(cache=True, error_model="numpy")
def read_clock(clk, clock_id, buf):
    """Seconds of the clock ``clock_id`` by libc's ``clock_gettime`` ``clk``
    (:func:`odad.kernels.attitude.thread_clock`) into ``buf`` (2,) int64."""
    clk(clock_id, buf.ctypes)
    return buf[0] + 1e-9 * buf[1]


@njit(cache=True, error_model="numpy")
def add_estimator_cpu(clk, buf, cpu_seg0, wall_seg0, wall_est, cpu_est):
    """At a segment's end: add to ``cpu_est[0]`` the segment's thread CPU since ``cpu_seg0``
    times the estimator's share ``wall_est`` of its monotonic time since ``wall_seg0``."""
    wall_seg = read_clock(clk, CLOCK_MONOTONIC, buf) - wall_seg0
    cpu_seg = read_clock(clk, CLOCK_THREAD_CPUTIME, buf) - cpu_seg0
    if wall_seg > 0.0:
        cpu_est[0] += cpu_seg * min(wall_est / wall_seg, 1.0)
