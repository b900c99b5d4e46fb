"""Figure of the formation absolute-state filters (issue 10): both satellites' steady-state
accuracy per filter, CPU per trial-hour per filter, and the deputy-magnetometer fault case.

Campaigns: the bundled ``formation-*.yaml`` (the same seed: paired trials) and, for the fault, the
centralised and federated filters with a 20σ (2000 nT) bias jump on the deputy's magnetometer
inside the steady-state window.  Numbers are medians over the trials of the per-trial RMS;
``benchmarks/formation_gain.py`` gives the paired ratios with their intervals.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import Band, CampaignSpec, FigureReport, _run_all, register, spec

KINDS = ("standalone", "centralised", "federated", "two-step")
FULL = ["campaign.runs=20"]
#: the quick run: 4 trials, 3000 s, coupled from 1000 s, steady state from 1800 s
QUICK = ["campaign.runs=4", "duration={seconds: 3000}", "campaign.steady_state={from_s: 1800}"]
QUICK_COUPLE = ["filter.couple_after_s=1000"]
FAULT_AT_S = {False: 7000.0, True: 2200.0}


def _fault(quick: bool) -> str:
    return (f"faults=[{{kind: bias_jump, sensor: deputy.magnetometer, start_s: {FAULT_AT_S[quick]:g}, "
            "bias_nT: [2000, 0, 0]}]")


def formation_campaigns(quick: bool) -> dict[str, CampaignSpec]:
    base = QUICK if quick else FULL
    q = "-quick" if quick else ""
    out = {}
    for k in KINDS:
        extra = base + (QUICK_COUPLE if quick and k != "standalone" else [])
        out[k] = spec(f"formation-{k}.yaml", extra, tag=f"formation-{k}{q}")
    for k in ("centralised", "federated"):
        extra = base + (QUICK_COUPLE if quick else []) + [_fault(quick)]
        out[f"{k} fault"] = spec(f"formation-{k}.yaml", extra, tag=f"formation-{k}-fault{q}")
    return out


COLUMNS = {"chief position [km]": "chief_pos_rms_km", "deputy position [km]": "deputy_pos_rms_km",
           "chief attitude [deg]": "chief_att_rms_deg", "deputy attitude [deg]": "deputy_att_rms_deg",
           "chief gyro bias [deg/h]": "chief_bias_rms_deg_h",
           "deputy gyro bias [deg/h]": "deputy_bias_rms_deg_h"}

#: the bands (formation_figure), against what was measured -- full run (20 trials, 2 orbits, the
#: README's campaigns; the federated ones re-measured at the 0.99999 isolation default, the others
#: before it -- they do not depend on it): federated / centralised 1.00, centralised / standalone
#: at worst 0.88 (the chief's gyro bias), the fault case's chief attitude fault / fault-free 1.01
#: (federated) and 35 (centralised), every fault trial isolated to the end, no false isolation;
#: quick run (4 trials, 3000 s): 0.999, 1.32 (the chief's position: a 1200 s window after coupling
#: at 1000 s is too short -- reported, not enforced), 0.99, 9.8, all isolated, none falsely.  The
#: fault-free peak windowed NIS / bound: 0.991 (full: one trial of 20 came within 1 % of a false
#: isolation) and 0.92 (quick).  The
#: limits are the issue's (10 %, 20 %) or far from both measurements (degradation >= 2x).


def _med(r, col: str) -> float:
    ok = r.runs[~r.runs["diverged"]]
    return float(np.median(ok[col])) if len(ok) else float("nan")


def formation_bands(n: dict, quick: bool) -> list[Band]:
    """The formation figure's bands from its numbers (measured: see RECORDED)."""
    return [
        Band("worst federated / centralised (position, attitude, both)", n["fed/cen"], "<=", 1.10),
        Band("worst centralised / standalone over both satellites' metrics", n["cen/sa"], "<=", 1.0,
             required=not quick),
        Band("federated chief attitude, fault / fault-free", n["fed fault"], "<=", 1.2),
        # measured 35× (full) and 9.8× (quick): the band sits within 2× of it, so a filter that
        # stopped degrading (or degraded far less) trips it
        Band("centralised chief attitude, fault / fault-free (degrades)", n["cen fault"], ">=",
             5.0 if quick else 20.0),
        Band("fault trials whose deputy local is isolated within 30 s to the end", n["isolated"], ">=", 0.9),
        # stated before measuring: a window exceeds the bound at 1 - 0.99999 per update, ~10^4
        # coupled updates per local in 2 orbits -> <= 0.1 expected per local, <= 0.3 per trial.
        # The band: the peak windowed NIS / bound over the fault-free trials (< 1: no trial
        # isolated a local; n["false alarms"] is the fraction that did)
        Band("fault-free federated: peak windowed NIS / isolation bound", n["nis peak"], "<", 1.0),
        Band("diverged trials (all campaigns)", float(n["diverged"]), "<=", 0.0),
    ]


