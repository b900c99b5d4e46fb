"""The chief-first filter (odad.estimators.formation_chief_first, issue 11): the chief's error map
against two filters run from neighbouring estimates (finite differences), the chief the
standalone filter's bit for bit, the camera tying the deputy's baseline, the deputy's
magnetometer used until it fails and the switch time, and the two sigma-point sets."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from conftest import SCENARIOS

from odad.campaign.registry import build_estimator
from odad.estimators.attitude_models import OrbitAttitudeState
from odad.estimators.formation_abs import member_data
from odad.estimators.formation_chief_first import ErrorMap, absolute_states
from odad.rng import TrialStreams
from odad.scenario import load_scenario
from odad.simulation.base import Sample

SHORT = ["duration={seconds: 80}", "campaign.steady_state={from_s: 40}", "campaign.output_step_s=10"]
COUPLE = ["filter.couple_after_s=20", "filter.couple_attitude_sigma_deg=30"]


def _scenario(file="formation-chief-first.yaml", *extra):
    couple = COUPLE if file == "formation-chief-first.yaml" else []
    return load_scenario(SCENARIOS / file, [*SHORT, *couple, *extra])


def test_the_chief_error_map_against_two_filters_from_neighbouring_estimates():
    """A of one chief step (propagation and magnetometer update) maps a small difference of the
    prior estimates to the difference of the posteriors: two copies of the chief's filter on
    the same data, one started δ away (metres, 10 µrad, 0.01 °/h), against A δ.  The sample is
    the first filter's own prediction (its innovation zero), so the gain's dependence on the
    estimate (times the innovation: second order in the error analysis A stands for) drops out."""
    loop = build_estimator(_scenario("formation-chief-first.yaml", "faults=[]"))
    est, world = loop.estimator, loop.world
    streams = TrialStreams(13, np.arange(3))
    data = world.start(streams)
    est.start(world.truth, data, streams)
    for k in range(1, 30):  # into the filter's run, where its gain is not the prior's
        t = float(k)
        est.step(k, t, world.step(k, t))
    a = est.chief
    b = copy.deepcopy(a)
    rng = np.random.default_rng(4)
    d = rng.normal(size=(3, 12)) * np.r_[[5.0] * 3, [5e-3] * 3, [1e-5] * 3, [5e-8] * 3]
    x, P = b.st.joint()
    b.st.set_joint(slice(None), OrbitAttitudeState.add(x, d), P)
    k = 30
    chief_data = member_data(world.step(k, float(k)), "chief")
    assert chief_data["magnetometer"].any()
    prior = copy.deepcopy(a)
    prior.step(k, float(k), {n: v for n, v in chief_data.items() if n != "magnetometer"})
    z = prior.joint_meas.predict(prior.st.joint()[0], float(k))
    chief_data["magnetometer"] = Sample(z)
    a.joint.begin(3)
    a.step(k, float(k), chief_data)
    A = a.joint.finish(a.covariance())
    b.joint.begin(3)
    b.step(k, float(k), chief_data)
    got = OrbitAttitudeState.sub(b.st.joint()[0], a.st.joint()[0])
    want = np.einsum("bij,bj->bi", A, d)
    scale = np.abs(d).max(axis=0)  # per state
    np.testing.assert_allclose(got / scale, want / scale, atol=2e-3)
    assert not np.allclose(A, np.eye(12), atol=1e-3)  # the update is in it, not only Φ ≈ I


def test_error_map_without_updates_is_the_propagation():
    """No measurement in a step: A is the block-diagonal Φ of the orbit and the attitude."""
    loop = build_estimator(_scenario("formation-chief-first.yaml"))
    est, world = loop.estimator, loop.world
    streams = TrialStreams(13, np.arange(2))
    data = world.start(streams)
    est.start(world.truth, data, streams)
    chief = est.chief
    assert isinstance(chief.joint, ErrorMap)
    step = member_data(world.step(1, 1.0), "chief")
    step.pop("magnetometer")
    xo = chief.st.xo.copy()
    chief.joint.begin(2)
    chief.step(1, 1.0, step)
    A = chief.joint.finish(chief.covariance())
    _, Phi_o = chief.od.process.propagate_with_stm(xo, 0.0, 1.0)
    np.testing.assert_allclose(A[:, :6, :6], Phi_o, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(A[:, :6, 6:], 0.0)
    np.testing.assert_array_equal(A[:, 6:, :6], 0.0)


@pytest.fixture(scope="module")
def runs():
    """One run of 4 trials each (shared by the tests below): the standalone filters and the
    chief-first filter on both sigma-point sets, coupled at 20 s, the deputy magnetometer failed
    from t = 0."""
    trials = np.arange(4)
    out = {"standalone": build_estimator(_scenario("formation-standalone.yaml")).run(trials)}
    for p in ("symmetric", "spherical-simplex"):
        loop = build_estimator(_scenario("formation-chief-first.yaml", f"filter.sigma_points={p}"))
        assert loop.estimator.sp.num_points == {"symmetric": 49, "spherical-simplex": 26}[p]
        out[p] = loop.run(trials)
    return out


def test_the_chief_is_the_standalone_filter_bit_for_bit(runs):
    """Chief first: nothing of the deputy or the camera reaches the chief's estimate."""
    sa, cf = runs["standalone"], runs["symmetric"]
    for g in ("chief_pos", "chief_vel", "chief_att", "chief_bias"):
        for ax in sa.groups[0].axes if g.endswith("pos") or g.endswith("vel") else ("x", "y", "z"):
            for s in ("err", "sigma"):
                name = f"{g}_{ax}_{s}"
                np.testing.assert_array_equal(cf.series[name], sa.series[name], err_msg=name)


