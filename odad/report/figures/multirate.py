"""Figure of the multi-rate integrated filter (M8): accuracy and CPU against the long period.

The unified filter is the multi-rate filter at a long period of one magnetometer period (1 s):
the parallel filter bit for bit (``tests/test_multirate.py``).  Every long period runs in the
compiled parallel MEKF kernel (its Schmidt short steps included), so the CPU compares like with
like; the CPU is shown twice: ``cpu_share_s`` (truth, sensors and estimator) and
``cpu_estimator_s`` (the estimator alone, timed inside the kernel).  ``benchmarks/
bench_multirate.py`` prints the same campaigns as a table, with the parallel kind beside them
(``--numpy``: all on the numpy path).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import Band, CampaignSpec, FigureReport, _run_all, register, spec

#: long periods [s] of the full figure and of the quick (CI) one; the first is the unified filter
LONG_PERIODS_S = (1, 10, 30, 60, 300)
QUICK_LONG_PERIODS_S = (1, 60, 300)
#: the steady-state comparison: the small initial errors of the parallel filter's steady-state
#: figure (from the file's 100 km / 100 m/s / 30° the parallel filter itself does not converge
#: in a third of the trials: ``large_errors`` runs that case, for the benchmark's second table)
SMALL_ERRORS = ["initial_error.position_km=20", "initial_error.velocity_m_s=20",
                "initial_error.attitude_deg=10"]
#: the quick run: 6 trials, 40 min — about 10 s of CPU per campaign on the numpy path
QUICK = ["campaign.runs=6", "duration={seconds: 2400}", "campaign.steady_state={from_s: 1200}"]


def multirate_campaigns(quick: bool, large_errors: bool = False) -> dict[str, CampaignSpec]:
    """``mag-gyro-parallel.yaml`` (20 trials, 6 orbits; small initial errors unless
    ``large_errors``) with the multi-rate filter at each long period."""
    periods = QUICK_LONG_PERIODS_S if quick else LONG_PERIODS_S
    extra = ([] if large_errors else SMALL_ERRORS) + (QUICK if quick else ["campaign.runs=20"])
    suffix = ("" if large_errors else "-steady") + ("-quick" if quick else "")
    return {
        f"{p} s": spec("mag-gyro-parallel.yaml", [f"filter={{kind: multirate, long_period_s: {p}}}", *extra],
                       tag=f"multirate-{p}s{suffix}")
        for p in periods
    }


def summary(r) -> dict[str, float]:
    """One campaign's numbers: medians over the trials that did not diverge of the per-trial
    steady-state position [km] and attitude [deg] RMS and of the mean NEES; CPU seconds per
    trial-hour, total (runs.parquet ``cpu_share_s``: truth, sensors, estimator) and the estimator's
    alone (``cpu_estimator_s``; NaN for a campaign that predates it), over the simulated hours;
    diverged trials."""
    from odad.scenario import load_scenario

    runs = r.runs
    ok = runs[~runs["diverged"]]
    hours = load_scenario(r.out_dir / "scenario.resolved.yaml").duration_s() / 3600.0

    def med(c):
        return float(np.median(ok[c])) if len(ok) else float("nan")

    est = runs["cpu_estimator_s"] if "cpu_estimator_s" in runs else np.full(len(runs), np.nan)
    return {"pos_km": med("pos_rms_km"), "att_deg": med("att_rms_deg"), "nees": med("nees_mean"),
            "cpu_s_per_h": float(runs["cpu_share_s"].mean() / hours),
            "cpu_est_s_per_h": float(np.mean(est) / hours), "diverged": int(runs["diverged"].sum()),
            "trials": len(runs)}


#: what was measured (``benchmarks/bench_multirate.py``, 20 trials, compiled path; the quick runs by
#: ``odad figures --quick --only multirate``), per long period: the ratios to the unified filter
#: of the median position and attitude RMS.  The bands sit at these plus ``RMS_MARGIN`` (the
#: accuracy is deterministic per seed, the same on both paths to ~1e-13; the margin covers other
#: machines' rounding and a change of the trials' data).  CPU ratios are measurements of a shared
#: 2-core machine: total and estimator-only CPU / unified must stay below ``CPU_LIMIT`` and
#: ``EST_CPU_LIMIT`` (the multi-rate filter no dearer than the unified one, within that noise; the
#: quick CI run, whose campaigns share the cores, only reports them).
MEASURED = {
    False: {10: (2.33, 1.04), 30: (3.40, 1.11), 60: (3.93, 1.16), 300: (6.23, 1.31)},
    True: {60: (1.45, 1.01), 300: (1.69, 1.14)},
}
RMS_MARGIN = 0.10
# Measured 0.95–1.00 in the fourth session (campaigns and best of 3).  Since the fifth session's
# kernel work a 20-trial campaign takes ≈ 6 CPU s instead of ≈ 20, and this VM's speed drifts by up
# to 35 % between consecutive campaigns: two runs of ``benchmarks/bench_multirate.py`` on the
# quiet machine gave campaign ratios 0.95–1.30 (total) and 0.95–1.35 (estimator) — the parallel
# kind against the bit-identical multi-rate 1 s filter included — and best-of-3 ratios 0.92–1.45.
# Hence 1.5: the multi-rate filter no dearer than the unified one beyond that noise; a doubling
# of its cost still trips it.
CPU_LIMIT = EST_CPU_LIMIT = 1.5
#: the issue's goal (a target, not met): some long period within 20 % of the unified filter's
#: position and attitude RMS at >= 3x less CPU
GOAL_RMS, GOAL_CPU = 1.2, 1 / 3
CPU_KEYS = ("cpu_s_per_h", "cpu_est_s_per_h")


def _ratios(nums: dict) -> dict:
    """Per long period (the keys of ``nums``, the first the unified filter): (position, attitude,
    total CPU, estimator CPU) over the unified filter's."""
    ref = nums[next(iter(nums))]
    return {p: tuple(n[c] / ref[c] for c in ("pos_km", "att_deg", *CPU_KEYS)) for p, n in nums.items()}


