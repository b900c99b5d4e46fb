"""Gauss second-order filter (odad.filters.gsof) against independent oracles.

Oracles: closed-form moments of Gaussian quadratic forms (for ``h(x) = xᵀAx``, ``x ~ N(0, P)``:
``E[h] = tr(AP)``, ``Cov[h_A, h_B] = 2 tr(APBP)``; Isserlis' theorem), a Monte-Carlo estimate
of the same moments with a tolerance set by the sample count, the EKF (every step must be
the EKF's when the Hessians vanish), and the exact moments of ``z = x² + v`` for scalar
Gaussian ``x``.
"""

from __future__ import annotations

import numpy as np
import pytest

from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.gsof import GaussSecondOrderFilter, second_order_terms

RNG = np.random.default_rng(2024)


def _spd(rng, n, scale=1.0):
    A = rng.standard_normal((n, n))
    return scale * (A @ A.T / n + 0.3 * np.eye(n))


def _sym(rng, n):
    A = rng.standard_normal((n, n))
    return 0.5 * (A + A.T)


# ------------------------------------------------------------------ second_order_terms


def test_second_order_terms_closed_forms():
    """Two quadratic components ``h_A = xᵀAx``, ``h_B = xᵀBx`` (Hessians ``2A``, ``2B``):
    bias ``[tr(AP), tr(BP)]``, covariance ``2 tr(A P B P)`` entries, batched over 3 P."""
    n, batch = 5, 3
    A, Bm = _sym(RNG, n), _sym(RNG, n)
    P = np.stack([_spd(RNG, n, s) for s in (0.5, 1.0, 3.0)])
    G = np.broadcast_to(np.stack([2.0 * A, 2.0 * Bm]), (batch, 2, n, n))
    bias, cov = second_order_terms(G, P)
    assert bias.shape == (batch, 2) and cov.shape == (batch, 2, 2)
    for b in range(batch):
        p = P[b]
        want_bias = [np.trace(A @ p), np.trace(Bm @ p)]
        want_cov = [
            [2 * np.trace(A @ p @ A @ p), 2 * np.trace(A @ p @ Bm @ p)],
            [2 * np.trace(Bm @ p @ A @ p), 2 * np.trace(Bm @ p @ Bm @ p)],
        ]
        np.testing.assert_allclose(bias[b], want_bias, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cov[b], want_cov, rtol=1e-12, atol=1e-12)


def test_second_order_terms_monte_carlo():
    """The same moments estimated from 200 000 Gaussian samples: every mean and covariance
    element within 5 standard errors (standard errors estimated from the samples)."""
    n, N = 4, 200_000
    rng = np.random.default_rng(7)
    A, Bm = _sym(rng, n), _sym(rng, n)
    P = _spd(rng, n)
    bias, cov = second_order_terms(np.stack([2.0 * A, 2.0 * Bm])[None], P[None])
    x = rng.multivariate_normal(np.zeros(n), P, size=N)
    h = np.stack([np.einsum("ni,ij,nj->n", x, A, x), np.einsum("ni,ij,nj->n", x, Bm, x)], axis=1)
    mean = h.mean(axis=0)
    se_mean = h.std(axis=0, ddof=1) / np.sqrt(N)
    assert np.all(np.abs(mean - bias[0]) < 5.0 * se_mean), (mean, bias[0], se_mean)
    d = h - mean
    for k in range(2):
        for m in range(2):
            prod = d[:, k] * d[:, m]
            se = prod.std(ddof=1) / np.sqrt(N)
            assert abs(prod.mean() - cov[0, k, m]) < 5.0 * se, (k, m, prod.mean(), cov[0, k, m], se)


# ------------------------------------------------------------------ GSOF = EKF when linear


class _LinearModel:
    """``z = C x`` with correlated R; Hessians zero."""

    def __init__(self, rng, m, n):
        self.C = rng.standard_normal((m, n))
        self.R = _spd(rng, m, 0.2)

    def predict_and_jacobian(self, x, t):
        return x @ self.C.T, np.broadcast_to(self.C, x.shape[:-1] + self.C.shape).copy()

    def predict_jacobian_hessian(self, x, t):
        zhat, H = self.predict_and_jacobian(x, t)
        n = x.shape[-1]
        return zhat, H, np.zeros(H.shape + (n,))

    def noise_covariance(self, x, t):
        return self.R


