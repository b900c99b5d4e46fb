"""The Schmidt (consider) update and the spherical-simplex sigma-point set, against closed forms,
the EKF, the Kalman filter and a Monte-Carlo error covariance (chi-square tests)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from odad.filters import ExtendedKalmanFilter, GaussianState, MerweScaledSigmaPoints, UnscentedKalmanFilter
from odad.filters.ekf import SchmidtKalmanFilter
from odad.filters.sigma_points import (
    SphericalSimplexSigmaPoints,
    UnscentedParams,
    weighted_cov,
    weighted_mean,
)

# ---------------------------------------------------------------- spherical simplex


def test_simplex_unit_points_for_n3_w0_0():
    """Julier (2003), the published construction for n = 3, W0 = 0."""
    chi = SphericalSimplexSigmaPoints(3, 0.0).unit_points()
    expected = [(0, 0, 0), (-1.414214, -0.816497, -0.57735), (1.414214, -0.816497, -0.57735),
                (0, 1.632993, -0.57735), (0, 0, 1.732051)]
    np.testing.assert_allclose(chi, expected, atol=5e-7)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 12])
@pytest.mark.parametrize("w0", [0.0, 0.25, 0.6])
def test_simplex_weights_radius_and_moments(n, w0):
    sp = SphericalSimplexSigmaPoints(n, w0)
    assert sp.num_points == n + 2
    np.testing.assert_allclose(sp.Wm.sum(), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sp.Wm[1:], (1 - w0) / (n + 1), rtol=1e-15)
    chi = sp.unit_points()
    np.testing.assert_allclose(np.linalg.norm(chi[1:], axis=1), np.sqrt(n / (1 - w0)), rtol=1e-13)
    assert np.all(chi[0] == 0)
    # the points reproduce any mean and covariance exactly
    rng = np.random.default_rng(n + int(10 * w0))
    A = rng.standard_normal((4, n, n))
    P = A @ np.swapaxes(A, 1, 2) + np.eye(n)
    x = rng.standard_normal((4, n)) * 10
    X, ok = sp.points(x, P)
    assert X.shape == (4, n + 2, n) and ok.all()
    m = weighted_mean(sp.Wm, X)
    np.testing.assert_allclose(m, x, rtol=0, atol=1e-12 * np.abs(x).max())
    D = X - m[:, None, :]
    np.testing.assert_allclose(weighted_cov(sp.Wc, D, D), P, rtol=1e-12, atol=1e-12)


def test_simplex_is_not_the_symmetric_set_and_refuses_a_bad_weight():
    assert UnscentedParams(points="spherical-simplex", w0=0.1).sigma_points(5).num_points == 7
    assert UnscentedParams().sigma_points(5).num_points == 11
    with pytest.raises(ValueError, match="w0"):
        SphericalSimplexSigmaPoints(3, 1.0)
    with pytest.raises(ValueError, match="sigma-point set"):
        UnscentedParams(points="skew").sigma_points(3)


# ---------------------------------------------------------------- linear test problem


class ConstantVelocityWithBias:
    """x = [position, velocity, b]; z = position + b + v.  b constant (a consider parameter)."""

    def __init__(self, dt=1.0, q=1e-3, r=0.5**2):
        self.F = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        self.Q = np.zeros((3, 3))
        self.Q[:2, :2] = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        self.H = np.array([[1.0, 0.0, 1.0]])
        self.R = np.array([[r]])

    def propagate(self, x, t, dt):
        return x @ self.F.T

    def propagate_with_stm(self, x, t, dt):
        return self.propagate(x, t, dt), np.broadcast_to(self.F, x.shape[:-1] + (3, 3))

    def process_noise(self, x, t, dt):
        return self.Q

    def predict(self, x, t):
        return x @ self.H.T

    def predict_and_jacobian(self, x, t):
        return self.predict(x, t), np.broadcast_to(self.H, x.shape[:-1] + (1, 3))

    def noise_covariance(self, x, t):
        return self.R


P0 = np.diag([4.0, 0.25, 1.0])


def _simulate(flt, N, steps, seed=5):
    """N trials whose truth is drawn from the filter's own prior: returns errors and covariances."""
    rng = np.random.default_rng(seed)
    m = ConstantVelocityWithBias()
    x_true = rng.standard_normal((N, 3)) @ np.linalg.cholesky(P0).T
    s = GaussianState(np.zeros((N, 3)), np.broadcast_to(P0, (N, 3, 3)).copy())
    Lq = np.linalg.cholesky(m.Q[:2, :2])
    for _ in range(steps):
        x_true = m.propagate(x_true, 0, 1)
        x_true[:, :2] += rng.standard_normal((N, 2)) @ Lq.T
        z = m.predict(x_true, 0) + rng.standard_normal((N, 1)) * np.sqrt(m.R[0, 0])
        s = flt.predict(s, m, 0.0, 1.0)
        s, _ = flt.update(s, z, m, 0.0)
    return s.x - x_true, s.P, s


