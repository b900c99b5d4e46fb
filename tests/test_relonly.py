"""Both magnetometers failed (issue 11, M15): observability of both absolute orbits from the
relative position alone, the separation geometries, and the relative-only filter.

Oracles: the rank of the zero-separation system (exactly the 6 relative states: a property of
H Φ, not of the code), the library's gravity gradient (``ZonalGravity.gradient``, by finite
differences) for the closed-form gradient difference, the first-order (linear) and, for
along-track point-mass, second-order scaling of the smallest singular value with separation,
the finite-difference Jacobian of the nonlinear window outputs, and the Clohessy–Wiltshire
closed form of the separation geometries.
"""

from __future__ import annotations

import numpy as np
import pytest

from odad.dynamics.constants import MU_EARTH, R_EARTH
from odad.dynamics.elements import keplerian_to_cartesian, rtn_matrix
from odad.dynamics.gravity import ZonalGravity
from odad.dynamics.orbit import OrbitDynamics
from odad.dynamics.relative_geometry import hill_initial_state, mean_motion
from odad.estimators.formation_relonly import (
    deputy_state,
    point_mass_gradient_derivative,
    separation_problem,
)

X0 = np.asarray(keplerian_to_cartesian(R_EARTH + 500e3, 0.0, np.radians(97.4), np.radians(30.0), 0.0, 0.0))
N = mean_motion(X0)
PERIOD = 2 * np.pi / N
SIGMA = np.array([1e4] * 3 + [10.0] * 3 + [1e4] * 3 + [10.0] * 3)
GRID = 30.0  # coarse: the tests need ratios and ranks, not the figure's numbers


def _one_window(geometry, s, zonals, grid=GRID, noise=0.01):
    pr = separation_problem(X0, geometry, s, zonals, SIGMA, noise, grid, PERIOD + grid)
    res = pr.analyse(PERIOD, PERIOD)
    return pr, res.result


# ---------------------------------------------------------------- geometry


