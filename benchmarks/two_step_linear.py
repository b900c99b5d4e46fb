"""The two-step filter on the linear-Gaussian test problem, against the centralised Kalman filter.

Two satellites on one axis, each a constant-velocity point ``[p, v]`` driven by white
acceleration noise; each has a noisy absolute position sensor (the magnetometer-only orbit's
analogue, σ_abs) and the pair a precise relative position sensor (the camera's, σ_rel ≪ σ_abs).

* centralised: one Kalman filter over ``x = [p₁, v₁, p₂, v₂]`` with both absolute sensors and
  the relative one at every step -- the optimum (the linear-Gaussian MMSE).
* two-step: step 1 a relative filter over ``[d, ḋ] = [p₂ − p₁, v₂ − v₁]`` from the relative
  sensor alone (its dynamics are the same constant-velocity model with process noise
  ``Q₁ + Q₂``); step 2 its estimate ``d̂`` with its variance as a pseudo-measurement of
  ``H x = p₂ − p₁`` in the joint absolute filter, every ``N`` steps, treated as independent of
  the joint filter's prior (what ``formation-two-step`` does).

Expected before measuring: the two-step filter cannot beat the centralised one in mean square
(it uses the same data, suboptimally); with ``N = 1`` it re-uses the relative filter's memory
at every step, so its own covariance is too small (mean NEES above its χ² band), and spacing
the pseudo-measurements by the relative filter's correlation time restores consistency at a
small loss.  ``python benchmarks/two_step_linear.py`` prints the table (the README's formation
section quotes it); ``tests/test_two_step_linear.py`` asserts the claims with χ² bounds.
"""

from __future__ import annotations

import argparse

import numpy as np

from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.linear import LinearModel as _Linear
from odad.filters.linear import constant_velocity

DT = 1.0


def block2(A: np.ndarray) -> np.ndarray:
    return np.block([[A, np.zeros_like(A)], [np.zeros_like(A), A]])


def problem(B: int, steps: int, seed: int = 3, q: float = 1e-4, sigma_abs: float = 10.0,
            sigma_rel: float = 0.05, p0: float = 30.0, v0: float = 0.3):
    """Truth and measurements of ``B`` trials: ``(x_true (steps, B, 4), z_abs (steps, B, 2),
    z_rel (steps, B))`` and the model's matrices."""
    rng = np.random.default_rng(seed)
    F1, Q1 = constant_velocity(q, DT)
    F, Q = block2(F1), block2(Q1)
    P0 = np.diag([p0**2, v0**2, p0**2, v0**2])
    x = rng.multivariate_normal(np.zeros(4), P0, size=B)
    L = np.linalg.cholesky(Q)
    xs, za, zr = [], [], []
    for _ in range(steps):
        x = x @ F.T + rng.normal(size=(B, 4)) @ L.T
        xs.append(x)
        za.append(x[:, [0, 2]] + sigma_abs * rng.normal(size=(B, 2)))
        zr.append(x[:, 2] - x[:, 0] + sigma_rel * rng.normal(size=B))
    model = dict(F=F, Q=Q, F1=F1, Q1=Q1, P0=P0, sigma_abs=sigma_abs, sigma_rel=sigma_rel)
    return np.array(xs), np.array(za), np.array(zr), model


H_ABS = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
H_REL = np.array([[-1.0, 0, 1.0, 0]])


def centralised(za, zr, m) -> list[GaussianState]:
    kf = ExtendedKalmanFilter()
    B = za.shape[1]
    s = GaussianState(np.zeros((B, 4)), np.broadcast_to(m["P0"], (B, 4, 4)).copy())
    R_abs, R_rel = m["sigma_abs"] ** 2 * np.eye(2), np.array([[m["sigma_rel"] ** 2]])
    out = []
    for k in range(len(za)):
        s = kf.predict(s, _Linear(m["F"], m["Q"]), 0.0, DT)
        s, _ = kf.update(s, za[k], _Linear(H=H_ABS, R=R_abs), 0.0)
        s, _ = kf.update(s, zr[k][:, None], _Linear(H=H_REL, R=R_rel), 0.0)
        out.append(s)
    return out