def multirate_bands(n: dict, quick: bool) -> list[Band]:
    nums = n["summary"]
    ratio = _ratios(nums)
    first = next(iter(nums))
    ref = nums[first]
    bands = []
    for p, (pos, att) in MEASURED[quick].items():
        rp, ra, rc, re = ratio[str(p)]
        bands += [
            Band(f"{p} s: position RMS / unified", rp, "<=", round(pos * (1 + RMS_MARGIN), 2)),
            Band(f"{p} s: attitude RMS / unified", ra, "<=", round(att * (1 + RMS_MARGIN), 2)),
            Band(f"{p} s: CPU / unified (total)", rc, "<=", CPU_LIMIT, required=not quick),
            Band(f"{p} s: CPU / unified (estimator only)", re, "<=", EST_CPU_LIMIT, required=not quick),
            Band(f"{p} s: diverged trials", float(nums[str(p)]["diverged"]), "<=", float(ref["diverged"])),
        ]
    # the method's goal: some long period within 20 % of the unified RMS at >= 3x less CPU
    longs = [r for p, r in ratio.items() if p != first]
    best = min((max(r[0], r[1]) for r in longs if r[3] <= GOAL_CPU), default=float("nan"))
    bands += [
        Band("lowest estimator CPU / unified over the long periods", min(r[3] for r in longs), "<=", GOAL_CPU,
             required=False),
        Band("lowest total CPU / unified over the long periods", min(r[2] for r in longs), "<=", GOAL_CPU,
             required=False),
        Band("worst RMS ratio of a long period at >= 3x less estimator CPU", best, "<=", GOAL_RMS,
             required=False),
    ]
    return bands


