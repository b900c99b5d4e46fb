"""Figure of the chief-first filter (issue 11, the deputy's magnetometer fails): the deputy's
absolute position and attitude with its magnetometer failed from t = 0, for both sigma-point sets,
against the healthy centralised filter (no fault), the CPU per step of both sets, and (full run)
a failure mid-run.

Campaigns: ``formation-chief-first.yaml`` (failure from t = 0) with ``filter.sigma_points``
``symmetric`` and ``spherical-simplex``, and ``formation-centralised.yaml`` unchanged — the same
seed, geometry and sensors: paired trials; the centralised campaign is the formation figure's
(the same overrides and tag: run once).  Numbers are medians over the trials of the per-trial
steady-state RMS.

Expected, written before the campaigns were run
-----------------------------------------------
- **Position.** The camera gives the baseline to ~1 cm, so with no magnetometer of its own the
  deputy's absolute position error is the chief's: the chief's standalone filter's (README,
  issue 10: 2.47 km median) against the centralised filter's deputy (1.78 km), a ratio ≈ 1.4 —
  inside the issue's 2×.
- **Attitude.** The deputy's attitude is the chief's (standalone, 0.129°) composed with the
  relative attitude the camera and the gyros give (0.05–0.1°, filtered): ≈ √(0.129² + 0.07²) ≈
  0.15° against the centralised deputy's 0.069°, a ratio ≈ 2.1 — at or just past the issue's 2×:
  the healthy centralised deputy averages two magnetometers, the chief-first deputy has none.
- **Sigma-point sets.** Both sets match the first two moments exactly; the models are close to
  linear over one 1 s step and over the sigma-point spread (cm baselines, sub-degree attitudes
  after coupling), so the two sets should agree to well under 1 % (the issue: within 5 %).
- **CPU.** The sigma-point part of a step is proportional to the number of points, 26 / 49 = 0.53
  for n = 24; but a step also runs the chief's and the standalone deputy's MEKFs, the truth, the
  sensors, and numpy calls whose cost does not grow with the points at a batch of a few trials;
  expected: the whole step's ratio ≈ 0.8–0.9 (``benchmarks/chief_first_cpu.py`` splits it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .formation import FULL, QUICK, QUICK_COUPLE
from .registry import Band, CampaignSpec, FigureReport, _run_all, register, spec

SETS = ("symmetric", "spherical-simplex")
#: the full run's mid-run failure (inside the steady-state window, the last orbit)
MID_FAULT_S = 7000.0
#: n = 24 (the deputy's 12 states and the chief's 12 consider states)
N_STATES = 24


def chief_first_campaigns(quick: bool) -> dict[str, CampaignSpec]:
    base = QUICK + QUICK_COUPLE if quick else FULL
    q = "-quick" if quick else ""
    out = {"centralised": spec("formation-centralised.yaml", base, tag=f"formation-centralised{q}")}
    for s in SETS:
        out[s] = spec("formation-chief-first.yaml", [*base, f"filter.sigma_points={s}"],
                      tag=f"formation-chief-first-{s}{q}")
    if not quick:
        fault = f"faults=[{{kind: failure, sensor: deputy.magnetometer, start_s: {MID_FAULT_S:g}}}]"
        out["mid-run"] = spec("formation-chief-first.yaml", [*base, fault], tag="formation-chief-first-mid")
    return out


def _med(r, col: str) -> float:
    ok = r.runs[~r.runs["diverged"]]
    return float(np.median(ok[col])) if len(ok) else float("nan")


def chief_first_bands(n: dict, quick: bool) -> list[Band]:
    """The chief-first figure's bands from its numbers (see RECORDED)."""
    m = n["median"]
    cen, sym, smp = m["centralised"], m["symmetric"], m["spherical-simplex"]
    out = []
    for key, what in (("deputy_pos_km", "position"), ("deputy_att_deg", "attitude")):
        ratio = sym[key] / cen[key]
        out.append(Band(f"deputy {what}, magnetometer failed / healthy centralised", ratio, "<=",
                        (QUICK_LIMIT if quick else FULL_LIMIT)[key], required=key not in TARGETS))
    for key, what in (("deputy_pos_km", "position"), ("deputy_att_deg", "attitude"),
                      ("rel_rho_m", "relative position (camera axes: the deputy filter's own part)")):
        r = smp[key] / sym[key]
        out.append(Band(f"spherical-simplex / symmetric deputy {what}", r, "<=", 1.05))
        out.append(Band(f"spherical-simplex / symmetric deputy {what} (not better by > 5 %)", r, ">=", 0.95))
    cpu = n["cpu_ms_per_step"]
    out.append(Band("CPU per step, spherical-simplex / symmetric (expected (n+2)/(2n+1) of the "
                    "sigma-point part only)", cpu["spherical-simplex"] / cpu["symmetric"], "<=",
                    (N_STATES + 2) / (2 * N_STATES + 1) * 1.1, required=False))
    out.append(Band("trials switched at the failure's first sample", n["switched"], ">=", 1.0))
    out.append(Band("diverged trials (all campaigns)", float(n["diverged"]), "<=", 0.0))
    return out


#: the issue's goals not met on the full run: shown as targets (none: both met, see RECORDED)
TARGETS: tuple[str, ...] = ()
#: deputy RMS with its magnetometer failed / the healthy centralised deputy's: the issue's 2× on
#: the full run (measured 1.39 position, 1.39 attitude); on the quick run (3000 s, coupled at
#: 1000 s, a 1200 s window: far from steady state) the chief-first deputy's position happened to
#: be better than the centralised one's (0.76) -- its limit sits 1.6× above that so that a 2×
#: regression trips it; attitude measured 1.15 against the 2×
FULL_LIMIT = {"deputy_pos_km": 2.0, "deputy_att_deg": 2.0}
QUICK_LIMIT = {"deputy_pos_km": 1.2, "deputy_att_deg": 2.0}

