"""The geomagnetic field of many trials side by side against one trial at a time.

    python benchmarks/bench_field_lanes.py [--trials 128]

ns per trial (thread CPU time, best of 5 × 200 evaluations of every trial) of the truth's field
(IGRF degree 13) and the filter's field and gradient (degree 10) at random positions at 7000 km,
by :func:`odad.kernels.attitude._field_eci` / ``_field_and_gradient_eci`` trial by trial and by
:mod:`odad.kernels.lanes` in blocks of ``LANES`` trials (the same numbers bit for bit).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from odad.dynamics.geomag import IGRFModel
from odad.kernels.attitude import _field_and_gradient_eci, _field_eci
from odad.kernels.core import earth_rotation, field_tables
from odad.kernels.lanes import LANES, field_and_gradient_eci_lanes, field_eci_lanes, lane_scratch


@njit(cache=False)
def _one_at_a_time(Rm, x, f, B, G, reps, grad):
    for _ in range(reps):
        for b in range(x.shape[0]):
            if grad:
                _field_and_gradient_eci(Rm, x[b, :3], f, B[b], G[b])
            else:
                _field_eci(Rm, x[b, :3], f, B[b])


@njit(cache=False)
def _side_by_side(Rm, x, f, T, V, S, B, G, reps, grad):
    n = x.shape[0]
    for _ in range(reps):
        for b0 in range(0, n, LANES):
            nb = min(LANES, n - b0)
            if grad:
                field_and_gradient_eci_lanes(Rm, x, b0, nb, f, T, V, S, B, G)
            else:
                field_eci_lanes(Rm, x, b0, nb, f, T, V, B)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=128)
    n = ap.parse_args().trials
    rng = np.random.default_rng(0)
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    x = np.zeros((n, 6))
    x[:, :3] = 7.0e6 * u
    Rm = np.zeros((3, 3))
    earth_rotation(np.array([1.0, 7.292115e-5]), 100.0, Rm)
    for deg, grad in ((13, False), (10, True)):
        f = field_tables(IGRFModel(deg, 2025.0))
        T, V = lane_scratch(f)
        S = np.zeros((8, LANES))
        B, G = np.zeros((n, 3)), np.zeros((n, 3, 3))
        res = []
        for fn, args in ((_one_at_a_time, (Rm, x, f, B, G)), (_side_by_side, (Rm, x, f, T, V, S, B, G))):
            fn(*args, 2, grad)
            ts = []
            for _ in range(5):
                t0 = time.thread_time()
                fn(*args, 200, grad)
                ts.append(time.thread_time() - t0)
            res.append(1e9 * min(ts) / (200 * n))
        what = "field and gradient" if grad else "field"
        print(f"IGRF degree {deg} {what:18s}: one trial at a time {res[0]:6.0f} ns, {LANES} side by side "
              f"{res[1]:6.0f} ns per trial ({n} trials)")


if __name__ == "__main__":
    main()