#: the full run's summary as measured (``benchmarks/bench_multirate.py``, compiled path, 20 trials,
#: one job on the shared 2-core machine: README)
_FULL = {  # CPU columns: the fifth session's first run (the fourth's were ≈ 3.4× dearer)
    "1": (1.170, 0.1315, 19.39, 0.031, 0.020),
    "10": (2.723, 0.1373, 12.83, 0.030, 0.019),
    "30": (3.982, 0.1461, 13.87, 0.037, 0.024),
    "60": (4.595, 0.1522, 13.63, 0.037, 0.025),
    "300": (7.286, 0.1723, 11.67, 0.037, 0.024),
}


#: the quick run's (``odad figures --quick --only multirate``, multirate.numbers.json; its total CPU
#: includes each campaign process's loading of the compiled kernels, hence only reported)
QUICK_MEASURED = {
    "1": (13.40, 0.4250, 20.97, 0.1490, 0.0779),
    "60": (19.50, 0.4273, 15.68, 0.1455, 0.0751),
    "300": (22.64, 0.4855, 14.24, 0.1183, 0.0739),
}


def _summary(rows: dict, trials: int) -> dict:
    keys = ("pos_km", "att_deg", "nees", *CPU_KEYS)
    return {"summary": {p: {**dict(zip(keys, v, strict=True)), "diverged": 0, "trials": trials}
                        for p, v in rows.items()}}


#: the quick run (odad figures --quick, multirate.numbers.json) and the full run's ratios
MULTIRATE_RECORDED = {
    False: _summary(_FULL, 20),
    True: _summary(QUICK_MEASURED, 6),
}


@register("multirate", "Multi-rate Schmidt-EKF vs the unified filter: RMS and CPU vs long period",
          multirate_campaigns, bands=multirate_bands, recorded=MULTIRATE_RECORDED)
def multirate_figure(out: Path, quick: bool, jobs: int | None) -> FigureReport:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = _run_all(multirate_campaigns(quick), out, jobs)
    periods = QUICK_LONG_PERIODS_S if quick else LONG_PERIODS_S
    nums = {p: summary(res[f"{p} s"]) for p in periods}
    ref = nums[periods[0]]
    ratio = {p: r for p, r in zip(periods, _ratios(nums).values(), strict=True)}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    x = np.array(periods, dtype=float)
    ax = axes[0]
    ax.plot(x, [ratio[p][0] for p in periods], "o-", color="tab:blue", label="position RMS")
    ax.plot(x, [ratio[p][1] for p in periods], "s-", color="tab:red", label="attitude RMS")
    ax.axhline(GOAL_RMS, color="k", ls=":", lw=1, label="goal: within 20 %")
    ax.set_xscale("log")
    ax.set_xlabel("long period [s]  (1 s = the unified filter at every magnetometer sample)")
    ax.set_ylabel("median steady-state RMS / unified filter's")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax = axes[1]
    for key, label, color in (("cpu_s_per_h", "total (truth + sensors + estimator)", "tab:green"),
                              ("cpu_est_s_per_h", "estimator only", "tab:purple")):
        ax.plot(x, [nums[p][key] for p in periods], "o-", color=color, label=f"multi-rate, {label}")
        ax.axhline(ref[key], color=color, ls="--", lw=1)
        ax.axhline(ref[key] * GOAL_CPU, color=color, ls=":", lw=1)
    ax.plot([], [], "k--", lw=1, label="unified filter (long period 1 s)")
    ax.plot([], [], "k:", lw=1, label="goal (not met): 3× less CPU than unified")
    ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("long period [s]")
    ax.set_ylabel("CPU s per trial-hour (compiled kernel)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.suptitle(
        f"multi-rate Schmidt-EKF on mag-gyro-parallel, {ref['trials']} trials: diverged "
        + ", ".join(f"{p} s: {nums[p]['diverged']}" for p in periods), fontsize=9)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    image = out / "multirate.png"
    fig.savefig(image, dpi=110)
    plt.close(fig)
    return FigureReport(image, [], {"summary": {str(p): v for p, v in nums.items()}})
