"""The aerodynamic torque in the spacecraft truth (``spacecraft.aerodynamics``): the attitude step
applies the flat-plate torque of :class:`odad.dynamics.torques.AerodynamicTorque` at the orbit
state, with the truth's drag density (exponential without drag, NRLMSIS with it); the compiled
kernels decline it; a bad box is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from odad.campaign.registry import build_estimator
from odad.dynamics.attitude import gravity_gradient_torque
from odad.dynamics.gravity import ExponentialDrag
from odad.dynamics.torques import AerodynamicTorque, FlatPlates
from odad.rng import TrialStreams
from odad.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
PARALLEL = ROOT / "scenarios" / "mag-gyro-parallel.yaml"
AERO = "spacecraft.aerodynamics={size_m: [0.1, 0.1, 0.3], com_offset_m: [0.01, -0.005, 0.03], cd: 2.2}"
LOW = "orbit.altitude_km=350"  # where the torque is felt: ~1e-7 N m on a 3U box with a 3 cm lever


def _loop(*sets, low=True):
    base = ["step_s=1.0", "sensors.gyro.rate_hz=1.0", *([LOW] if low else [])]
    return build_estimator(load_scenario(PARALLEL, [*base, *sets]))


def _one_step(*sets):
    w = _loop(*sets).world
    w.start(TrialStreams(5, np.arange(3)))
    tr = w.truth
    q0, w0, x0 = tr.q.copy(), tr.w.copy(), tr.x.copy()
    w.step(1, 1.0)
    return w, q0, w0, x0, w.truth.w.copy()


def test_the_attitude_step_applies_the_aerodynamic_torque():
    """One 1 s step with and without the box: the difference of the rates equals the rigid-body
    step's with the gravity gradient plus an independently built AerodynamicTorque (exponential
    atmosphere) against the gravity gradient alone."""
    w, q0, w0, x0, w_on = _one_step(AERO)
    _, q0b, _, _, w_off = _one_step()
    np.testing.assert_array_equal(q0, q0b)
    atm = ExponentialDrag(2.2, 1.0, 1.0)
    box = FlatPlates.box((0.1, 0.1, 0.3), (0.01, -0.005, 0.03))
    torque = AerodynamicTorque(box, lambda r, t: atm.density(atm.altitude(r)), 2.2)
    tau = torque(q0, w0, 0.0, (x0[:, :3], x0[:, 3:6]))
    assert np.all(np.linalg.norm(tau, axis=1) > 1e-9)
    gg = gravity_gradient_torque(x0[:, :3], q0, w.inertia) + w.constant_torque
    _, w_gg = w.body.step(q0, w0, 1.0, gg)
    _, w_all = w.body.step(q0, w0, 1.0, gg + tau)
    np.testing.assert_allclose(w_on - w_off, w_all - w_gg, rtol=1e-9, atol=1e-18)


def test_the_density_is_the_truth_drag_models():
    """With NRLMSIS drag in the truth the torque scales with its density, not the exponential's."""
    msis = "truth.drag={kind: msis, cd: 2.2, area_m2: 0.03, mass_kg: 4.0}"
    w = _loop(AERO, msis).world
    x0 = np.asarray(w.orbit_world.orbit.x0, dtype=float)[None]
    r, q, rate = x0[:, :3], np.array([[0.0, 0.0, 0.0, 1.0]]), np.zeros((1, 3))
    rho_msis = w.orbit_world.dynamics.drag.density(r, 0.0)
    tau = w.aero(q, rate, 0.0, (r, x0[:, 3:6]))
    tau_exp = _loop(AERO).world.aero(q, rate, 0.0, (r, x0[:, 3:6]))
    atm = ExponentialDrag(2.2, 1.0, 1.0)
    rho_exp = atm.density(atm.altitude(r))
    np.testing.assert_allclose(tau / rho_msis[..., None], tau_exp / rho_exp[..., None], rtol=1e-12)


def test_the_kernels_decline_it_and_keep_the_world_without_it():
    short = ["duration={seconds: 40}", "campaign.steady_state={from_s: 20}"]
    loop = _loop(AERO, *short, low=False)
    out = loop.run(np.arange(2))
    assert loop._compiled is False and not out.runs["diverged"].any()
    plain = _loop(*short, low=False)
    assert plain.world.aero is None
    plain.run(np.arange(2))
    assert plain._compiled not in (None, False)  # the ideal world keeps the kernel


@pytest.mark.parametrize("bad", ["spacecraft.aerodynamics={size_m: [0.1, 0, 0.3]}",
                                 "spacecraft.aerodynamics={cd: -1}"])
def test_a_bad_box_is_refused(bad):
    with pytest.raises(ScenarioError, match="spacecraft.aerodynamics"):
        load_scenario(PARALLEL, [bad])
