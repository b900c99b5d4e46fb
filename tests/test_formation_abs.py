"""Formation absolute orbit and attitude (odad.estimators.formation_abs): the line-of-sight model
of both absolute states against finite differences, the error-coordinate map, the formation
world's satellite sensors (faults reach the satellite they name, the camera frames are the
relative-navigation ones), and the centralised filter equal to the two standalone filters while
the camera has not coupled them."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

from odad.campaign.registry import build_estimator
from odad.dynamics.quaternion import quat_from_rotvec, quat_multiply, quat_normalize
from odad.estimators.formation_abs import (
    AbsoluteLineOfSight,
    formation_state_add,
    formation_state_sub,
    from_u,
    relative_pose,
    to_u,
)
from odad.rng import TrialStreams
from odad.scenario import load_scenario

#: finite-difference steps per error state: metres on a 6.9e6 m orbit need more than radians
EPS = np.tile(np.r_[[1e-2] * 3, [1e-3] * 3, [1e-6] * 3, [1e-6] * 3], 2)
SHORT = ["duration={seconds: 60}", "campaign.steady_state={from_s: 30}", "campaign.output_step_s=10"]


def _scenario(kind="formation-centralised", *extra):
    return load_scenario(SCENARIOS / "formation-centralised.yaml", [f"filter.kind={kind}", *SHORT, *extra])


def _states(B=5, seed=3):
    """Random absolute states of a 20 m formation: (B, 26) [r, v, q, β] × 2 (SI)."""
    rng = np.random.default_rng(seed)
    x = np.zeros((B, 26))
    r = rng.normal(size=(B, 3))
    r = 6.9e6 * r / np.linalg.norm(r, axis=1, keepdims=True)
    x[:, 0:3], x[:, 3:6] = r, rng.normal(size=(B, 3)) * 5e3
    x[:, 6:10] = quat_normalize(rng.normal(size=(B, 4)))
    x[:, 10:13] = rng.normal(size=(B, 3)) * 1e-5
    x[:, 13:16] = r + rng.normal(size=(B, 3)) * 12.0
    x[:, 16:19] = x[:, 3:6] + rng.normal(size=(B, 3)) * 0.02
    # the deputy roughly faces the chief: its attitude a small rotation off the chief's
    x[:, 19:23] = quat_normalize(quat_multiply(quat_from_rotvec(rng.normal(size=(B, 3)) * 0.3), x[:, 6:10]))
    x[:, 23:26] = rng.normal(size=(B, 3)) * 1e-5
    return x


def test_relative_pose_jacobian_against_finite_differences():
    """∂[ρ, δθ_DC]/∂δx of both satellites' errors (pose_jacobian) against central differences of
    relative_pose through formation_state_add."""
    from odad.dynamics.quaternion import attitude_error_vector

    x = _states()
    J = AbsoluteLineOfSight.pose_jacobian(x)
    rho0, q0 = relative_pose(x)
    for j in range(24):
        eps = EPS[j]
        d = np.zeros((len(x), 24))
        d[:, j] = eps
        (rp, qp), (rm, qm) = (relative_pose(formation_state_add(x, s * d)) for s in (1, -1))
        num = np.concatenate([(rp - rm) / (2 * eps),
                              (attitude_error_vector(q0, qp) - attitude_error_vector(q0, qm)) / (2 * eps)],
                             axis=1)
        np.testing.assert_allclose(J[:, :, j], num, atol=1e-6 * max(1.0, np.abs(J).max()),
                                   err_msg=f"column {j}")


def test_line_of_sight_jacobian_against_finite_differences():
    """The frame's Jacobian (tangent-plane LOS of every beacon, both orbits and attitudes) against
    central differences of its prediction, at states where every beacon is seen."""
    loop = build_estimator(_scenario())
    est, world = loop.estimator, loop.world
    streams = TrialStreams(5, np.arange(4))
    data = world.start(streams)
    tr = world.truth
    x = np.concatenate([tr.xc, tr.qC, np.zeros((4, 3)), tr.xd, tr.qD, np.zeros((4, 3))], axis=1)
    cam = data["camera"]
    assert cam.available is None or cam.available.all()
    meas = AbsoluteLineOfSight(est.camera, est.beacons, cam.z, cam.available)
    meas.linearise_at(x)
    _, H = meas.predict_and_jacobian(x, 0.0)
    assert H.shape == (4, 2 * len(est.beacons), 24)
    for j in range(24):
        eps = EPS[j]
        d = np.zeros((4, 24))
        d[:, j] = eps
        zp, zm = (meas.predict(formation_state_add(x, s * d), 0.0) for s in (1, -1))
        num = (zp - zm) / (2 * eps)
        np.testing.assert_allclose(H[:, :, j], num, atol=2e-6 * np.abs(H).max(), err_msg=f"column {j}")
    # position enters only as r_C − r_D: a common shift of both orbits changes nothing
    np.testing.assert_allclose(H[:, :, 0:3] + H[:, :, 12:15], 0.0, atol=1e-12)


def test_error_coordinates_and_state_sub():
    rng = np.random.default_rng(1)
    e = rng.normal(size=(3, 24))
    np.testing.assert_allclose(from_u(to_u(e)), e, rtol=0, atol=1e-15)
    u = to_u(e)
    np.testing.assert_allclose(u[:, 12:15], e[:, 12:15] - e[:, 0:3])
    x = _states(3)
    d = rng.normal(size=(3, 24)) * 1e-2
    back = formation_state_sub(formation_state_add(x, d), x)
    np.testing.assert_allclose(back, d, rtol=0, atol=1e-8)  # metres on 6.9e6 m: 1e-9 rounding


def test_world_faults_reach_the_satellite_they_name_and_the_camera_frames_are_unchanged():
    """A deputy magnetometer bias jump shifts the deputy's samples by exactly the bias from its
    start, and nothing else; the camera frames are the relative-navigation world's, bit for bit."""
    fault = "faults=[{kind: bias_jump, sensor: deputy.magnetometer, start_s: 20, bias_nT: [3000, 0, -1000]}]"
    worlds = [build_estimator(_scenario("formation-standalone", *extra)).world for extra in ((), (fault,))]
    held = [f"formation.{m}.attitude={{dispersion_deg: 2.0, control: facing}}" for m in ("chief", "deputy")]
    relnav = build_estimator(load_scenario(SCENARIOS / "relnav-ukf.yaml", [*SHORT, *held])).world
    trials = np.array([2, 7])
    out = []
    for w in (*worlds, relnav):
        streams = TrialStreams(13, trials)
        w.start(streams)
        out.append([w.step(k, k * 1.0) for k in range(1, 41)])
    for k, (a, b) in enumerate(zip(*out[:2], strict=True), start=1):
        np.testing.assert_array_equal(a["chief.magnetometer"].z, b["chief.magnetometer"].z)
        np.testing.assert_array_equal(a["chief.gyro"].z, b["chief.gyro"].z)
        shift = b["deputy.magnetometer"].z - a["deputy.magnetometer"].z
        want = np.array([3000e-9, 0.0, -1000e-9]) if k >= 20 else np.zeros(3)
        np.testing.assert_allclose(shift, np.broadcast_to(want, shift.shape), atol=1e-15)
        assert not np.array_equal(a["chief.magnetometer"].z, a["deputy.magnetometer"].z)  # own noise
    # the relative-navigation scenario (attitudes held facing, as here) has the same orbit,
    # formation and camera but its seed is 11
    relnav_same = build_estimator(load_scenario(SCENARIOS / "relnav-ukf.yaml",
                                                [*SHORT, *held, "campaign.seed=13"]))
    w = relnav_same.world
    w.start(TrialStreams(13, trials))
    for k in range(1, 6):
        np.testing.assert_array_equal(w.step(k, k * 1.0)["camera"].z, out[0][k - 1]["camera"].z)


