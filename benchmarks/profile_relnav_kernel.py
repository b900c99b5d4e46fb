"""Where a compiled relative-navigation step goes: ns per trial-step of each piece.

    python benchmarks/profile_relnav_kernel.py [--trials 50] [--repeat 5]

Captures the state the compiled runner hands :func:`odad.kernels.relnav.segment` for the bundled
``relnav-ukf.yaml`` (4 beacons, 1 s frames) after a 100 s warm-up, then times, in compiled loops
over the captured trials (thread CPU time, best of ``--repeat``): the USQUE prediction, its
line-of-sight update, the posterior-CRLB step, and the whole segment kernel with and without the
loop's evaluation.  Each piece restarts from the captured state on every call (the copy is timed
separately and subtracted).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from numba import njit

import odad.kernels.relnav as K
from odad.campaign.registry import build_estimator
from odad.estimators import compiled
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1] / "scenarios"


@njit(cache=False)
def _copy_loop(x, P, xs, Ps, reps):
    B = x.shape[0]
    for _ in range(reps):
        for b in range(B):
            xs[b, :] = x[b]
            Ps[b, :, :] = P[b]


@njit(cache=False)
def _predict_loop(x, P, xs, Ps, reps, dt, Wm, Wc, c, ga, gf, psd, cpsd, unit, rot, W):
    B = x.shape[0]
    for _ in range(reps):
        for b in range(B):
            xs[b, :] = x[b]
            Ps[b, :, :] = P[b]
            K.ukf_predict(xs[b], Ps[b], dt, Wm, Wc, c, ga, gf, psd, cpsd, unit, rot, W)


@njit(cache=False)
def _update_loop(x, P, xs, Ps, reps, y, seen, beacons, c_f, s2, Wm, Wc, c, ga, gf, W, innov):
    B = x.shape[0]
    for _ in range(reps):
        for b in range(B):
            xs[b, :] = x[b]
            Ps[b, :, :] = P[b]
            K.ukf_update(xs[b], Ps[b], y[b], seen[b], beacons, c_f, s2, Wm, Wc, c, ga, gf, W, innov[b])


@njit(cache=False)
def _pcrb_loop(C, Cs, reps, prev, rel, dt, psd, cpsd, unit, rot, beacons, c_t, w_seen, W12, W6, W3, PE, R,
               idx):
    B = C.shape[0]
    for _ in range(reps):
        for b in range(B):
            Cs[b, :, :] = C[b]
            K._pcrb_step(prev[b], rel[b], Cs[b], dt, psd, cpsd, unit, rot, beacons, c_t, w_seen,
                         W12, W6, W3, PE, R, idx)


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--reps", type=int, default=40, help="calls per trial in each timed loop")
    args = ap.parse_args()
    est = build_estimator(load_scenario(ROOT / "relnav-ukf.yaml", ["duration={seconds: 100}"]))
    captured = []
    orig = compiled.CompiledRelNav.__init__

    def init(self, loop, grav):
        orig(self, loop, grav)
        kernel = self.kernel

        def spy(k0, k1, do_step, do_eval, *a):
            out = kernel(k0, k1, do_step, do_eval, *a)
            captured[:] = [k1, [v.copy() if isinstance(v, np.ndarray) else v for v in a]]
            return out

        self.kernel = spy

    compiled.CompiledRelNav.__init__ = init
    B = args.trials
    est.run(np.arange(B))
    compiled.CompiledRelNav.__init__ = orig
    k1, a = captured
    (dt, consts, Wm, Wc, unit, rot, beacons, normals, grav, xc, xd, qC, wC, qD, wD, rel, x, P, P0, draw_bad,
     noise, frame_y, frame_seen, out_y, out_seen, out_rel, pcrb_C, pcrb_prev, pcrb_on, nis, oe, ss_start,
     bound2, ss, nees_sum, nees_count, div, div_t, reason, stack, j, *rest) = a
    c_ukf, ga, gf, psd, cpsd, sigma = consts[:6]
    c_t, c_f = consts[26:29], consts[29:32]
    nL, N = len(Wm), len(beacons)
    W = K.ukf_scratch(nL, 2 * N) if hasattr(K, "ukf_scratch") else None
    xs, Ps = x.copy(), P.copy()
    innov = np.empty((B, 1 + 4 * N))
    W12, W6, W3 = np.empty((4, 12, 12)), np.empty((2, 6, 6)), np.empty((4, 3, 6))
    PE, R = np.empty((12, 6)), np.empty((6, 12))
    idx = np.array([0, 1, 2, 6, 7, 8])
    w_seen = np.full(N, 1.0 / sigma**2)
    reps = args.reps
    calls = B * reps
    t_copy = _best(lambda: _copy_loop(x, P, xs, Ps, reps), args.repeat)
    rows = [
        ("USQUE prediction (25 sigma points)", lambda: _predict_loop(
            x, P, xs, Ps, reps, dt, Wm, Wc, c_ukf, ga, gf, psd, cpsd, unit, rot, W), t_copy),
        (f"USQUE update ({N} beacons, {2 * N} tangent-plane rows)", lambda: _update_loop(
            x, P, xs, Ps, reps, frame_y, frame_seen, beacons, c_f, sigma**2, Wm, Wc, c_ukf, ga, gf, W, innov),
            t_copy),
        ("posterior CRLB step", lambda: _pcrb_loop(
            pcrb_C, Ps, reps, pcrb_prev, rel, dt, psd, cpsd, unit, rot, beacons, c_t, w_seen, W12, W6, W3,
            PE, R, idx), t_copy * 0.9),
    ]
    if not hasattr(K, "ukf_scratch"):  # an older kernel (side-by-side runs): the whole step only
        rows = []
    for name, fn, sub in rows:
        fn()
        t = _best(fn, args.repeat)
        print(f"{name:52s} {1e9 * (t - sub) / calls:8.0f} ns")
    # the whole kernel, 100 steps from the captured state, with and without the evaluation
    n = 100
    noise_n = np.random.default_rng(0).standard_normal((B, n, 3 * N))
    for do_eval in (False, True):
        def whole(do_eval=do_eval):
            b = [v.copy() if isinstance(v, np.ndarray) else v for v in a]
            b[20] = noise_n
            b[23], b[24] = np.empty((B, n, N, 3)), np.zeros((B, n, N), dtype=np.bool_)
            b[25] = np.empty((B, n, 13))
            b[39] = np.zeros((stack.shape[0], B, stack.shape[2] + n))
            b[40] = 0
            t0 = time.thread_time()
            K.segment(k1, k1 + n, True, do_eval, *b)
            return time.thread_time() - t0
        whole()
        t = min(whole() for _ in range(args.repeat))
        label = "whole kernel step, with the evaluation" if do_eval else "whole kernel step, no evaluation"
        print(f"{label:52s} {1e9 * t / (B * n):8.0f} ns")


if __name__ == "__main__":
    main()