def test_separation_geometries_follow_clohessy_wiltshire():
    """Point-mass truth over one orbit: along-track stays put, the radial 2:1 ellipse does not
    drift and is along-track a quarter orbit later, the cross-track one closes to ~0 at T/4."""
    dyn = OrbitDynamics(ZonalGravity(0))
    s = 100.0
    steps = 400
    dt = PERIOD / steps
    for geo in ("along-track", "radial", "cross-track"):
        p, v = hill_initial_state(geo, s, N)
        x = np.stack([X0, deputy_state(X0, p, v)])
        X = dyn.propagate(x, dt, steps)
        hill = np.einsum("kij,kj->ki", rtn_matrix(X[:, 0]), X[:, 1, :3] - X[:, 0, :3])
        assert np.linalg.norm(hill[0] - p) < 1e-6
        # drift-free: back to the start after one orbit (to second order in s / r)
        assert np.linalg.norm(hill[-1] - hill[0]) < 0.05 * s, geo
        q = hill[steps // 4]
        if geo == "along-track":
            assert abs(np.linalg.norm(q) - s) < 0.01 * s
        elif geo == "radial":  # x = s cos nt, y = -2 s sin nt
            np.testing.assert_allclose(q, [0.0, -2 * s, 0.0], atol=0.02 * s)
        else:
            assert np.linalg.norm(q) < 0.02 * s


def test_unknown_geometry_and_negative_separation_are_refused():
    with pytest.raises(ValueError, match="geometry"):
        hill_initial_state("diagonal", 10.0, N)
    with pytest.raises(ValueError, match="separation"):
        hill_initial_state("radial", -1.0, N)


# ---------------------------------------------------------------- the differential effect


def test_point_mass_gradient_difference_matches_the_library_gradient():
    """∂G/∂r · ρ (closed form) against central differences of ZonalGravity(0).gradient."""
    g = ZonalGravity(0)
    r = X0[:3] + np.array([1e5, -2e5, 3e5])
    rho = np.array([30.0, -50.0, 70.0])
    eps = 1e-2
    fd = (g.gradient(r + eps * rho) - g.gradient(r - eps * rho)) / (2 * eps)
    cf = point_mass_gradient_derivative(r, rho, MU_EARTH)
    np.testing.assert_allclose(cf, fd, rtol=1e-6, atol=1e-9 * np.abs(cf).max())


def test_common_mode_reaches_the_relative_state_through_the_gradient_difference():
    """One step's Φ_D − Φ_C (the problem's model STMs) is h·ΔG in its velocity-position block,
    ΔG the closed-form first-order gradient difference, to O(ρ/r) and O(|v| h / r) (RK4 averages
    G over the step: 1e-5 at h = 0.01 s)."""
    h = 0.01
    pr = separation_problem(X0, "radial", 200.0, 0, SIGMA, 0.01, h, 2 * h)
    _, Phi = pr.step(pr.truth[:1], 0)
    dG = (Phi[0, 9:12, 6:9] - Phi[0, 3:6, 0:3]) / h
    rho = pr.truth[0, 6:9] - pr.truth[0, 0:3]
    cf = point_mass_gradient_derivative(pr.truth[0, :3], rho, MU_EARTH)
    np.testing.assert_allclose(dG, cf, atol=1e-4 * np.abs(cf).max())


# ---------------------------------------------------------------- observability


@pytest.mark.parametrize("zonals", [0, 2])
def test_zero_separation_is_rank_deficient_by_the_documented_tolerance(zonals):
    """Both satellites on one state: Φ_D = Φ_C, so H Φ annihilates every common mode -- the
    12-state system has rank 6 (the relative states) and κ = inf; its null space is the common
    modes (the chief's and the deputy's components equal)."""
    pr, r = _one_window("along-track", 0.0, zonals)
    assert r.rank[0] == 6 and bool(r.rank_deficient[0])
    assert np.isinf(r.condition_number[0])
    assert r.singular_values[0, 6] < r.tolerance[0] < r.singular_values[0, 5]
    V0 = r.right_singular_vectors[0][:, 6:]  # the null space, σ-scaled RTN coordinates
    np.testing.assert_allclose(V0[:6], V0[6:], atol=1e-6)


@pytest.mark.parametrize("geometry", ["along-track", "radial", "cross-track"])
def test_smallest_singular_value_grows_with_separation(geometry):
    """J2 model: observable (rank 12) and σ_min strictly increasing over 20 m … 20 km."""
    seps = [20.0, 200.0, 2000.0, 20000.0]
    smin = []
    for s in seps:
        _, r = _one_window(geometry, s, 2)
        assert r.rank[0] == 12
        smin.append(r.singular_values[0, -1])
    assert np.all(np.diff(smin) > 0), smin


def test_first_order_scaling_in_separation():
    """Radial (point mass): σ_min ∝ s at small s (the first-order gradient difference);
    along-track (point mass): ∝ s², its first-order term vanishes in the weakest direction;
    J2 restores the first order for along-track."""
    ratio = {}
    for geo, z in (("radial", 0), ("along-track", 0), ("along-track", 2)):
        a = _one_window(geo, 20.0, z)[1].singular_values[0, -1]
        b = _one_window(geo, 40.0, z)[1].singular_values[0, -1]
        ratio[(geo, z)] = b / a
    assert ratio[("radial", 0)] == pytest.approx(2.0, rel=0.02)
    assert ratio[("along-track", 0)] == pytest.approx(4.0, rel=0.05)
    assert ratio[("along-track", 2)] == pytest.approx(2.0, rel=0.1)


def test_local_observability_matches_the_nonlinear_finite_differences():
    """The window's O (model STMs, QR-accumulated) has the singular values of the central-
    difference Jacobian of the nonlinear outputs (odad.analysis.observability)."""
    pr = separation_problem(X0, "radial", 2000.0, 2, SIGMA, 0.01, 60.0, 1800.0)
    lin = pr.analyse(1800.0, 1800.0).result
    fd, _ = pr.nonlinear_check(0, 30)
    np.testing.assert_allclose(fd.singular_values[:6], lin.singular_values[0, :6], rtol=1e-5)
    assert fd.rank == 12 and lin.rank[0] == 12


# ---------------------------------------------------------------- scenario → world → filter


def _scenario(*overrides):
    from odad.report.figures.registry import SCENARIOS
    from odad.scenario import load_scenario

    return load_scenario(SCENARIOS / "formation-relative-only.yaml", ["campaign.runs=3", *overrides])


def test_separation_geometry_and_sensor_reach_the_built_world():
    """The scenario's separation and relative-position sensor arrive in the world (not just in
    the validated model): the radial geometry's drift-free velocity, the sensor's noise in the
    sample it returns."""
    from odad.campaign.registry import build_estimator
    from odad.rng import TrialStreams

    loop = build_estimator(_scenario("formation.separation=radial", "formation.range_m=500"))
    w = loop.world
    assert w.spec.hill_position_m == (500.0, 0.0, 0.0)
    assert w.spec.hill_velocity_m_s[1] == pytest.approx(-2 * mean_motion(w.spec.chief_x0) * 500.0)
    w.start(TrialStreams(5, np.arange(3)))
    data = w.step(1, 10.0)
    z = data["relative_position"].z
    tr = w.truth
    dev = (z - (tr.xd[:, :3] - tr.xc[:, :3])) / 0.01  # the noise in units of its σ
    assert np.all(np.abs(dev) < 6) and np.std(dev) > 0.2


def test_the_filter_reports_no_attitude_and_the_orbits_it_estimates(tmp_path):
    """A short campaign: orbit columns finite, attitude columns NaN with the note, the baseline
    known to the sensor's centimetre, and the observability command's problem builds."""
    from odad.campaign.engine import run_campaign
    from odad.campaign.observability import build_problem
    from odad.estimators.formation_relonly import ATTITUDE_NOTE

    s = _scenario("duration={seconds: 600}", "campaign.steady_state={from_s: 300}")
    res = run_campaign(s, tmp_path / "ro", jobs=1)
    runs = res.runs
    assert np.all(np.isfinite(runs["chief_pos_rms_km"])) and not runs["diverged"].any()
    assert runs["chief_att_rms_deg"].isna().all() and runs["deputy_att_rms_deg"].isna().all()
    assert set(runs["attitude_note"].astype(str)) == {ATTITUDE_NOTE}
    assert runs["rel_pos_rms_m"].max() < 0.05
    pr = build_problem(s, duration_s=300.0)
    assert pr.kind == "formation-relative-only" and pr.n == 12
    assert pr.t_s[1] == pytest.approx(10.0)