def test_the_satellites_magnetometer_measures_its_own_field_with_its_noise():
    """z − A(q) B(r) of each satellite over many samples: zero mean, 1σ the scenario's 100 nT
    (χ² bounds), and the two satellites' noises independent."""
    from scipy import stats

    from odad.dynamics.quaternion import quat_rotate

    w = build_estimator(_scenario("formation-standalone", "duration={seconds: 400}")).world
    trials = np.arange(8)
    w.start(TrialStreams(13, trials))
    res = {"chief": [], "deputy": []}
    for k in range(1, 301):
        data = w.step(k, k * 1.0)
        for m in res:
            tr = w.truth.member(m)
            res[m].append(data[f"{m}.magnetometer"].z - quat_rotate(tr.q, w.field_eci(tr.x[:, :3], k * 1.0)))
    n_dof = 300 * 8 * 3
    lo, hi = stats.chi2.ppf([1e-4, 1 - 1e-4], n_dof) / n_dof
    for m, r in res.items():
        r = np.array(r) / 100e-9
        assert lo < np.mean(r**2) < hi, m
    c = np.corrcoef(np.array(res["chief"]).ravel(), np.array(res["deputy"]).ravel())[0, 1]
    assert abs(c) < 4 / np.sqrt(n_dof)


def test_centralised_equals_the_standalone_filters_until_the_camera_couples_them():
    """Before coupling the centralised filter is block-diagonal, each block the satellite's
    parallel filter: the same numbers (to rounding) as formation-standalone on the same seed."""
    trials = np.arange(3)
    a = build_estimator(_scenario("formation-standalone")).run(trials)
    b = build_estimator(_scenario("formation-centralised", "filter.couple_after_s=1e6")).run(trials)
    for g in a.groups:
        for ax in g.axes:
            for s in ("err", "sigma"):
                name = f"{g.name}_{ax}_{s}"
                np.testing.assert_allclose(b.series[name], a.series[name], rtol=1e-6, atol=1e-9, err_msg=name)
    assert np.all(np.isnan(b.runs["rel_init_t_s"]))