def _nonlinear_add(x, dx):
    """A non-trivial (manifold-like) correction, to check the GSOF applies it as the EKF does."""
    return x + dx + 0.1 * np.sin(x) * dx**2


@pytest.mark.parametrize("state_add", [None, _nonlinear_add], ids=["additive", "state_add"])
@pytest.mark.parametrize("use_mask", [False, True], ids=["all", "active-mask"])
def test_gsof_equals_ekf_for_linear_measurement(state_add, use_mask):
    rng = np.random.default_rng(3)
    B, n, m = 6, 4, 3
    model = _LinearModel(rng, m, n)
    x = rng.standard_normal((B, n))
    P = np.stack([_spd(rng, n) for _ in range(B)])
    z = rng.standard_normal((B, m))
    active = np.array([True, False, True, True, False, True]) if use_mask else None
    s = GaussianState(x, P)
    se, ie = ExtendedKalmanFilter(state_add=state_add).update(s.copy(), z, model, 0.0, active=active)
    sg, ig = GaussSecondOrderFilter(state_add=state_add).update(s.copy(), z, model, 0.0, active=active)
    np.testing.assert_allclose(sg.x, se.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sg.P, se.P, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ig.y, ie.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ig.S, ie.S, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ig.nis, ie.nis, rtol=0, atol=1e-12)
    if use_mask:
        assert np.array_equal(sg.x[~active], x[~active]) and np.array_equal(sg.P[~active], P[~active])
        assert np.all(np.isnan(ig.nis[~active])) and np.all(np.isfinite(ig.nis[active]))
        assert not np.allclose(sg.x[active], x[active])


# ------------------------------------------------------------------ quadratic measurement


class _Square:
    """``z = x² + v`` (scalar): ``H = 2x``, ``G = 2``."""

    def __init__(self, r):
        self.r = r

    def predict_and_jacobian(self, x, t):
        return x**2, (2.0 * x)[..., None]

    def predict_jacobian_hessian(self, x, t):
        return x**2, (2.0 * x)[..., None], np.full(x.shape[:-1] + (1, 1, 1), 2.0)

    def noise_covariance(self, x, t):
        return np.array([[self.r]])


def test_gsof_quadratic_measurement_moments_and_bias():
    """Prior ``x ~ N(m, p)``, ``z = x² + v``.  Exact predicted moments: ``E[z] = m² + p``,
    ``Var[z] = 4 m² p + 2 p² + r`` — the GSOF's ``ẑ`` and ``S`` are exactly these (and its
    Monte-Carlo innovations have zero mean and unit NIS), while the EKF's innovation is
    biased by ``p``.  The GSOF's posterior-mean bias is much smaller than the EKF's."""
    mu, p, r, N = 1.0, 0.09, 1e-3, 40_000
    rng = np.random.default_rng(5)
    x_true = mu + np.sqrt(p) * rng.standard_normal(N)
    z = (x_true**2 + np.sqrt(r) * rng.standard_normal(N))[:, None]
    prior = GaussianState(np.full((N, 1), mu), np.full((N, 1, 1), p))
    model = _Square(r)
    se, ie = ExtendedKalmanFilter().update(prior.copy(), z, model, 0.0)
    sg, ig = GaussSecondOrderFilter().update(prior.copy(), z, model, 0.0)
    # predicted moments: exact for a quadratic under a Gaussian prior
    np.testing.assert_allclose(z[:, 0] - ig.y[:, 0], mu**2 + p, rtol=1e-13)
    np.testing.assert_allclose(ig.S[:, 0, 0], 4 * mu**2 * p + 2 * p**2 + r, rtol=1e-13)
    sd_z = np.sqrt(4 * mu**2 * p + 2 * p**2 + r)
    se_mean = sd_z / np.sqrt(N)
    assert abs(ig.y.mean()) < 5 * se_mean
    assert abs(ie.y.mean() - p) < 5 * se_mean and ie.y.mean() > 10 * se_mean  # the EKF's bias
    # NIS: chi-square(1) has variance 2 → standard error sqrt(2/N)
    assert abs(ig.nis.mean() - 1.0) < 5 * np.sqrt(2.0 / N)
    # posterior-mean bias
    err_e, err_g = se.x[:, 0] - x_true, sg.x[:, 0] - x_true
    se_err = err_e.std(ddof=1) / np.sqrt(N)
    assert abs(err_e.mean()) > 10 * se_err, err_e.mean()
    assert abs(err_g.mean()) < 0.25 * abs(err_e.mean()), (err_g.mean(), err_e.mean())
