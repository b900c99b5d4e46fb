"""Trial-steps per second of every bundled family at a few batch sizes, in one process.

    python benchmarks/speed_matrix.py                      # this checkout
    python benchmarks/speed_matrix.py --against /tmp/old   # and another checkout, interleaved
    python benchmarks/speed_matrix.py --only relnav-ukf.yaml --against /tmp/old   # one family

A trial-step is one filter step of one trial at the scenario's own ``step_s`` (given beside each
rate: 1 s for orbit determination and relative navigation, 0.1 s for the magnetometer + gyro
filters), on the CPU time of the process.  Each configuration runs ``--repeats`` times, the best
rate kept (the machine is shared);
with ``--against`` the two checkouts alternate configuration by configuration (each in a fresh
subprocess with its own ``PYTHONPATH``), so that both see the same machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CASES = [  # (scenario, seconds simulated per trial, extra overrides)
    ("mag-od-ekf.yaml", 600, ""),
    ("mag-od-ukf.yaml", 600, ""),
    ("mag-gyro-parallel.yaml", 60, ""),
    ("mag-gyro-parallel-ukf.yaml", 60, ""),
    ("mag-gyro-hybrid.yaml", 60, "filter.batch_init=null"),
    ("relnav-ukf.yaml", 120, ""),
    ("relnav-ekf.yaml", 120, ""),
]
BATCHES = (1, 20, 100)

_CHILD = r"""
import json, sys, time
import numpy as np
from pathlib import Path
root, name = Path(sys.argv[1]), sys.argv[2]
secs, B, reps = float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
extra = [o for o in sys.argv[6:] if o]
from odad.scenario import load_scenario
try:
    from odad.campaign.registry import build_estimator
except ImportError:
    from odad.campaign.build import build_estimator
ov = [f"duration={{seconds: {secs}}}", f"campaign.steady_state={{from_s: {secs / 2}}}",
      "initial_error.position_km=20", "initial_error.velocity_m_s=20"]
s = load_scenario(root / "scenarios" / name,
                  ov + extra + (["initial_error.attitude_deg=10"] if "gyro" in name else []))
est = build_estimator(s)
best = 0.0
for _ in range(reps):
    t0 = time.process_time()  # CPU time of this process: less sensitive to the machine's load
    est.run(np.arange(B))
    best = max(best, B * est.n_steps / (time.process_time() - t0))
print(json.dumps({"rate": best, "step_s": s.step_s}))
"""


def measure(checkout: Path, name: str, secs: float, B: int, reps: int, extra: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    args = [sys.executable, "-c", _CHILD, str(checkout), name, str(secs), str(B), str(reps), extra]
    out = subprocess.run(args, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against", type=Path, help="another checkout to time alongside this one")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", action="append", metavar="SCENARIO",
                    help="time only this scenario file (repeatable), e.g. relnav-ukf.yaml")
    args = ap.parse_args()
    here = Path(__file__).resolve().parents[1]
    sides = [("this", here)] + ([("other", args.against.resolve())] if args.against else [])
    head = f"{'scenario':28s} {'step':>5s} {'B':>4s} " + " ".join(f"{n:>14s}" for n, _ in sides)
    print(head + ("   this/other" if args.against else ""))
    for name, secs, extra in CASES:
        if args.only and name not in args.only:
            continue
        for B in BATCHES:
            rates = [measure(p, name, secs, B, args.repeats, extra) for _, p in sides]
            row = f"{name:28s} {rates[0]['step_s']:4g}s {B:4d} "
            row += " ".join(f"{r['rate']:14,.0f}" for r in rates)
            if args.against:
                row += f"   {rates[0]['rate'] / rates[1]['rate']:10.2f}"
            print(row, flush=True)


if __name__ == "__main__":
    main()