def two_step(za, zr, m, every: int) -> list[GaussianState]:
    """Step 1 the relative filter from ``z_rel``; step 2 its ``d̂`` as a pseudo-measurement of
    the joint absolute filter every ``every`` steps (as independent, with its variance)."""
    kf = ExtendedKalmanFilter()
    B = za.shape[1]
    P0 = m["P0"]
    s = GaussianState(np.zeros((B, 4)), np.broadcast_to(P0, (B, 4, 4)).copy())
    P0r = np.diag([P0[0, 0] + P0[2, 2], P0[1, 1] + P0[3, 3]])
    r = GaussianState(np.zeros((B, 2)), np.broadcast_to(P0r, (B, 2, 2)).copy())
    R_abs, R_rel = m["sigma_abs"] ** 2 * np.eye(2), np.array([[m["sigma_rel"] ** 2]])
    rel_proc = _Linear(m["F1"], 2.0 * m["Q1"])
    out = []
    for k in range(len(za)):
        s = kf.predict(s, _Linear(m["F"], m["Q"]), 0.0, DT)
        s, _ = kf.update(s, za[k], _Linear(H=H_ABS, R=R_abs), 0.0)
        r = kf.predict(r, rel_proc, 0.0, DT)
        r, _ = kf.update(r, zr[k][:, None], _Linear(H=np.array([[1.0, 0.0]]), R=R_rel), 0.0)
        if (k + 1) % every == 0:
            y = r.x[:, :1] - s.x @ H_REL.T
            H = np.broadcast_to(H_REL, (B, 1, 4))
            s, _ = kf.linear_update(s, y, H, r.P[:, :1, :1])
        out.append(s)
    return out


def summary(x_true, states, window: slice) -> dict:
    """Mean square of the absolute position errors and mean NEES (4 states) over ``window``."""
    e = np.array([s.x for s in states]) - x_true
    P = np.array([s.P for s in states])
    ne = np.einsum("tbi,tbij,tbj->tb", e, np.linalg.inv(P), e)[window]
    pos = e[window][..., [0, 2]]
    d = (e[..., 2] - e[..., 0])[window]  # the relative position's error, the pseudo-measured direction
    var_d = (P[..., 2, 2] + P[..., 0, 0] - 2.0 * P[..., 0, 2])[window]
    return {"pos_ms": float(np.mean(pos**2)), "nees_mean": float(np.mean(ne)),
            "rel_nees": d**2 / var_d, "nees": ne, "rel_rms": float(np.sqrt(np.mean(d**2)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    xt, za, zr, m = problem(args.trials, args.steps)
    win = slice(args.steps // 2, None)
    ref = summary(xt, centralised(za, zr, m), win)
    print(f"{args.trials} trials × {args.steps} steps of {DT:g} s; σ_abs {m['sigma_abs']:g} m, "
          f"σ_rel {m['sigma_rel']:g} m; steady state the last half")
    print(f"{'filter':<20}{'pos RMS (m)':>12}{'/ centralised':>15}{'rel RMS (m)':>13}"
          f"{'mean NEES (4)':>15}{'rel NEES (1)':>14}")
    rows = [("centralised", ref)] + [(f"two-step every {n}", summary(xt, two_step(za, zr, m, n), win))
                                     for n in (1, 5, 20, 60)]
    for name, r in rows:
        print(f"{name:<20}{np.sqrt(r['pos_ms']):>12.3f}{np.sqrt(r['pos_ms'] / ref['pos_ms']):>15.4f}"
              f"{r['rel_rms']:>13.4f}{r['nees_mean']:>15.2f}{np.mean(r['rel_nees']):>14.2f}")


if __name__ == "__main__":
    main()