def test_the_camera_couples_the_satellites_and_ties_their_relative_state():
    """Coupled from 20 s: the implied relative pose is the camera's (cm, a fraction of a degree),
    far below what two independent filters give, and each satellite's NEES stays finite."""
    trials = np.arange(4)
    sa = build_estimator(_scenario("formation-standalone")).run(trials)
    ce = build_estimator(_scenario("formation-centralised", "filter.couple_after_s=20",
                                   "filter.couple_attitude_sigma_deg=30")).run(trials)
    assert not ce.runs["diverged"].any()
    np.testing.assert_allclose(ce.runs["rel_init_t_s"], 20.0)
    assert np.all(ce.runs["rel_rho_rms_m"] < 0.5)
    assert np.all(ce.runs["rel_rho_rms_m"] < 0.01 * sa.runs["rel_rho_rms_m"])
    assert np.all(ce.runs["rel_pos_rms_m"] < 0.01 * sa.runs["rel_pos_rms_m"])
    for m in ("chief", "deputy"):
        assert np.all(np.isfinite(ce.runs[f"{m}_nees_mean"]))


@pytest.mark.parametrize("kind", ["formation-standalone", "formation-centralised"])
def test_runs_columns_of_the_issue(kind):
    out = build_estimator(_scenario(kind)).run(np.arange(2))
    for col in ("chief_pos_rms_km", "chief_att_rms_deg", "chief_bias_rms_deg_h", "deputy_pos_rms_km",
                "deputy_att_rms_deg", "deputy_bias_rms_deg_h", "rel_pos_rms_m", "rel_att_rms_deg",
                "chief_nees_mean", "deputy_nees_mean", "nees_mean"):
        assert out.runs[col].shape == (2,) and np.all(np.isfinite(out.runs[col])), col


def test_a_held_attitude_faces_the_other_satellite_and_its_rate_integrates_to_it():
    """control: facing — the body rate the gyro measures reproduces the attitude step by step
    (q⁺ = δq(ω Δt) ⊗ q), the deputy's boresight stays on the chief (every beacon seen over an
    orbit-long stretch) and each attitude keeps its per-trial offset from the facing frame."""
    from odad.dynamics.quaternion import attitude_error_vector
    from odad.simulation.formation import facing_quaternions

    w = build_estimator(_scenario("formation-standalone", "duration={seconds: 4000}")).world
    w.start(TrialStreams(13, np.arange(3)))
    offset0 = None
    for k in range(1, 3001):
        prev = w.truth
        data = w.step(k, k * 1.0)
        tr = w.truth
        for q0, q1, om in ((prev.qC, tr.qC, tr.wC), (prev.qD, tr.qD, tr.wD)):
            integrated = quat_multiply(quat_from_rotvec(om * 1.0), q0)
            np.testing.assert_allclose(attitude_error_vector(q1, integrated), 0.0, atol=1e-12)
        cam = data["camera"]
        assert cam.available is None or cam.available.all(), k
        _, _, fD, _ = facing_quaternions(tr.xc, tr.xd)
        offset = attitude_error_vector(fD, tr.qD)
        offset0 = offset if offset0 is None else offset0
        np.testing.assert_allclose(offset, offset0, atol=1e-9)