def test_schmidt_without_consider_states_is_the_ekf_bit_for_bit():
    e1, P1, s1 = _simulate(SchmidtKalmanFilter(()), 50, 40)
    e2, P2, s2 = _simulate(ExtendedKalmanFilter(), 50, 40)
    assert np.array_equal(s1.x, s2.x) and np.array_equal(s1.P, s2.P)


def test_schmidt_never_moves_the_consider_state_and_keeps_its_covariance():
    _, P, s = _simulate(SchmidtKalmanFilter([2]), 20, 30)
    assert np.all(s.x[:, 2] == 0.0)  # the prior mean of b, never updated
    np.testing.assert_allclose(P[:, 2, 2], P0[2, 2], rtol=1e-12)  # b is constant: P_bb unchanged


def test_schmidt_covariance_is_the_monte_carlo_error_covariance():
    """Truth drawn from the prior, b never estimated: the Schmidt P is the true error covariance
    of its (suboptimal) estimate.  Chi-square tests: the mean NEES over N trials ~ χ²(3N)/N, and
    each diagonal sample variance ~ P_ii χ²(N−1)/(N−1); two-sided at false-alarm 1e-3.  The
    optimal Kalman filter on the same data (b estimated) has the smaller covariance."""
    N, steps = 4000, 60
    e, P, _ = _simulate(SchmidtKalmanFilter([2]), N, steps)
    L = np.linalg.cholesky(P)
    w = np.linalg.solve(L, e[..., None])[..., 0]
    nees = np.mean(np.sum(w * w, axis=1))
    lo, hi = stats.chi2.ppf([5e-4, 1 - 5e-4], 3 * N) / N
    assert lo < nees < hi, (nees, lo, hi)
    var = e.var(axis=0, ddof=1)
    for i in range(3):
        lo, hi = stats.chi2.ppf([5e-4, 1 - 5e-4], N - 1) / (N - 1) * P[0, i, i]
        assert lo < var[i] < hi, (i, var[i], P[0, i, i])
    _, P_kf, _ = _simulate(ExtendedKalmanFilter(), N, steps)
    assert P_kf[0, 0, 0] < P[0, 0, 0]  # considering b costs position accuracy


@pytest.mark.parametrize("sp", [MerweScaledSigmaPoints(3, 1.0, 2.0, 0.0),
                                SphericalSimplexSigmaPoints(3, 0.2)], ids=["symmetric", "spherical-simplex"])