#: the measured numbers (odad figures --only formation [--quick] --check; formation.numbers.json)
RECORDED = {
    False: {"fed/cen": 1.001, "cen/sa": 0.84, "fed fault": 1.01, "cen fault": 35.0, "isolated": 1.0,
            "false alarms": 0.0, "nis peak": 0.991, "diverged": 0},
    True: {"fed/cen": 0.999, "cen/sa": 1.32, "fed fault": 0.99, "cen fault": 9.8, "isolated": 1.0,
           "false alarms": 0.0, "nis peak": 0.92, "diverged": 0},
}


@register("formation", "Formation absolute orbit and attitude: accuracy, CPU and a deputy "
          "magnetometer fault per filter", formation_campaigns,
          bands=formation_bands, recorded=RECORDED)
def formation_figure(out: Path, quick: bool, jobs: int | None) -> FigureReport:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from odad.scenario import load_scenario

    res = _run_all(formation_campaigns(quick), out, jobs)
    med = {k: {c: _med(r, col) for c, col in COLUMNS.items()} for k, r in res.items()}
    cpu = {}
    for k, r in res.items():
        hours = load_scenario(r.out_dir / "scenario.resolved.yaml").duration_s() / 3600.0
        cpu[k] = float(r.runs["cpu_share_s"].mean() / hours)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    ax = axes[0]
    names = list(COLUMNS)
    w = 0.2
    for i, k in enumerate(KINDS):
        base = np.array([med["standalone"][c] for c in names])
        ax.bar(np.arange(len(names)) + (i - 1.5) * w, [med[k][c] for c in names] / base, w, label=k)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(names)), [n.replace(" [", "\n[") for n in names], fontsize=7)
    ax.set_ylabel("median steady-state RMS / standalone's")
    ax.legend(fontsize=8)
    ax.set_title("accuracy of both satellites", fontsize=9)
    ax = axes[1]
    ax.bar(KINDS, [cpu[k] for k in KINDS], color="tab:green")
    ax.set_ylabel("CPU s per trial-hour (numpy path, truth included)")
    ax.set_title("cost (measured, shared machine)", fontsize=9)
    ax = axes[2]
    for k, c in (("centralised", "tab:red"), ("federated", "tab:blue")):
        ts0, ts1 = res[k].timeseries, res[f"{k} fault"].timeseries
        ax.plot(ts0["t_s"], ts0["chief_att_err_rms_deg"], color=c, lw=0.8, ls="--", label=f"{k}, no fault")
        ax.plot(ts1["t_s"], ts1["chief_att_err_rms_deg"], color=c, lw=1.2, label=f"{k}, deputy fault")
    ax.axvline(FAULT_AT_S[quick], color="k", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("chief attitude error, RMS over trials [deg]")
    ax.set_title(f"2000 nT bias on the deputy's magnetometer at {FAULT_AT_S[quick]:g} s", fontsize=9)
    ax.legend(fontsize=7)
    n = len(res["standalone"].runs)
    fig.suptitle(f"formation absolute state, 20 m, {n} paired trials", fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    image = out / "formation.png"
    fig.savefig(image, dpi=110)
    plt.close(fig)

    fed_cen = max(med["federated"][c] / med["centralised"][c] for c in names[:4])
    cen_sa = max(med["centralised"][c] / med["standalone"][c] for c in names)
    fed_fault = med["federated fault"]["chief attitude [deg]"] / med["federated"]["chief attitude [deg]"]
    cen_fault = med["centralised fault"]["chief attitude [deg]"] / med["centralised"]["chief attitude [deg]"]
    iso = res["federated fault"].runs
    remaining = load_scenario(res["federated fault"].out_dir / "scenario.resolved.yaml").duration_s() \
        - FAULT_AT_S[quick]
    isolated = float(np.mean(iso["isolated_s"] >= remaining - 30.0))
    false_alarms = float(np.mean(res["federated"].runs["isolated_member"] != ""))
    nis_peak = float(res["federated"].runs["isolation_peak"].max())
    diverged = sum(int(r.runs["diverged"].sum()) for r in res.values())  # a count
    return FigureReport(image, [], {"median": med, "cpu_s_per_trial_h": cpu, "fed/cen": fed_cen,
                                    "cen/sa": cen_sa, "fed fault": fed_fault, "cen fault": cen_fault,
                                    "isolated": isolated, "false alarms": false_alarms, "nis peak": nis_peak,
                                    "diverged": diverged})