def test_timeseries_has_the_per_satellite_series(tmp_path):
    """A campaign's timeseries.parquet: the deputy's absolute position, the camera-terms relative
    state and each satellite's NEES with its χ²(12) bounds, beside the groups' columns."""
    from odad.campaign.engine import run_campaign

    s = _scenario("formation-standalone", "campaign.runs=3")
    run_campaign(s, tmp_path / "r", jobs=1)
    import pandas as pd

    ts = pd.read_parquet(tmp_path / "r" / "timeseries.parquet")
    for col in ("chief_pos_err_rms_km", "rel_pos_err_rms_m", "deputy_att_sigma3_mean_deg",
                "deputy_pos_err_rms_km", "rel_att_err_rms_deg", "rel_rho_err_p95_m", "chief_nees_mean",
                "deputy_nees_lo", "deputy_nees_hi"):
        assert col in ts, col
    assert np.isfinite(ts["deputy_pos_err_rms_km"].iloc[1:]).all()
    lo, hi = ts["deputy_nees_lo"].iloc[0], ts["deputy_nees_hi"].iloc[0]
    assert lo < 12 < hi


#: small initial errors: a short run that is consistent soon after the start
SMALL = ["initial_error={position_km: 1, velocity_m_s: 1, attitude_deg: 1}"]


FED_ONLY = ("filter.isolation", "filter.reset", "filter.information_sharing", "filter.fusion_period_s")


def _federated_pair(*extra, trials=np.arange(4)):
    common = ["filter.couple_after_s=20", "filter.couple_attitude_sigma_deg=30", *SMALL, *extra]
    fed = build_estimator(load_scenario(SCENARIOS / "formation-federated.yaml", [*SHORT, *common]))
    cen = build_estimator(load_scenario(SCENARIOS / "formation-centralised.yaml",
                                        [*SHORT, *[e for e in common if not e.startswith(FED_ONLY)]]))
    return fed.run(trials), cen.run(trials)


def test_federated_with_fusion_reset_every_step_follows_the_centralised_filter():
    """Equal β, fusion-reset every step, no isolation: the same information as the centralised
    filter, linearised at each local's mean instead of sensor after sensor — equal to second order
    (the exact equality is the linear-Gaussian test of tests/test_federated.py)."""
    fed, cen = _federated_pair("filter.isolation=null")
    for col in ("chief_pos_rms_km", "chief_att_rms_deg", "deputy_att_rms_deg", "rel_rho_rms_m",
                "rel_att_rms_deg", "nees_mean"):
        # 7 % measured on a converging 60-160 s window (each local linearises at its own mean)
        np.testing.assert_allclose(fed.runs[col], cen.runs[col], rtol=0.1, err_msg=col)
    assert np.all(np.isnan(fed.runs["isolated_t_s"]))
    # without reset the locals keep their own: another (finite) estimate
    free, _ = _federated_pair("filter.isolation=null", "filter.reset=none")
    assert not free.runs["diverged"].any()
    assert not np.array_equal(free.runs["chief_att_rms_deg"], fed.runs["chief_att_rms_deg"])