def test_both_sigma_point_sets_equal_the_kalman_filter_on_a_linear_model(sp):
    _, _, s_kf = _simulate(ExtendedKalmanFilter(), 8, 25)
    _, _, s_u = _simulate(UnscentedKalmanFilter(sp), 8, 25)
    np.testing.assert_allclose(s_u.x, s_kf.x, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(s_u.P, s_kf.P, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("sp", [MerweScaledSigmaPoints(3, 1.0, 2.0, 0.0),
                                SphericalSimplexSigmaPoints(3, 0.0)], ids=["symmetric", "spherical-simplex"])
def test_unscented_schmidt_equals_the_schmidt_kalman_filter_on_a_linear_model(sp):
    """The UKF with a consider state (b) is the Schmidt–Kalman filter on a linear model: b never
    moves, its covariance and cross-covariances are the Schmidt filter's."""
    _, _, s_kf = _simulate(SchmidtKalmanFilter([2]), 8, 25)
    _, _, s_u = _simulate(UnscentedKalmanFilter(sp, consider=(2,)), 8, 25)
    np.testing.assert_allclose(s_u.x[:, 2], 0.0, atol=1e-15)  # the predictions' weighted means round
    np.testing.assert_allclose(s_u.x, s_kf.x, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(s_u.P, s_kf.P, rtol=1e-9, atol=1e-12)


def test_simplex_unit_points_are_a_unit_covariance_set():
    """Σ Wᵢ χᵢ = 0 and Σ Wᵢ χᵢ χᵢᵀ = I on the unit points themselves (n = 3, W0 = 0 and 0.4)."""
    for w0 in (0.0, 0.4):
        sp = SphericalSimplexSigmaPoints(3, w0)
        chi = sp.unit_points()
        np.testing.assert_allclose(sp.Wm @ chi, 0.0, atol=1e-15)
        np.testing.assert_allclose(chi.T @ (sp.Wc[:, None] * chi), np.eye(3), atol=1e-14)


# ---------------------------------------------------------------- error budget


def _budget_run(flt, N, steps, sources, seed=9):
    """The linear problem with only the truth's error ``sources`` (a subset of apriori,
    consider, measurement, process) switched on: the errors, the filter's P and its budget."""
    from odad.filters.budget import CovarianceBudget

    rng = np.random.default_rng(seed)
    m = ConstantVelocityWithBias()
    L0 = np.sqrt(np.diag(P0))
    x_true = rng.standard_normal((N, 3)) * L0
    x_true[:, :2] *= "apriori" in sources
    x_true[:, 2] *= "consider" in sources
    s = GaussianState(np.zeros((N, 3)), np.broadcast_to(P0, (N, 3, 3)).copy())
    budget = CovarianceBudget(s.P, consider=flt.consider)
    Lq = np.linalg.cholesky(m.Q[:2, :2])
    for _ in range(steps):
        x_true = m.propagate(x_true, 0, 1)
        x_true[:, :2] += ("process" in sources) * rng.standard_normal((N, 2)) @ Lq.T
        v = rng.standard_normal((N, 1)) * np.sqrt(m.R[0, 0])
        z = m.predict(x_true, 0) + ("measurement" in sources) * v
        s = flt.predict(s, m, 0.0, 1.0)
        budget.propagate(np.broadcast_to(m.F, (N, 3, 3)), m.Q)
        PHt = s.P @ m.H.T
        K, _ = flt.gain(PHt, m.H @ PHt + m.R, np.zeros((N, 1)))
        s, _ = flt.update(s, z, m, 0.0)
        budget.update(K, np.broadcast_to(m.H, (N, 1, 3)), m.R)
    return s.x - x_true, s.P, budget


@pytest.mark.parametrize("consider", [(), (2,)], ids=["ekf", "schmidt"])
def test_the_error_budget_parts_sum_to_the_covariance(consider):
    _, P, budget = _budget_run(SchmidtKalmanFilter(consider), 20, 40, ())
    np.testing.assert_allclose(budget.total(), P, rtol=1e-12, atol=1e-15)
    for p in budget.parts:  # each part a covariance
        assert np.all(np.linalg.eigvalsh(p) > -1e-12)
    if not consider:
        np.testing.assert_array_equal(budget.part("consider"), 0.0)


@pytest.mark.parametrize("source", ["apriori", "consider", "measurement", "process"])
def test_each_part_is_the_monte_carlo_error_covariance_of_its_source_alone(source):
    """The Schmidt filter (bias considered) on truths with one error source each: the ensemble
    covariance of the errors matches that source's part (4000 trials: ~2 % sampling error)."""
    N = 4000
    e, _, budget = _budget_run(SchmidtKalmanFilter((2,)), N, 40, (source,))
    C = e.T @ e / N
    part = budget.part(source)[0]
    scale = np.sqrt(np.outer(np.diag(part), np.diag(part))) + 1e-300
    assert np.all(np.abs(C - part) <= 0.08 * scale + 1e-12), (source, C, part)
