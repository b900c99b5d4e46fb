"""The geomagnetic field of several trials side by side (SIMD across trials).

:func:`odad.kernels.core.field` and :func:`~odad.kernels.core.field_and_gradient` evaluate one
position: the Cunningham recursion of the solid harmonics is a chain of dependent products and
the sums over the harmonics one accumulator each, so a trial's field is scalar code.  The
trials of a chunk need the field at the same step, each at its own position, with the same
operations — so here up to :data:`LANES` trials are evaluated together, every recursion step and
every term of the sums one loop over the trials ("lanes") that LLVM turns into vector
instructions.  Each lane does exactly the scalar functions' operations in their order, so the
numbers are the same bit for bit (``tests/test_kernels_lanes.py``).

Positions and outputs are rows ``b0 … b0 + nb − 1`` of the caller's per-trial arrays (ECI [m],
``Rm`` the ECI → ECEF rotation of the step); ``T`` (K, 2, LANES) and ``V`` (12, LANES) are
scratch from :func:`lane_scratch`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .core import _tri

# Trials per block.  LLVM's vector body takes 32 lanes per iteration (8 doubles × an interleave of
# 4); fewer lanes run its scalar remainder — measured at 16 lanes only 1.6× faster than one trial
# at a time, at 32 lanes 3.4–3.9×, at 64 lanes 4–5× (degree 13 field 835 → 159 ns per trial, degree
# 10 field and gradient 883 → 221 ns; ``benchmarks/bench_field_lanes.py``).  The harmonics of 64
# trials to degree 14 take 123 kB: the L2 cache.
LANES = 64
MIN_LANES = 32  # below this a caller evaluates one trial at a time (the same numbers)
VEC = {"cache": True, "error_model": "numpy"}


def lane_scratch(f):
    """``(T, V)`` for :func:`field_eci_lanes` / :func:`field_and_gradient_eci_lanes` with the
    tables ``f`` (:func:`odad.kernels.core.field_tables`)."""
    K = max(_tri(f[1], f[1]), _tri(f[4], f[4])) + 1
    return np.zeros((K, 2, LANES)), np.zeros((12, LANES))


@njit(**VEC)
def lane_work(f1, f2):
    """``(T, V, S)`` scratch for the lane functions with either of the tables ``f1``, ``f2``
    (a kernel's truth and filter fields), allocated inside a compiled segment."""
    K = max(_tri(f1[1], f1[1]), _tri(f1[4], f1[4]), _tri(f2[1], f2[1]), _tri(f2[4], f2[4])) + 1
    return np.zeros((K, 2, LANES)), np.zeros((12, LANES)), np.zeros((8, LANES))


@njit(**VEC)
def _to_ecef(Rm, x, b0, nb, V):
    """ECEF position of each lane into rows 0–2 of ``V`` (:func:`odad.kernels.core.rotate`)."""
    m00, m01, m02 = Rm[0, 0], Rm[0, 1], Rm[0, 2]
    m10, m11, m12 = Rm[1, 0], Rm[1, 1], Rm[1, 2]
    m20, m21, m22 = Rm[2, 0], Rm[2, 1], Rm[2, 2]
    for i in range(nb):
        v0, v1, v2 = x[b0 + i, 0], x[b0 + i, 1], x[b0 + i, 2]
        V[0, i] = m00 * v0 + m01 * v1 + m02 * v2
        V[1, i] = m10 * v0 + m11 * v1 + m12 * v2
        V[2, i] = m20 * v0 + m21 * v1 + m22 * v2


@njit(**VEC)
def _harmonics_lanes(a, n_rec, gamma, T, V, nb):
    """:func:`odad.kernels.core.harmonics` of each lane's ECEF position (rows 0–2 of ``V``) into
    ``T[:, :, lane]``; rows 3–5 of ``V`` keep x/ρ², y/ρ², z/ρ² and row 6 1/ρ² (ρ = |r|/a)."""
    xr, yr, zr, ir2 = V[3], V[4], V[5], V[6]
    qr, qi = V[7], V[8]
    t00, t01 = T[0, 0], T[0, 1]
    for i in range(nb):
        X, Y, Z = V[0, i] / a, V[1, i] / a, V[2, i] / a
        s = 1.0 / (X * X + Y * Y + Z * Z)
        ir2[i] = s
        xr[i], yr[i], zr[i] = X * s, Y * s, Z * s
        qr[i], qi[i] = math.sqrt(s), 0.0
        t00[i], t01[i] = qr[i], qi[i]
    for n in range(1, n_rec + 1):
        k = _tri(n, n)
        km = _tri(n - 1, n - 1)
        ks = _tri(n, n - 1)
        tk0, tk1 = T[k, 0], T[k, 1]
        tm0, tm1 = T[km, 0], T[km, 1]
        ts0, ts1 = T[ks, 0], T[ks, 1]
        for i in range(nb):
            a_r, a_i = qr[i], qi[i]
            b_r, b_i = a_r * xr[i] - a_i * yr[i], a_r * yr[i] + a_i * xr[i]
            qr[i], qi[i] = b_r, b_i
            tk0[i], tk1[i] = b_r, b_i
            ts0[i], ts1[i] = tm0[i] * zr[i], tm1[i] * zr[i]
    for n in range(2, n_rec + 1):
        o0, o1, o2 = _tri(n, 0), _tri(n - 1, 0), _tri(n - 2, 0)
        for m in range(n - 1):
            g = gamma[o0 + m]
            d0, d1 = T[o0 + m, 0], T[o0 + m, 1]
            u0, u1 = T[o1 + m, 0], T[o1 + m, 1]
            w0, w1 = T[o2 + m, 0], T[o2 + m, 1]
            for i in range(nb):
                gm = g * ir2[i]
                d0[i] = u0[i] * zr[i] - gm * w0[i]
                d1[i] = u1[i] * zr[i] - gm * w1[i]


@njit(**VEC)
def field_eci_lanes(Rm, x, b0, nb, f, T, V, out):
    """ECI field [T] at the ECI positions ``x[b0 + i, :3]`` into ``out[b0 + i]``, i < nb ≤
    LANES (:func:`odad.kernels.attitude._field_eci` of each, bit for bit)."""
    a, n_b, low_b, mat_b = f[0], f[1], f[2], f[3]
    gamma = f[7]
    _to_ecef(Rm, x, b0, nb, V)
    _harmonics_lanes(a, n_b, gamma, T, V, nb)
    K = _tri(n_b, n_b) + 1
    s0, s1, s2 = V[9], V[10], V[11]
    for i in range(nb):
        s0[i] = 0.0
        s1[i] = 0.0
        s2[i] = 0.0
    for k in range(low_b, K):
        c = 2 * (k - low_b)
        a0, b0_ = mat_b[0, c], mat_b[0, c + 1]
        a1, b1 = mat_b[1, c], mat_b[1, c + 1]
        a2, b2 = mat_b[2, c], mat_b[2, c + 1]
        tk0, tk1 = T[k, 0], T[k, 1]
        for i in range(nb):
            t0, t1 = tk0[i], tk1[i]
            s0[i] += a0 * t0 + b0_ * t1
            s1[i] += a1 * t0 + b1 * t1
            s2[i] += a2 * t0 + b2 * t1
    m00, m01, m02 = Rm[0, 0], Rm[0, 1], Rm[0, 2]
    m10, m11, m12 = Rm[1, 0], Rm[1, 1], Rm[1, 2]
    m20, m21, m22 = Rm[2, 0], Rm[2, 1], Rm[2, 2]
    for i in range(nb):  # Rᵀ b (:func:`odad.kernels.core.rotate_t`)
        v0, v1, v2 = s0[i], s1[i], s2[i]
        out[b0 + i, 0] = m00 * v0 + m10 * v1 + m20 * v2
        out[b0 + i, 1] = m01 * v0 + m11 * v1 + m21 * v2
        out[b0 + i, 2] = m02 * v0 + m12 * v1 + m22 * v2


@njit(**VEC)
def field_and_gradient_eci_lanes(Rm, x, b0, nb, f, T, V, S, B_out, G_out, ecef=False):
    """ECI field [T] and gradient ∂B/∂r [T/m] at ``x[b0 + i, :3]`` into ``B_out[b0 + i]``
    (3,) and ``G_out[b0 + i]`` (3, 3), i < nb ≤ LANES
    (:func:`odad.kernels.attitude._field_and_gradient_eci` of each, bit for bit); ``S`` (8,
    LANES) scratch for the sums.  ``ecef``: B and G in ECEF instead (what
    :func:`odad.kernels.core.field_and_gradient` gives at the rotated position)."""
    a, n_g, low_g, mat_g = f[0], f[4], f[5], f[6]
    gamma = f[7]
    _to_ecef(Rm, x, b0, nb, V)
    _harmonics_lanes(a, n_g, gamma, T, V, nb)
    K = _tri(n_g, n_g) + 1
    r0, r1, r2, r3, r4, r5, r6, r7 = S[0], S[1], S[2], S[3], S[4], S[5], S[6], S[7]
    for i in range(nb):
        r0[i] = 0.0
        r1[i] = 0.0
        r2[i] = 0.0
        r3[i] = 0.0
        r4[i] = 0.0
        r5[i] = 0.0
        r6[i] = 0.0
        r7[i] = 0.0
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
        for i in range(nb):
            t0, t1 = tk0[i], tk1[i]
            r0[i] += a0 * t0 + c0 * t1
            r1[i] += a1 * t0 + c1 * t1
            r2[i] += a2 * t0 + c2 * t1
            r3[i] += a3 * t0 + c3 * t1
            r4[i] += a4 * t0 + c4 * t1
            r5[i] += a5 * t0 + c5 * t1
            r6[i] += a6 * t0 + c6 * t1
            r7[i] += a7 * t0 + c7 * t1
    if ecef:
        for i in range(nb):
            B_out[b0 + i, 0], B_out[b0 + i, 1], B_out[b0 + i, 2] = r0[i], r1[i], r2[i]
            G_out[b0 + i, 0, 0], G_out[b0 + i, 0, 1], G_out[b0 + i, 0, 2] = r3[i], r4[i], r5[i]
            G_out[b0 + i, 1, 0], G_out[b0 + i, 1, 1], G_out[b0 + i, 1, 2] = r4[i], r6[i], r7[i]
            G_out[b0 + i, 2, 0], G_out[b0 + i, 2, 1], G_out[b0 + i, 2, 2] = r5[i], r7[i], -(r3[i] + r6[i])
        return
    m00, m01, m02 = Rm[0, 0], Rm[0, 1], Rm[0, 2]
    m10, m11, m12 = Rm[1, 0], Rm[1, 1], Rm[1, 2]
    m20, m21, m22 = Rm[2, 0], Rm[2, 1], Rm[2, 2]
    for i in range(nb):
        v0, v1, v2 = r0[i], r1[i], r2[i]
        B_out[b0 + i, 0] = m00 * v0 + m10 * v1 + m20 * v2
        B_out[b0 + i, 1] = m01 * v0 + m11 * v1 + m21 * v2
        B_out[b0 + i, 2] = m02 * v0 + m12 * v1 + m22 * v2
        # G (ECEF, symmetric, trace-free) and Rᵀ G R as _field_and_gradient_eci: tmp = Rᵀ G,
        # then tmp R, each entry the same three products in the same order
        g00, g01, g02 = r3[i], r4[i], r5[i]
        g10, g11, g12 = r4[i], r6[i], r7[i]
        g20, g21, g22 = r5[i], r7[i], -(r3[i] + r6[i])
        u00 = m00 * g00 + m10 * g10 + m20 * g20
        u01 = m00 * g01 + m10 * g11 + m20 * g21
        u02 = m00 * g02 + m10 * g12 + m20 * g22
        u10 = m01 * g00 + m11 * g10 + m21 * g20
        u11 = m01 * g01 + m11 * g11 + m21 * g21
        u12 = m01 * g02 + m11 * g12 + m21 * g22
        u20 = m02 * g00 + m12 * g10 + m22 * g20
        u21 = m02 * g01 + m12 * g11 + m22 * g21
        u22 = m02 * g02 + m12 * g12 + m22 * g22
        G_out[b0 + i, 0, 0] = u00 * m00 + u01 * m10 + u02 * m20
        G_out[b0 + i, 0, 1] = u00 * m01 + u01 * m11 + u02 * m21
        G_out[b0 + i, 0, 2] = u00 * m02 + u01 * m12 + u02 * m22
        G_out[b0 + i, 1, 0] = u10 * m00 + u11 * m10 + u12 * m20
        G_out[b0 + i, 1, 1] = u10 * m01 + u11 * m11 + u12 * m21
        G_out[b0 + i, 1, 2] = u10 * m02 + u11 * m12 + u12 * m22
        G_out[b0 + i, 2, 0] = u20 * m00 + u21 * m10 + u22 * m20
        G_out[b0 + i, 2, 1] = u20 * m01 + u21 * m11 + u22 * m21
        G_out[b0 + i, 2, 2] = u20 * m02 + u21 * m12 + u22 * m22