#: the measured numbers (odad figures --only chief-first [--quick] --check; chief-first.numbers.json):
#: full 20 trials, 2 orbits at 1 s, steady state the last orbit; quick 4 trials, 3000 s, coupled at
#: 1000 s, steady state from 1800 s.  CPU per step: the campaigns' cpu_share_s on a loaded shared
#: machine (±20 %; benchmarks/chief_first_cpu.py splits a step), not a band
RECORDED = {
    False: {"median": {
        "centralised": {"deputy_pos_km": 1.783, "deputy_att_deg": 0.06875, "rel_rho_m": 0.00953},
        "symmetric": {"deputy_pos_km": 2.474, "deputy_att_deg": 0.09558, "rel_rho_m": 0.00971},
        "spherical-simplex": {"deputy_pos_km": 2.474, "deputy_att_deg": 0.0956, "rel_rho_m": 0.0097},
        "mid-run": {"deputy_pos_km": 2.474, "deputy_att_deg": 0.08878, "rel_rho_m": 0.00947}},
        "cpu_ms_per_step": {"centralised": 0.70, "symmetric": 0.82, "spherical-simplex": 0.84,
                            "mid-run": 1.14},
        "switched": 1.0, "diverged": 0},
    True: {"median": {
        "centralised": {"deputy_pos_km": 15.78, "deputy_att_deg": 0.2874, "rel_rho_m": 0.01097},
        "symmetric": {"deputy_pos_km": 11.93, "deputy_att_deg": 0.3307, "rel_rho_m": 0.01293},
        "spherical-simplex": {"deputy_pos_km": 11.93, "deputy_att_deg": 0.3305, "rel_rho_m": 0.01304}},
        "cpu_ms_per_step": {"centralised": 1.26, "symmetric": 1.38, "spherical-simplex": 1.24},
        "switched": 1.0, "diverged": 0},
}


@register("chief-first", "The deputy's magnetometer fails: chief-first unscented deputy filter on two "
          "sigma-point sets against the healthy centralised filter", chief_first_campaigns,
          bands=chief_first_bands, recorded=RECORDED)
def chief_first_figure(out: Path, quick: bool, jobs: int | None) -> FigureReport:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from odad.scenario import load_scenario

    res = _run_all(chief_first_campaigns(quick), out, jobs)
    cols = {"deputy_pos_km": "deputy_pos_rms_km", "deputy_att_deg": "deputy_att_rms_deg",
            "chief_pos_km": "chief_pos_rms_km", "chief_att_deg": "chief_att_rms_deg",
            "rel_rho_m": "rel_rho_rms_m", "rel_att_deg": "rel_att_rms_deg", "nees": "nees_mean",
            "deputy_nees": "deputy_nees_mean"}
    med = {k: {c: _med(r, col) for c, col in cols.items()} for k, r in res.items()}
    cpu, switched = {}, []
    for k, r in res.items():
        s = load_scenario(r.out_dir / "scenario.resolved.yaml")
        cpu[k] = float(r.runs["cpu_share_s"].mean() / (s.duration_s() / s.step_s) * 1e3)
        if k != "centralised":  # the switch at the failure's first sample (step 1 at the earliest)
            fault_s = MID_FAULT_S if k == "mid-run" else 0.0
            first = max(np.ceil(fault_s / s.step_s - 1e-9), 1.0) * s.step_s
            switched.append(np.isclose(r.runs["switch_t_s"].to_numpy(dtype=float), first))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    styles = {"centralised": ("k", "-", "centralised, healthy"),
              "symmetric": ("tab:red", "-", "chief-first, symmetric (49 points)"),
              "spherical-simplex": ("tab:blue", "--", "chief-first, spherical simplex (26 points)"),
              "mid-run": ("tab:green", "-", f"chief-first, failure at {MID_FAULT_S:g} s")}
    for ax, col, label in ((axes[0], "deputy_pos_err_rms_km", "deputy position error, RMS [km]"),
                           (axes[1], "deputy_att_err_rms_deg", "deputy attitude error, RMS [deg]")):
        for k, r in res.items():
            c, ls, lab = styles[k]
            ax.plot(r.timeseries["t_s"], r.timeseries[col], color=c, ls=ls, lw=1.0, label=lab)
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    axes[0].set_title("deputy magnetometer failed from t = 0 (the baseline from the camera)", fontsize=9)
    axes[1].set_title("deputy attitude: the chief's through the camera", fontsize=9)
    ax = axes[2]
    names = ["centralised", *SETS]
    ax.bar(names, [cpu[k] for k in names], color=["0.5", "tab:red", "tab:blue"])
    ax.set_ylabel("CPU ms per step of a trial (numpy path, truth included)")
    ratio = cpu["spherical-simplex"] / cpu["symmetric"]
    ax.set_title(f"cost: simplex / symmetric = {ratio:.2f} (points 26/49 = 0.53)", fontsize=9)
    n = len(res["symmetric"].runs)
    fig.suptitle(f"chief-first deputy estimation, 20 m, {n} paired trials", fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    image = out / "chief-first.png"
    fig.savefig(image, dpi=110)
    plt.close(fig)

    diverged = sum(int(r.runs["diverged"].sum()) for r in res.values())  # a count
    return FigureReport(image, [], {"median": med, "cpu_ms_per_step": cpu,
                                    "switched": float(np.mean(np.concatenate(switched))),
                                    "diverged": diverged})
