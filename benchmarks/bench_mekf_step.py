"""One-thread cost of the compiled parallel MEKF step at equal work (1 s steps).

    python benchmarks/bench_mekf_step.py [--trials 1 8 128] [--repeat 3]

The ``mag-gyro-parallel`` configuration of :mod:`bench_equal_work` (1 s steps, gyro and
magnetometer at 1 Hz, 2 orbits) run in this process, one thread: for B trials,
``est.run(np.arange(B))``; prints trial-steps per CPU second (best of ``--repeat``), ns per
trial-step, and the estimator's share (the kernel's ``cpu_estimator_s`` column over the CPU
time).  Point ``PYTHONPATH`` at another checkout to measure it side by side.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_equal_work import EQUAL_WORK, ROOT  # noqa: E402

import odad  # noqa: E402
from odad.campaign.registry import build_estimator  # noqa: E402
from odad.scenario import load_scenario  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, nargs="+", default=[1, 8, 128])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--config", default="mag-gyro-parallel", choices=sorted(EQUAL_WORK))
    args = ap.parse_args()
    f, ov = EQUAL_WORK[args.config]
    est = build_estimator(load_scenario(ROOT / f, ov))
    est.run(np.arange(2))
    print(f"# {Path(odad.__file__).parent}  {args.config}, 1 s steps, {est.n_steps} steps per trial")
    for B in args.trials:
        best, share = 0.0, float("nan")
        for _ in range(args.repeat):
            c0 = time.process_time()
            out = est.run(np.arange(B))
            c = time.process_time() - c0
            rate = B * est.n_steps / c
            if rate > best:
                best = rate
                share = float(out.runs["cpu_estimator_s"].sum()) / c
        print(f"B={B:4d}  {best:10,.0f} trial-steps per CPU s  {1e9 / best:7.0f} ns per trial-step  "
              f"estimator {share:.0%}", flush=True)


if __name__ == "__main__":
    main()
