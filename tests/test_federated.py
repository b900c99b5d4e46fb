"""Carlson's federated filter (odad.filters.federated) against the centralised Kalman filter on a
linear-Gaussian problem: with fusion-reset at every step the fused estimate equals the
centralised filter's to rounding, for equal and for unequal information-sharing factors; without
reset it does not (and is no better); the factors are validated."""

from __future__ import annotations

import numpy as np
import pytest

from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.federated import FederatedFusion
from odad.filters.linear import LinearModel as _Linear


def _problem(seed=4, B=5, steps=40):
    """A 2-D constant-velocity target [px, py, vx, vy], two sensors: one sees px and py, the
    other px + vx and py (a different, correlated view); truth and measurements per trial."""
    rng = np.random.default_rng(seed)
    dt = 1.0
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    q = 0.05
    Q = q * np.array([[dt**3 / 3, 0, dt**2 / 2, 0], [0, dt**3 / 3, 0, dt**2 / 2],
                      [dt**2 / 2, 0, dt, 0], [0, dt**2 / 2, 0, dt]])
    H1 = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    H2 = np.array([[1.0, 0, 1.0, 0], [0, 1.0, 0, 0]])
    R1, R2 = np.diag([0.5, 2.0]), np.diag([1.5, 0.3])
    P0 = np.diag([10.0, 10.0, 2.0, 2.0])
    x = rng.multivariate_normal(np.zeros(4), P0, size=B)
    L = np.linalg.cholesky(Q)
    zs = []
    for _ in range(steps):
        x = x @ F.T + rng.normal(size=(B, 4)) @ L.T
        zs.append((x @ H1.T + rng.normal(size=(B, 2)) @ np.sqrt(R1),
                   x @ H2.T + rng.normal(size=(B, 2)) @ np.sqrt(R2)))
    return F, Q, (H1, R1), (H2, R2), P0, zs


def _centralised(F, Q, sensors, P0, zs):
    kf = ExtendedKalmanFilter()
    proc = _Linear(F, Q)
    B = zs[0][0].shape[0]
    s = GaussianState(np.zeros((B, 4)), np.broadcast_to(P0, (B, 4, 4)).copy())
    out = []
    for z in zs:
        s = kf.predict(s, proc, 0.0, 1.0)
        for (H, R), zi in zip(sensors, z, strict=True):
            s, _ = kf.update(s, zi, _Linear(H=H, R=R), 0.0)
        out.append(s)
    return out


def _federated(F, Q, sensors, P0, zs, beta, reset):
    fusion = FederatedFusion(beta, reset)
    kf = ExtendedKalmanFilter()
    B = zs[0][0].shape[0]
    prior = GaussianState(np.zeros((B, 4)), np.broadcast_to(P0, (B, 4, 4)).copy())
    locs = [fusion.share(prior, i) for i in range(len(sensors))]
    out = []
    for z in zs:
        new = []
        for i, ((H, R), zi, s) in enumerate(zip(sensors, z, locs, strict=True)):
            s = kf.predict(s, _Linear(F, fusion.process_noise(Q, i)), 0.0, 1.0)
            s, _ = kf.update(s, zi, _Linear(H=H, R=R), 0.0)
            new.append(s)
        fused = fusion.fuse(new)
        locs = fusion.after_fusion(fused, new)
        out.append(fused)
    return out


@pytest.mark.parametrize("beta", [(0.5, 0.5), (0.2, 0.8)], ids=["equal", "unequal"])
def test_fusion_reset_every_step_equals_the_centralised_kalman_filter(beta):
    F, Q, s1, s2, P0, zs = _problem()
    ref = _centralised(F, Q, (s1, s2), P0, zs)
    fed = _federated(F, Q, (s1, s2), P0, zs, beta, "fusion-reset")
    for a, b in zip(ref, fed, strict=True):
        np.testing.assert_allclose(b.x, a.x, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(b.P, a.P, rtol=1e-9, atol=1e-12)


def test_without_reset_the_fused_estimate_differs_and_is_not_better():
    F, Q, s1, s2, P0, zs = _problem(steps=60)
    ref = _centralised(F, Q, (s1, s2), P0, zs)
    fed = _federated(F, Q, (s1, s2), P0, zs, (0.5, 0.5), "none")
    assert np.abs(fed[-1].x - ref[-1].x).max() > 1e-3
    # the fused covariance of uncorrected locals is not smaller than the optimum's
    assert np.all(np.linalg.eigvalsh(fed[-1].P - ref[-1].P) > -1e-9)


def test_a_local_left_out_of_the_fusion():
    F, Q, s1, s2, P0, zs = _problem(B=2, steps=1)
    fusion = FederatedFusion((0.5, 0.5))
    a = GaussianState(np.array([[1.0, 0, 0, 0]] * 2), np.broadcast_to(np.eye(4), (2, 4, 4)).copy())
    b = GaussianState(np.array([[3.0, 0, 0, 0]] * 2), np.broadcast_to(np.eye(4), (2, 4, 4)).copy())
    f = fusion.fuse([a, b], active=np.array([[True, True], [True, False]]))
    np.testing.assert_allclose(f.x[0, 0], 2.0)
    np.testing.assert_allclose(f.x[1], a.x[1])
    np.testing.assert_allclose(f.P[1], a.P[1])


@pytest.mark.parametrize("beta, reset", [((0.5, 0.6), "fusion-reset"), ((1.2, -0.2), "none"),
                                         ((0.5, 0.5), "sometimes")])
def test_bad_factors_and_modes_are_refused(beta, reset):
    with pytest.raises(ValueError):
        FederatedFusion(beta, reset)
