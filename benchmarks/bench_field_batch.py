"""The geomagnetic field of many trials side by side against one trial at a time.

    python benchmarks/bench_field_batch.py [--trials 128] [--block 64]

ns per trial (thread CPU time, best of 5 × 200 evaluations of every trial) of the truth's field
(IGRF degree 13) and the filter's field and gradient (degree 10) at random ECEF positions at
7000 km: :func:`odad.kernels.core.field` / ``field_and_gradient`` trial by trial, and
``field_batch`` / ``field_and_gradient_batch`` in blocks of ``--block`` trials (the same numbers
bit for bit, ``tests/test_kernels.py::test_field_batch_equals_field_bit_for_bit``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from odad.dynamics.geomag import IGRFModel
from odad.kernels.core import field, field_and_gradient, field_and_gradient_batch, field_batch, field_tables


@njit(cache=False)
def _one_at_a_time(R, f, out_b, out_g, G, reps, grad):
    for _ in range(reps):
        for b in range(R.shape[1]):
            if grad:
                field_and_gradient(R[:, b], f, out_b[:, b], G)
            else:
                field(R[:, b], f, out_b[:, b])


@njit(cache=False)
def _side_by_side(R, f, T, out_b, out_g, block, reps, grad):
    n = R.shape[1]
    for _ in range(reps):
        for b0 in range(0, n, block):
            nb = min(block, n - b0)
            if grad:
                field_and_gradient_batch(R, b0, nb, f, T, out_g)
            else:
                field_batch(R, b0, nb, f, T, out_b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=128)
    ap.add_argument("--block", type=int, default=64)
    args = ap.parse_args()
    n, block = args.trials, args.block
    rng = np.random.default_rng(0)
    R = rng.standard_normal((3, n))
    R *= 7.0e6 / np.linalg.norm(R, axis=0)
    for deg, grad in ((13, False), (10, True)):
        f = field_tables(IGRFModel(deg, 2025.0))
        T = np.empty((f[8].shape[0], 2, block))
        out_b, out_g, G = np.empty((3, n)), np.empty((8, n)), np.empty((3, 3))
        res = []
        runs = ((_one_at_a_time, (R, f, out_b, out_g, G)), (_side_by_side, (R, f, T, out_b, out_g, block)))
        for fn, a in runs:
            fn(*a, 2, grad)
            ts = []
            for _ in range(5):
                t0 = time.thread_time()
                fn(*a, 200, grad)
                ts.append(time.thread_time() - t0)
            res.append(1e9 * min(ts) / (200 * n))
        what = "field and gradient" if grad else "field"
        print(f"IGRF degree {deg} {what:18s}: one trial at a time {res[0]:6.0f} ns, {block} side by side "
              f"{res[1]:6.0f} ns per trial ({n} trials)")


if __name__ == "__main__":
    main()
