"""The residual magnetic dipole in the spacecraft truth (``spacecraft.residual_dipole_A_m2``):
the attitude step applies m × A(q) B_I against an independent evaluation of the torque, the
compiled kernels decline it, and without it the truth is unchanged."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from odad.campaign.registry import build_estimator
from odad.dynamics.attitude import gravity_gradient_torque
from odad.dynamics.torques import ResidualDipoleTorque
from odad.rng import TrialStreams
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PARALLEL = ROOT / "scenarios" / "mag-gyro-parallel.yaml"
DIPOLE = "spacecraft.residual_dipole_A_m2=[0.05, -0.02, 0.1]"


def _world(*sets):
    loop = build_estimator(load_scenario(PARALLEL, ["step_s=1.0", "sensors.gyro.rate_hz=1.0", *sets]))
    return loop


def test_the_attitude_step_applies_the_dipole_torque():
    """One 1 s step from the same start with and without the dipole: the difference of the rates
    equals that of the rigid-body step with the gravity gradient alone and with the gravity
    gradient plus ResidualDipoleTorque (its own field evaluation) at the start attitude."""
    trials = np.arange(3)
    out = {}
    for key, sets in (("off", []), ("on", [DIPOLE])):
        w = _world(*sets).world
        w.start(TrialStreams(7, trials))
        tr0 = w.truth
        q0, w0, x0 = tr0.q.copy(), tr0.w.copy(), tr0.x.copy()
        w.step(1, 1.0)
        out[key] = (w, q0, w0, x0, w.truth.w.copy())
    w, q0, w0, x0, w_on = out["on"]
    _, q0b, w0b, _, w_off = out["off"]
    np.testing.assert_array_equal(q0, q0b)
    torque = ResidualDipoleTorque([0.05, -0.02, 0.1], w.orbit_world.field, w.orbit_world.earth)
    tau_d = torque(q0, w0, 0.0, x0[:, :3])
    assert np.all(np.linalg.norm(tau_d, axis=1) > 1e-7)  # ~0.1 A m² × 20 µT ≈ 2 µN m
    gg = gravity_gradient_torque(x0[:, :3], q0, w.inertia) + w.constant_torque
    _, w_gg = w.body.step(q0, w0, 1.0, gg)
    _, w_all = w.body.step(q0, w0, 1.0, gg + tau_d)
    np.testing.assert_allclose(w_on - w_off, w_all - w_gg, rtol=1e-9, atol=1e-18)
    # the effect is that of the torque: Δω ≈ J⁻¹ τ Δt
    np.testing.assert_allclose(w_on - w_off, tau_d / np.diag(w.inertia), rtol=0.02)


def test_the_kernels_decline_a_dipole_and_no_dipole_changes_nothing():
    loop = _world(DIPOLE, "duration={seconds: 60}", "campaign.steady_state={from_s: 30}")
    out = loop.run(np.arange(2))
    assert loop._compiled is False and not out.runs["diverged"].any()
    assert _world().world.has_dipole is False
