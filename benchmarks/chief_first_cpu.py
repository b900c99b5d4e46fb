"""Where a step of the chief-first filter goes, for both sigma-point sets (issue 11).

    python benchmarks/chief_first_cpu.py [--trials 20] [--steps 600]

The bundled ``formation-chief-first.yaml`` (deputy magnetometer failed from t = 0), coupled at
60 s; after the coupling, ``--steps`` steps of ``--trials`` trials are timed (thread CPU time)
part by part: the truth and sensors (``world.step``), the chief's MEKF, the standalone deputy
MEKF (run for the trials not yet coupled), the deputy filter's sigma-point propagation
(``_predict``) and its updates (``_updates``: the lines of sight; the magnetometer has failed),
the trial loop's evaluation.  Prints ms per step (all trials) and the simplex / symmetric ratio of
each part beside the ratio of the point counts, 26 / 49.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from odad.campaign.registry import build_estimator
from odad.rng import TrialStreams
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def profile(points: str, trials: int, steps: int, couple_s: float = 60.0) -> dict[str, float]:
    s = load_scenario(ROOT / "scenarios" / "formation-chief-first.yaml",
                      [f"filter.sigma_points={points}", f"filter.couple_after_s={couple_s:g}",
                       "filter.couple_attitude_sigma_deg=30"])
    loop = build_estimator(s)
    world, est = loop.world, loop.estimator
    streams = TrialStreams(s.campaign.seed, np.arange(trials))
    data = world.start(streams)
    est.start(world.truth, data, streams)
    spent = {k: 0.0 for k in ("truth + sensors", "chief MEKF", "deputy standalone MEKF",
                              "deputy UKF propagation", "deputy UKF updates", "rest of the step",
                              "evaluation (error, covariance)")}

    def timed(obj, name, label):
        f = getattr(obj, name)

        def wrapper(*a, **k):
            t0 = time.thread_time()
            try:
                return f(*a, **k)
            finally:
                spent[label] += time.thread_time() - t0
        setattr(obj, name, wrapper)

    timed(est.chief, "step", "chief MEKF")
    timed(est.deputy, "step", "deputy standalone MEKF")
    timed(est, "_predict", "deputy UKF propagation")
    timed(est, "_updates", "deputy UKF updates")
    k0 = int(couple_s / s.step_s) + 1
    for k in range(1, k0 + 1):
        est.step(k, k * s.step_s, world.step(k, k * s.step_s))
    assert est.coupled.all(), "not every trial coupled"
    for v in spent:
        spent[v] = 0.0
    total_step = 0.0
    for k in range(k0 + 1, k0 + steps + 1):
        t = k * s.step_s
        t0 = time.thread_time()
        data = world.step(k, t)
        t1 = time.thread_time()
        est.step(k, t, data)
        t2 = time.thread_time()
        est.error(world.truth)
        est.covariance()
        t3 = time.thread_time()
        spent["truth + sensors"] += t1 - t0
        total_step += t2 - t1
        spent["evaluation (error, covariance)"] += t3 - t2
    parts = ("chief MEKF", "deputy standalone MEKF", "deputy UKF propagation", "deputy UKF updates")
    spent["rest of the step"] = total_step - sum(spent[p] for p in parts)
    return {k: v / steps * 1e3 for k, v in spent.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--steps", type=int, default=600)
    a = ap.parse_args()
    res = {p: profile(p, a.trials, a.steps) for p in ("symmetric", "spherical-simplex")}
    print(f"{a.trials} trials, {a.steps} steps after coupling; ms of thread CPU per step (all trials)")
    print(f"{'part':34s} {'symmetric':>10s} {'simplex':>10s} {'ratio':>7s}")
    for k in res["symmetric"]:
        s, x = res["symmetric"][k], res["spherical-simplex"][k]
        print(f"{k:34s} {s:10.3f} {x:10.3f} {x / s if s else float('nan'):7.2f}")
    tot = {p: sum(r.values()) for p, r in res.items()}
    sp = {p: r["deputy UKF propagation"] + r["deputy UKF updates"] for p, r in res.items()}
    print(f"{'total':34s} {tot['symmetric']:10.3f} {tot['spherical-simplex']:10.3f} "
          f"{tot['spherical-simplex'] / tot['symmetric']:7.2f}")
    print(f"{'sigma-point part (UKF)':34s} {sp['symmetric']:10.3f} {sp['spherical-simplex']:10.3f} "
          f"{sp['spherical-simplex'] / sp['symmetric']:7.2f}   (points: 26/49 = {26 / 49:.2f})")


if __name__ == "__main__":
    main()
