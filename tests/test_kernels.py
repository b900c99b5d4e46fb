"""The compiled kernels against the numpy reference path (odad.estimators.compiled).

Every configuration with a kernel runs the same trials both ways; the per-trial results and the
per-output-time series agree to a relative 1e-9 (measured 1e-13 … 1e-11: the same operations
in another order), integer and string columns exactly.  The compiled path is deterministic (the
same bits twice) and independent of its segment length.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_runs_close as _close

from odad.campaign.registry import build_estimator
from odad.estimators import compiled
from odad.estimators.base import TIMING_COLUMNS
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
SMALL = ["initial_error.position_km=20", "initial_error.velocity_m_s=20", "initial_error.attitude_deg=10"]


def span(seconds, from_s):
    return [f"duration={{seconds: {seconds}}}", f"campaign.steady_state={{from_s: {from_s}}}"]


CASES = {
    "ekf": ("mag-od-ekf.yaml", span(900, 300)),
    "ukf": ("mag-od-ukf.yaml", span(900, 300)),
    "ukf-large-errors": ("mag-od-ukf.yaml", [*span(600, 300), "initial_error.position_km=300",
                                             "initial_error.velocity_m_s=300"]),
    "parallel": ("mag-gyro-parallel.yaml", [*span(300, 100), *SMALL]),
    "serial+batch": ("mag-gyro-serial.yaml", [*span(400, 200), *SMALL,
                                              "filter.batch_init={window_orbits: 0.03}"]),
    "hybrid+batch": ("mag-gyro-hybrid.yaml", [*span(600, 300), "filter.batch_init={window_orbits: 0.03}",
                                              "filter.switch.position_sigma_km=50"]),
    "parallel+batch": ("mag-gyro-parallel.yaml", [*span(600, 300),
                                                  "filter.batch_init={window_orbits: 0.03}"]),
    "sun": ("mag-sun-parallel.yaml", span(300, 100)),
    "faults+reject": ("mag-robust-faults.yaml", [
        *span(600, 100),
        "faults=[{kind: outliers, sensor: magnetometer, start_s: 100, end_s: 300, probability: 0.2, "
        "magnitude_sigma: 30}, {kind: bias_jump, sensor: magnetometer, start_s: 350, end_s: 450, "
        "bias_nT: [1100, -1100, 1100]}, {kind: dropout, sensor: magnetometer, start_s: 500, end_s: 550}]"]),
    "mag-attitude": ("mag-only-attitude.yaml", span(300, 100)),
    "multirate": ("mag-gyro-multirate.yaml", [*span(300, 100), *SMALL]),
    "multirate+sun": ("mag-sun-parallel.yaml", [*span(300, 100), "filter.kind=multirate",
                                                "filter.long_period_s=30"]),
}
B = 3


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_equals_the_numpy_path(case):
    file, overrides = CASES[case]
    est = build_estimator(load_scenario(ROOT / file, overrides))
    ref = est.run_reference(np.arange(B))
    out = est.run(np.arange(B))
    assert est._compiled, f"{case}: expected a compiled kernel"
    _close(ref, out)
    again = est.run(np.arange(B))
    for k, v in out.runs.items():
        if k not in TIMING_COLUMNS:
            a = np.asarray(v)
            assert np.array_equal(a, np.asarray(again.runs[k]), equal_nan=a.dtype.kind == "f"), k
    if case == "faults+reject":
        assert np.all(out.runs["fault_detections"] > 0)


def test_the_segment_length_does_not_matter(monkeypatch):
    file, overrides = CASES["sun"]
    est = build_estimator(load_scenario(ROOT / file, overrides))
    long = est.run(np.arange(B))
    monkeypatch.setattr(compiled, "SEGMENT", 7)
    short = build_estimator(load_scenario(ROOT / file, overrides)).run(np.arange(B))
    for k, v in long.series.items():
        assert np.array_equal(v, short.series[k], equal_nan=True), k


def test_unsupported_configurations_run_on_the_numpy_path(monkeypatch):
    est = build_estimator(load_scenario(ROOT / "mag-star-parallel.yaml", span(30, 10)))
    est.run(np.arange(1))
    assert est._compiled is False  # the star tracker has no kernel
    monkeypatch.setenv("ODAD_KERNELS", "numpy")
    est = build_estimator(load_scenario(ROOT / "mag-od-ekf.yaml", span(30, 10)))
    est.run(np.arange(1))
    assert est._compiled is False


@pytest.mark.parametrize("m", [2, 3, 5])
def test_solve_small_equals_lapack_solve(m):
    """The kernels' small solve (partial pivoting) against numpy's LAPACK solve, on matrices
    that need pivoting, several right-hand sides; a singular matrix is reported, not divided by."""
    from odad.kernels.core import solve_small

    rng = np.random.default_rng(m)
    for _ in range(20):
        A = rng.standard_normal((m, m))
        A[0, 0] = 1e-12  # forces a row swap
        rhs = rng.standard_normal((m, 4))
        X = rhs.copy()
        assert solve_small(A.copy(), X)
        np.testing.assert_allclose(X, np.linalg.solve(A, rhs), rtol=1e-9, atol=1e-12)
    singular = np.ones((m, m))
    assert not solve_small(singular.copy(), np.ones((m, 1))) or m == 1


def _update_case(seed: int, m: int, n: int = 12):
    """A random (P, H, diagonal R, y) and the numpy EKF's Joseph update of it (the oracle)."""
    from odad.filters import ExtendedKalmanFilter, GaussianState

    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    P = A @ A.T + np.eye(n)
    H = rng.standard_normal((m, n))
    R = np.diag(rng.uniform(0.5, 2.0, m))
    y = rng.standard_normal(m)
    ref, inn = ExtendedKalmanFilter().linear_update(GaussianState(np.zeros((1, n)), P[None]), y[None],
                                                    H[None], R[None])
    return P, H, R, y, ref, inn