def test_federated_isolates_a_faulty_deputy_magnetometer():
    """A 30σ bias jump on the deputy's magnetometer at 100 s (after coupling at 20 s, small initial
    errors so the short run is consistent): the deputy's local is isolated within the test's
    window (30 samples), the federated filter does not diverge and the chief's attitude stays
    within 20 % of its fault-free value; the centralised filter, which takes the biased samples,
    degrades (the deputy's attitude and the chief's position several times their fault-free
    values)."""
    small = ["duration={seconds: 300}", "campaign.steady_state={from_s: 150}"]
    fault = "faults=[{kind: bias_jump, sensor: deputy.magnetometer, start_s: 100, bias_nT: [3000, 0, 0]}]"
    fed0, cen0 = _federated_pair(*small)
    fed1, cen1 = _federated_pair(*small, fault)
    assert np.all(fed1.runs["isolated_member"] == "deputy")
    assert np.all((fed1.runs["isolated_t_s"] >= 100) & (fed1.runs["isolated_t_s"] <= 100 + 30))
    assert not fed1.runs["diverged"].any()
    assert np.all(fed1.runs["chief_att_rms_deg"] < 1.2 * fed0.runs["chief_att_rms_deg"])
    assert np.all(fed1.runs["deputy_att_rms_deg"] < 1.5 * fed0.runs["deputy_att_rms_deg"])
    assert np.all(cen1.runs["deputy_att_rms_deg"] > 3 * cen0.runs["deputy_att_rms_deg"])
    assert np.all(cen1.runs["chief_pos_rms_km"] > 3 * cen0.runs["chief_pos_rms_km"])
    assert np.sum(fed0.runs["isolated_member"] != "") <= 1  # no false alarm (at most one of four)


def _federated_locals(reset: str, fault: bool):
    """The federated filter's three locals after a 200 s run (2 trials, isolation off)."""
    extra = ["duration={seconds: 200}", "campaign.steady_state={from_s: 100}", "filter.isolation=null",
             f"filter.reset={reset}", "filter.couple_after_s=20", "filter.couple_attitude_sigma_deg=30",
             *SMALL]
    if fault:
        extra.append("faults=[{kind: bias_jump, sensor: deputy.magnetometer, start_s: 100, "
                     "bias_nT: [3000, 0, 0]}]")
    loop = build_estimator(load_scenario(SCENARIOS / "formation-federated.yaml", [*SHORT, *extra]))
    loop.run(np.arange(2))
    return loop.estimator.locals


def test_without_reset_a_deputy_fault_never_reaches_the_chief_and_relative_locals():
    """Reset ``none``: the locals run on their own data only, so a fault on the deputy's
    magnetometer leaves the chief's and the camera's locals bit for bit as without it, and only the
    deputy's local moves; with fusion-reset the fused (faulty) estimate reaches every local."""
    for reset, isolated in (("none", True), ("fusion-reset", False)):
        clean, faulty = _federated_locals(reset, False), _federated_locals(reset, True)
        for i, name in enumerate(("chief", "deputy", "relative")):
            same = np.array_equal(clean[i].x, faulty[i].x) and np.array_equal(clean[i].P, faulty[i].P)
            assert same == (isolated and name != "deputy"), (reset, name)


def test_two_step_ties_the_relative_state_like_the_centralised_filter():
    """Coupled from 20 s through the relative filter's pose (every 10 s here): the implied relative
    position is at the camera's level, and the absolute attitudes lie between the standalone
    filters' and the centralised filter's (less than it: the relative filter's attitude has no
    gyros, so its pseudo-measurement ties the attitudes more loosely than the lines of sight)."""
    extra = [*SHORT, *SMALL, "filter.couple_after_s=20", "filter.couple_attitude_sigma_deg=30"]
    two = build_estimator(load_scenario(SCENARIOS / "formation-two-step.yaml",
                                        [*extra, "filter.pseudo_period_s=10"])).run(np.arange(4))
    cen = build_estimator(load_scenario(SCENARIOS / "formation-centralised.yaml", extra)).run(np.arange(4))
    sa = build_estimator(_scenario("formation-standalone", *SMALL)).run(np.arange(4))
    assert not two.runs["diverged"].any()
    np.testing.assert_allclose(two.runs["rel_init_t_s"], 20.0)
    assert np.all(two.runs["rel_rho_rms_m"] < 0.2)
    assert np.all(two.runs["rel_rho_rms_m"] < 0.01 * sa.runs["rel_rho_rms_m"])
    for col in ("chief_att_rms_deg", "deputy_att_rms_deg"):
        med = {k: np.median(v.runs[col]) for k, v in (("two", two), ("cen", cen), ("sa", sa))}
        assert 0.95 * med["cen"] <= med["two"] <= med["sa"], (col, med)
