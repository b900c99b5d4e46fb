"""Multiplicative-EKF pieces: error-state STM and measurement Jacobians against finite
differences on the manifold; Farrenkopf Q against a Monte-Carlo of the gyro model."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest
from conftest import fd_manifold

from odad.dynamics.geomag import field_model
from odad.dynamics.quaternion import attitude_error_vector, quat_from_rotvec, quat_normalize
from odad.dynamics.timeframes import EarthRotation
from odad.estimators.attitude_models import (
    AttitudeBiasState,
    BodyFieldAttitudeModel,
    BodyFieldJointModel,
    OrbitAttitudeState,
    attitude_reset,
    gyro_attitude_stm,
)
from odad.sensors.gyro import Gyro

rng = np.random.default_rng(0)


def random_quats(n):
    return quat_normalize(rng.standard_normal((n, 4)))


@pytest.mark.parametrize("rate", [0.0, 1e-3, 0.05, 0.5])
@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_gyro_stm_matches_perturbed_propagation(rate, dt):
    """Propagate truth and estimate with the same gyro reading; the error evolves by Φ."""
    B = 5
    q_hat = random_quats(B)
    omega_meas = rng.standard_normal((B, 3)) * rate
    beta_hat = rng.standard_normal((B, 3)) * 1e-4
    Phi = gyro_attitude_stm(omega_meas - beta_hat, dt)
    eps = 1e-7
    for i in range(6):
        d = np.zeros((B, 6))
        d[:, i] = eps
        q_true = attitude_reset(q_hat, d[:, :3])  # q = δq(δθ) ⊗ q̂
        beta_true = beta_hat + d[:, 3:]
        q_hat1 = attitude_reset(q_hat, (omega_meas - beta_hat) * dt)
        q_true1 = attitude_reset(q_true, (omega_meas - beta_true) * dt)
        dtheta1 = -attitude_error_vector(q_true1, q_hat1)  # q_true1 = δq(δθ1) ⊗ q_hat1
        np.testing.assert_allclose(dtheta1 / eps, Phi[:, :3, i], atol=2e-6 * max(1, dt))
        np.testing.assert_allclose(Phi[:, 3:, i], np.eye(6)[3:, i][None].repeat(B, 0))


def test_gyro_process_noise_matches_monte_carlo():
    """Q equals the covariance of the integrated Farrenkopf model over one step."""
    sv, su, dt, n, N = 1e-3, 1e-4, 2.0, 400, 20000
    h = dt / n
    r = np.random.default_rng(1)
    dbeta = np.cumsum(r.standard_normal((N, n)) * su * np.sqrt(h), axis=1)
    # attitude error: integral of (−white rate noise − bias drift)
    dth = -(np.sum(r.standard_normal((N, n)) * sv / np.sqrt(h), axis=1) * h + np.sum(dbeta, axis=1) * h)
    emp = np.cov(np.stack([dth, dbeta[:, -1]]))
    Q = Gyro(sv, su, 0.0, 1.0 / dt).discrete_process_noise(dt)[np.ix_([0, 3], [0, 3])]
    # sample variances: relative standard error √(2/N) ≈ 1 %; covariance: √(Q11 Q22 (1+ρ²)/N)
    np.testing.assert_allclose(np.diag(emp), np.diag(Q), rtol=4 * np.sqrt(2 / N))
    rho = Q[0, 1] / np.sqrt(Q[0, 0] * Q[1, 1])
    se = np.sqrt(Q[0, 0] * Q[1, 1] * (1 + rho**2) / N)
    assert abs(emp[0, 1] - Q[0, 1]) < 4 * se


def test_state_additions_roundtrip_and_normalise():
    q = random_quats(4)
    x = np.concatenate([rng.standard_normal((4, 6)), q, rng.standard_normal((4, 3))], axis=1)
    dx = rng.standard_normal((4, 12)) * 1e-3
    y = OrbitAttitudeState.add(x, dx)
    np.testing.assert_allclose(np.linalg.norm(y[:, 6:10], axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(-attitude_error_vector(y[:, 6:10], x[:, 6:10]), dx[:, 6:9], rtol=1e-12)
    np.testing.assert_allclose(y[:, :6] - x[:, :6], dx[:, :6])
    xa = np.concatenate([q, np.zeros((4, 3))], axis=1)
    ya = AttitudeBiasState.add(xa, dx[:, :6])
    np.testing.assert_allclose(ya[:, 4:], dx[:, 3:6])
    zero = OrbitAttitudeState.add(x, np.zeros((4, 12)))
    np.testing.assert_allclose(zero, x, atol=1e-15)


def test_joint_body_field_jacobian_matches_finite_differences():
    earth = EarthRotation(datetime(2025, 6, 1, tzinfo=UTC))
    model = BodyFieldJointModel(field_model("igrf", 10, 2025.4), earth, 1e-7)
    r = rng.standard_normal((6, 3))
    r = r / np.linalg.norm(r, axis=1, keepdims=True) * 7.0e6
    x = np.concatenate([r, rng.standard_normal((6, 3)) * 7e3, random_quats(6), np.zeros((6, 3))], axis=1)
    h, H = model.predict_and_jacobian(x, 321.0)
    np.testing.assert_allclose(h, model.predict(x, 321.0), rtol=1e-14)
    fd = fd_manifold(model, x, OrbitAttitudeState.add, 12, 321.0, [1.0] * 6 + [1e-6] * 3 + [1e-6] * 3)
    for cols, scale in ((slice(0, 3), np.abs(H[:, :, :3]).max()), (slice(6, 9), np.abs(H[:, :, 6:9]).max())):
        np.testing.assert_allclose(H[:, :, cols], fd[:, :, cols], atol=1e-6 * scale)
    assert np.all(H[:, :, 3:6] == 0) and np.all(H[:, :, 9:] == 0)
    np.testing.assert_allclose(fd[:, :, 3:6], 0, atol=1e-15)


def test_serial_attitude_model_jacobian_and_mapped_noise():
    model = BodyFieldAttitudeModel(100e-9)
    b_ref = rng.standard_normal((5, 3)) * 2e-5
    G = rng.standard_normal((5, 3, 3)) * 1e-11
    G = G + np.swapaxes(G, 1, 2)
    P_rr = np.broadcast_to(np.eye(3) * 1e6, (5, 3, 3))
    model.set_reference(b_ref, G, P_rr)
    x = np.concatenate([random_quats(5), np.zeros((5, 3))], axis=1)
    _, H = model.predict_and_jacobian(x, 0.0)
    fd = fd_manifold(model, x, AttitudeBiasState.add, 6, 0.0, [1e-6] * 6)
    np.testing.assert_allclose(H, fd, atol=1e-6 * np.abs(H).max())
    R = model.noise_covariance(x, 0.0)
    # R = σ²I + A G P Gᵀ Aᵀ : symmetric, ≥ σ²I, and with P_rr = 0 exactly σ²I
    assert np.allclose(R, np.swapaxes(R, 1, 2))
    assert np.all(np.linalg.eigvalsh(R - 1e-14 * np.eye(3)) > -1e-28)
    model.set_reference(b_ref, G, np.zeros((5, 3, 3)))
    np.testing.assert_allclose(model.noise_covariance(x, 0.0), np.broadcast_to(1e-14 * np.eye(3), (5, 3, 3)))
    # the quaternion argument order: δq(δθ) ⊗ q̂ with a pure rotvec
    assert np.allclose(quat_from_rotvec(np.zeros(3)), [0, 0, 0, 1])


def test_reference_vector_model_jacobian_matches_finite_differences():
    from odad.estimators.attitude_models import ReferenceVectorModel

    s_I = np.array([0.3, -0.5, 0.81])
    s_I /= np.linalg.norm(s_I)
    joint = ReferenceVectorModel(1e-2, slice(6, 10), 6, 12)
    joint.set_reference(s_I)
    x = np.concatenate([rng.standard_normal((5, 6)), random_quats(5), np.zeros((5, 3))], axis=1)
    h, H = joint.predict_and_jacobian(x, 0.0)
    np.testing.assert_allclose(np.linalg.norm(h, axis=1), 1.0, rtol=1e-14)
    fd = fd_manifold(joint, x, OrbitAttitudeState.add, 12, 0.0, [1.0] * 6 + [1e-6] * 6)
    np.testing.assert_allclose(H, fd, atol=1e-8)
    att = ReferenceVectorModel(1e-2, slice(0, 4), 0, 6)
    att.set_reference(s_I)
    xa = np.concatenate([x[:, 6:10], np.zeros((5, 3))], axis=1)
    _, Ha = att.predict_and_jacobian(xa, 0.0)
    fd_a = fd_manifold(att, xa, AttitudeBiasState.add, 6, 0.0, [1e-6] * 6)
    np.testing.assert_allclose(Ha, fd_a, atol=1e-8)


def test_sun_sensor_sharpens_the_parallel_filter():
    """Same trials, same gyro and magnetometer noise (common random numbers): adding the Sun
    sensor lowers the attitude error of every trial over the window."""
    from pathlib import Path

    from odad.campaign.registry import build_estimator
    from odad.scenario import load_scenario

    root = Path(__file__).resolve().parents[1] / "scenarios"
    short = ["duration={seconds: 600}", "campaign.steady_state={from_s: 300}"]
    with_sun = build_estimator(load_scenario(root / "mag-sun-parallel.yaml", short)).run(np.arange(6))
    no_sun = load_scenario(root / "mag-sun-parallel.yaml", [*short, "sensors.sun_sensor=null"])
    without = build_estimator(no_sun).run(np.arange(6))
    assert np.all(with_sun.runs["att_rms_deg"] < without.runs["att_rms_deg"])


def test_dynamic_attitude_stm_matches_perturbed_propagation():
    """[δθ, δω] through one Euler-equation step (gravity gradient at the same position)."""
    from odad.estimators.attitude_models import DynamicAttitudePropagation

    prop = DynamicAttitudePropagation((0.055, 0.060, 0.020), 1e-8, 0.1)
    B = 4
    q = random_quats(B)
    w = rng.standard_normal((B, 3)) * 0.02
    r = rng.standard_normal((B, 3))
    r = r / np.linalg.norm(r, axis=1, keepdims=True) * 7.0e6
    q1, w1, Phi, Q = prop.step(q, w, None, r, 0.0, 0.1)
    eps = 1e-7
    for i in range(6):
        d = np.zeros((B, 6))
        d[:, i] = eps
        qp, wp, _, _ = prop.step(attitude_reset(q, d[:, :3]), w + d[:, 3:], None, r, 0.0, 0.1)
        col = np.concatenate([-attitude_error_vector(qp, q1), wp - w1], axis=1) / eps
        np.testing.assert_allclose(col, Phi[:, :, i], atol=2e-5)
    assert np.allclose(Q, Q.T) and np.all(np.linalg.eigvalsh(Q) >= 0)


def test_mag_only_attitude_estimates_the_rate():
    """No gyro: the rate estimate converges from its initial error through the dynamics."""
    from pathlib import Path

    from odad.campaign.registry import build_estimator
    from odad.scenario import load_scenario

    root = Path(__file__).resolve().parents[1] / "scenarios"
    s = load_scenario(root / "mag-only-attitude.yaml",
                      ["duration={seconds: 1200}", "campaign.steady_state={from_s: 600}"])
    out = build_estimator(s).run(np.arange(6))
    rate = np.sqrt(sum(out.series[f"rate_{a}_err"] ** 2 for a in "xyz"))
    assert np.all(rate[:, -1] < 0.5 * rate[:, 0])
    assert "bias_rms_deg_h" not in out.runs and np.all(np.isfinite(out.runs["rate_rms_deg_s"]))