def test_joseph_update_equals_the_ekf_update():
    """The compiled Joseph update against :meth:`ExtendedKalmanFilter.linear_update` (numpy)."""
    from odad.kernels.core import joseph_update

    P, H, R, y, ref, inn = _update_case(3, 3)
    P1, dx = P.copy(), np.empty(len(P))
    nis, S = joseph_update(dx, P1, y, H, R, dx)
    np.testing.assert_allclose(P1, ref.P[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(dx, ref.x[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(nis, inn.nis[0], rtol=1e-10)


@pytest.mark.parametrize("m", [1, 3])
def test_sequential_update_equals_the_ekf_update(m):
    """The kernels' scalar-sequential update (diagonal R) against the numpy EKF's batch Joseph
    update: the same state correction, covariance, NIS and S."""
    from odad.kernels.core import sequential_update

    P, H, R, y, ref, inn = _update_case(5 + m, m)
    P1, dx = P.copy(), np.empty(len(P))
    nis, S = sequential_update(P1, y, H, R, dx)
    np.testing.assert_allclose(P1, ref.P[0], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(dx, ref.x[0], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(nis, inn.nis[0], rtol=1e-10)
    np.testing.assert_allclose(S, inn.S[0], rtol=1e-12)


def test_schmidt_update_equals_the_numpy_schmidt_filter():
    """The multi-rate short step's block update (:func:`odad.kernels.attitude._schmidt_update`)
    against :class:`~odad.filters.SchmidtKalmanFilter` with consider states 0…5 (numpy, the full
    12 × 12 Joseph form) on a random P, H, R, y: the same attitude and bias correction, P_ss, P_cs
    and NIS; P_cc and the orbit left alone (the orbit rows of the gain are zero)."""
    from odad.estimators.attitude_models import OrbitAttitudeState
    from odad.filters import GaussianState, SchmidtKalmanFilter
    from odad.kernels.attitude import _schmidt_update

    P, H, R, y, _, _ = _update_case(11, 3)
    x = np.concatenate([np.zeros(6), [0.0, 0.0, 0.0, 1.0], np.zeros(3)])
    ref, inn = SchmidtKalmanFilter(np.arange(6), state_add=OrbitAttitudeState.add).linear_update(
        GaussianState(x[None], P[None]), y[None], H[None], R[None])
    Po, Pa, Poa = P[:6, :6].copy(), P[6:, 6:].copy(), P[:6, 6:].copy()
    q, beta = x[6:10].copy(), x[10:].copy()
    nis, S, rejected = _schmidt_update(q, beta, Po, Pa, Poa, y, H, R, False, np.inf)
    assert not rejected
    np.testing.assert_array_equal(Po, P[:6, :6])
    np.testing.assert_array_equal(ref.x[0, :6], 0.0)
    np.testing.assert_allclose(Pa, ref.P[0, 6:, 6:], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Poa, ref.P[0, :6, 6:], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(q, ref.x[0, 6:10], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(beta, ref.x[0, 10:], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(nis, inn.nis[0], rtol=1e-10)
    q2, b2 = x[6:10].copy(), x[10:].copy()
    _, _, rejected = _schmidt_update(q2, b2, Po.copy(), Pa.copy(), Poa.copy(), y, H, R, True, 0.5 * nis)
    assert rejected and np.array_equal(q2, x[6:10])  # χ² rejection keeps the prior


@pytest.mark.parametrize("case", ["parallel", "multirate", "ekf", "ukf"])
def test_the_estimator_cpu_column(case):
    """``cpu_estimator_s``: measured on the numpy path and inside the kernels, a positive part of
    ``cpu_share_s`` (the world's truth and samples are the rest)."""
    file, overrides = CASES[case]
    est = build_estimator(load_scenario(ROOT / file, overrides))
    for out in (est.run_reference(np.arange(B)), est.run(np.arange(B))):
        share, own = np.asarray(out.runs["cpu_share_s"]), np.asarray(out.runs["cpu_estimator_s"])
        assert np.all(own > 0) and np.all(own < share), (share, own)
    assert est._compiled


@pytest.mark.parametrize("case", ["parallel", "hybrid+batch", "multirate+sun"])
def test_the_fields_side_by_side_are_the_per_trial_fields_bit_for_bit(case):
    """From 16 trials a chunk evaluates the truth field and the filter's field and gradient of all
    its trials side by side (vectorised over trials, blocks of 64): the same operations per
    trial as one at a time, so the trials of a 70-trial chunk equal, bit for bit, the same trials
    run in chunks of 3 and 6 (which evaluate them one at a time; those are compared with the
    numpy path above)."""
    from odad.kernels import core

    assert core.FIELD_BLOCK_MIN <= 16 and core.FIELD_BLOCK < 70
    file, overrides = CASES[case]
    est = build_estimator(load_scenario(ROOT / file, overrides))
    big = est.run(np.arange(70))
    for trials in (np.arange(3), np.arange(64, 70)):
        small = est.run(trials)
        for k, v in small.runs.items():
            if k in TIMING_COLUMNS:
                continue
            a = np.asarray(v)
            assert np.array_equal(a, np.asarray(big.runs[k])[trials], equal_nan=a.dtype.kind == "f"), k
        for k, v in small.series.items():
            assert np.array_equal(v, np.asarray(big.series[k])[trials], equal_nan=True), k


def test_field_batch_equals_field_bit_for_bit():
    """The side-by-side field and field-and-gradient sums equal the per-position ones exactly
    (random positions from 6500 to 42,000 km, the bundled IGRF tables)."""
    from odad.campaign.registry import build_estimator as build
    from odad.kernels import core

    loop = build(load_scenario(ROOT / "mag-gyro-parallel.yaml", span(30, 10)))
    rng = np.random.default_rng(3)
    n = 37
    R = rng.standard_normal((3, n))
    R *= rng.uniform(6.5e6, 4.2e7, n) / np.linalg.norm(R, axis=0)
    for model in (loop.world.orbit_world.field, loop.estimator.od.field):
        f = core.field_tables(model)
        T = np.empty((f[8].shape[0], 2, 16))
        out_b, out_g = np.empty((3, n)), np.empty((8, n))
        for b0 in range(0, n, 16):
            nb = min(16, n - b0)
            core.field_batch(R, b0, nb, f, T, out_b)
            core.field_and_gradient_batch(R, b0, nb, f, T, out_g)
        for b in range(n):
            Bv, G = np.empty(3), np.empty((3, 3))
            core.field(np.ascontiguousarray(R[:, b]), f, Bv)
            assert np.array_equal(Bv, out_b[:, b])
            core.field_and_gradient(np.ascontiguousarray(R[:, b]), f, Bv, G)
            assert np.array_equal(Bv, out_g[:3, b])
            assert np.array_equal([G[0, 0], G[0, 1], G[0, 2], G[1, 1], G[1, 2]], out_g[3:, b])