@pytest.mark.parametrize("points", ["symmetric", "spherical-simplex"])
def test_the_camera_ties_the_deputy_to_the_chief(runs, points):
    """Coupled from 20 s with the deputy's magnetometer failed from t = 0: the baseline is the
    camera's (cm), so the deputy's absolute position error is the chief's; the deputy's attitude
    error falls from its 10° prior (gyro only) to the chief's order; NEES finite."""
    sa, r = runs["standalone"], runs[points].runs
    assert not r["diverged"].any()
    np.testing.assert_allclose(r["rel_init_t_s"], 20.0)
    np.testing.assert_allclose(r["switch_t_s"], 1.0)  # failed from t = 0: the first sample
    assert np.all(r["rel_rho_rms_m"] < 0.5)
    assert np.all(r["rel_rho_rms_m"] < 0.01 * sa.runs["rel_rho_rms_m"])
    np.testing.assert_allclose(r["deputy_pos_rms_km"], r["chief_pos_rms_km"], rtol=1e-3)
    assert np.all(r["deputy_att_rms_deg"] < 2.0 * r["chief_att_rms_deg"] + 1.0)
    for m in ("chief", "deputy"):
        assert np.all(np.isfinite(r[f"{m}_nees_mean"]))


def test_the_two_sigma_point_sets_agree(runs):
    """Same data, both sets (the symmetric set with 49 points, the simplex 26): the same order of
    accuracy even here, coupled at 20 s with attitude errors of degrees where the lines of sight
    are far from linear over the points (within 30 %; on the figure's campaigns, coupled at
    1000 s, they agree to a fraction of a per cent)."""
    for col in ("deputy_att_rms_deg", "rel_rho_rms_m", "rel_att_rms_deg"):
        a, b = runs["symmetric"].runs[col], runs["spherical-simplex"].runs[col]
        np.testing.assert_allclose(b, a, rtol=0.3, err_msg=col)
        assert not np.array_equal(a, b)  # two different filters


def test_the_deputy_magnetometer_is_used_until_it_fails():
    """A failure at 50 s: the deputy filter's magnetometer updates run from the coupling (20 s)
    until 49 s and never after; the switch time is 50 s; without the fault it is NaN."""
    fault = "faults=[{kind: failure, sensor: deputy.magnetometer, start_s: 50}]"
    loop = build_estimator(_scenario("formation-chief-first.yaml", fault))
    est, world = loop.estimator, loop.world
    streams = TrialStreams(13, np.arange(2))
    data = world.start(streams)
    est.start(world.truth, data, streams)
    used = []
    for k in range(1, 61):
        est.step(k, float(k), world.step(k, float(k)))
        if "deputy.mag_vector_ukf" in est.innovations:
            used.append(k)
        assert ("los" in est.innovations) == (k > 20)
    assert used == list(range(21, 50))
    np.testing.assert_array_equal(est.switch_t, 50.0)
    out = build_estimator(_scenario("formation-chief-first.yaml", "faults=[]")).run(np.arange(2))
    assert np.all(np.isnan(out.runs["switch_t_s"]))


def test_absolute_states_compose_the_deputy_from_the_chief():
    rng = np.random.default_rng(2)
    xc = np.zeros((2, 13))
    xc[:, :6] = rng.normal(size=(2, 6)) * 1e6
    xc[:, 6:10] = [0.0, 0.0, 0.0, 1.0]
    x = np.zeros((2, 25))
    x[:, 12:18] = rng.normal(size=(2, 6))
    x[:, 18:22] = [0.0, 0.6, 0.0, 0.8]
    x[:, 22:] = 1e-5
    out = absolute_states(x, xc)
    np.testing.assert_allclose(out[:, :13], xc, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[:, 13:19], xc[:, :6] + x[:, 12:18], rtol=1e-15)
    np.testing.assert_array_equal(out[:, 19:], x[:, 18:])
