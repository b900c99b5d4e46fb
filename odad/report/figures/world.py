"""Figures of the world that is not ideal (issue 13): how magnetometer-only OD and the parallel
magnetometer + gyro filter degrade with a residual magnetometer bias (with and without the
filter's bias states, ``filter.mag_bias``), with the external (ring-current) field of a quiet,
a moderate and a storm day, and with the crustal field."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import Band, CampaignSpec, FigureReport, _run_all, register, spec

BIASES_NT = (0, 30, 100, 300)
QUICK_BIASES_NT = (0, 100)
#: Dst of the three field levels [nT] (Langel & Estes 1985 ring current: 26 / 52 / 151 nT RMS at 700 km)
DST_NT = {"quiet": -10, "moderate": -50, "storm": -200}
STATES = "filter.mag_bias={sigma_nT: 300}"
FAMILIES = {
    # magnetometer-only OD: the bundled scenario (6 orbits, 1 s steps); quick: 3 orbits, 8 trials
    "od": (
        "mag-od-ekf.yaml",
        [],
        ["campaign.runs=8", "duration={orbits: 3}", "campaign.steady_state={last_orbits: 1}"],
    ),
    # the parallel filter from the steady figure's small initial errors, at 1 s steps (the gyro at
    # 1 Hz: the bias states run on the numpy path, ~10x cheaper than at 0.1 s); quick: 2 orbits
    "par": (
        "mag-gyro-parallel.yaml",
        [
            "initial_error.position_km=20",
            "initial_error.velocity_m_s=20",
            "initial_error.attitude_deg=10",
            "step_s=1.0",
            "sensors.gyro.rate_hz=1.0",
            "campaign.output_step_s=30",
        ],
        ["campaign.runs=8", "duration={orbits: 2}", "campaign.steady_state={last_orbits: 1}"],
    ),
}
FULL_EXTRA = {
    "od": ["campaign.runs=16"],
    "par": ["campaign.runs=16", "duration={orbits: 4}", "campaign.steady_state={last_orbits: 2}"],
}


def _bias(b: int) -> str:
    return f"sensors.magnetometer.bias_nT=[{b}, {-b}, {b}]"


def _sensitivity_campaigns(quick: bool) -> dict[str, CampaignSpec]:
    out = {}
    for fam, (file, base, quick_extra) in FAMILIES.items():
        base = [*base, *(quick_extra if quick else FULL_EXTRA[fam])]
        for b in QUICK_BIASES_NT if quick else BIASES_NT:
            out[f"{fam}-b{b}-off"] = spec(file, [*base, _bias(b)], tag=f"world-{fam}-b{b}-off")
            if b or not quick:
                out[f"{fam}-b{b}-on"] = spec(file, [*base, _bias(b), STATES], tag=f"world-{fam}-b{b}-on")
        if not quick:
            for level, dst in DST_NT.items():
                out[f"{fam}-{level}"] = spec(
                    file, [*base, f"truth.external_field={{dst_nT: {dst}}}"], tag=f"world-{fam}-{level}"
                )
            out[f"{fam}-crust"] = spec(file, [*base, "truth.crustal_field={}"], tag=f"world-{fam}-crust")
    return out


def _sensitivity_bands(n: dict, quick: bool) -> list[Band]:
    bands = []
    for fam, label in (("od", "mag-OD"), ("par", "parallel")):
        f = n[fam]
        free = f["bias"]["b0"]["off"]
        with_states = f["bias"]["b100"]["on"] / free
        without = f["bias"]["b100"]["off"] / free
        lim = SENSITIVITY_LIMITS[quick][fam]
        bands += [
            # the goal: 100 nT of bias costs <= 1.5x the bias-free accuracy with bias states
            Band(
                f"{label}: 100 nT bias, bias states / bias-free position RMS",
                with_states,
                "<=",
                1.5,
                required=lim["with_states_goal_met"],
            ),
            Band(
                f"{label}: 100 nT bias, bias states / bias-free position RMS (regression)",
                with_states,
                "<=",
                lim["with_states"],
            ),
            Band(
                f"{label}: 100 nT bias, no bias states / bias-free position RMS",
                without,
                ">=",
                lim["without"],
            ),
            Band(f"{label}: bias-free median position RMS [km]", free, "<=", lim["free_km"]),
            Band(f"{label}: diverged trials", float(f["diverged"]), "==", 0),
        ]
    return bands


#: band limits from the measurements (SENSITIVITY_RECORDED), with their margins: the ratio with
#: bias states ≤ measured × 1.25 (the issue's ≤ 1.5 is a band where it is met, else a target);
#: the ratio without them ≥ measured / 1.5 (a 2× smaller effect trips it: the bias must still be
#: shown to be tens of times worse); the bias-free RMS ≤ measured × 1.25
SENSITIVITY_LIMITS = {
    # full, measured: mag-OD 1.29 / 38.2 / 1.081 km (16 trials × 6 orbits), parallel 1.29 / 14.9 /
    # 1.741 km (16 × 4 orbits at 1 s steps); expected before: mag-OD 1.39 / 1.08 = 1.29× (README)
    False: {
        "od": {"with_states_goal_met": True, "with_states": 1.6, "without": 25.0, "free_km": 1.35},
        "par": {"with_states_goal_met": True, "with_states": 1.6, "without": 9.9, "free_km": 2.2},
    },
    # quick, measured: mag-OD 1.70 / 39.5 / 1.385 km, parallel 1.29 / 14.5 / 3.27 km (8 trials,
    # 3 and 2 orbits: mag-OD's bias states have not settled in 3 orbits — the goal is a target there)
    True: {
        "od": {"with_states_goal_met": False, "with_states": 2.1, "without": 26.0, "free_km": 1.75},
        "par": {"with_states_goal_met": True, "with_states": 1.6, "without": 9.5, "free_km": 4.1},
    },
}

#: what was measured (odad figures writes world-sensitivity.numbers.json): the full run (make figures:
#: mag-OD 16 trials × 6 orbits, parallel 16 × 4 orbits) and the quick one (CI: 8 trials, 3 / 2 orbits)
SENSITIVITY_RECORDED = {
    False: {
        "od": {
            "bias": {
                "b0": {"off": 1.0813, "on": 1.4112},
                "b100": {"off": 41.247, "on": 1.3917},
                "b30": {"off": 11.251, "on": 1.4074},
                "b300": {"off": 216.7, "on": 1.3575},
            },
            "diverged": 0,
            "field": {"crust": 1.0987, "moderate": 8.9553, "quiet": 4.4276, "storm": 30.087},
            "trials": 16,
        },
        "par": {
            "att_deg": {
                "b0-off": 0.11924,
                "b0-on": 0.12642,
                "b100-off": 0.63713,
                "b100-on": 0.12601,
                "b30-off": 0.21741,
                "b30-on": 0.12629,
                "b300-off": 1.8586,
                "b300-on": 0.12547,
                "crust": 0.11891,
                "moderate": 0.27805,
                "quiet": 0.18045,
                "storm": 0.66342,
            },
            "bias": {
                "b0": {"off": 1.7408, "on": 2.2365},
                "b100": {"off": 26.016, "on": 2.2385},
                "b30": {"off": 7.4668, "on": 2.2327},
                "b300": {"off": 89.627, "on": 2.2173},
            },
            "diverged": 0,
            "field": {"crust": 1.7556, "moderate": 18.201, "quiet": 9.7344, "storm": 47.811},
            "trials": 16,
        },
    },
    True: {
        "od": {
            "bias": {"b0": {"off": 1.3846}, "b100": {"off": 54.682, "on": 2.3558}},
            "diverged": 0,
            "trials": 8,
        },
        "par": {
            "bias": {"b0": {"off": 3.2663}, "b100": {"off": 47.363, "on": 4.2109}},
            "diverged": 0,
            "trials": 8,
            "att_deg": {"b0-off": 0.12288, "b100-off": 0.75691, "b100-on": 0.12514},
        },
    },
}


def _median_ok(r, col: str) -> float:
    ok = r.runs[~r.runs["diverged"]]
    return float(np.median(ok[col])) if len(ok) else float("nan")


@register(
    "world-sensitivity",
    "Accuracy vs residual magnetometer bias (with and without bias states), external field and crust",
    _sensitivity_campaigns,
    bands=_sensitivity_bands,
    recorded=SENSITIVITY_RECORDED,
)
def world_sensitivity_figure(out: Path, quick: bool, jobs: int | None) -> FigureReport:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = _run_all(_sensitivity_campaigns(quick), out, jobs)
    numbers: dict = {}
    for fam in FAMILIES:
        mine = {k: r for k, r in res.items() if k.startswith(fam + "-")}
        f = {
            "bias": {},
            "att_deg": {},
            "diverged": int(sum(r.manifest["diverged"] for r in mine.values())),
            "trials": int(len(next(iter(mine.values())).runs)),  # per campaign
        }
        for b in QUICK_BIASES_NT if quick else BIASES_NT:
            f["bias"][f"b{b}"] = {
                s: _median_ok(res[f"{fam}-b{b}-{s}"], "pos_rms_km")
                for s in ("off", "on")
                if f"{fam}-b{b}-{s}" in res
            }
        if fam == "par":
            f["att_deg"] = {k[len(fam) + 1 :]: _median_ok(r, "att_rms_deg") for k, r in mine.items()}
        else:
            del f["att_deg"]
        if not quick:
            f["field"] = {k: _median_ok(res[f"{fam}-{k}"], "pos_rms_km") for k in (*DST_NT, "crust")}
        numbers[fam] = f

    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6))
    titles = {
        "od": "magnetometer-only OD (EKF, 6 orbits)" if not quick else "magnetometer-only OD (3 orbits)",
        "par": f"parallel magnetometer + gyro MEKF (1 s steps, {'2' if quick else '4'} orbits)",
    }
    for ax, fam in zip(axes[:2], FAMILIES, strict=True):
        f = numbers[fam]
        bs = [b for b in (QUICK_BIASES_NT if quick else BIASES_NT)]
        x = [max(b, 10) for b in bs]  # 0 nT drawn at 10 on the log axis
        off = [f["bias"][f"b{b}"]["off"] for b in bs]
        on = [f["bias"][f"b{b}"].get("on", np.nan) for b in bs]
        ax.plot(x, off, "o-", color="tab:red", label="no bias states")
        ax.plot(x, on, "s-", color="tab:blue", label="with bias states (filter.mag_bias)")
        ax.axhline(1.5 * f["bias"]["b0"]["off"], color="0.5", ls=":", lw=0.9, label="1.5 × bias-free (goal)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(x, [str(b) for b in bs])
        ax.set_xlabel("residual magnetometer bias per axis [nT] (±, body axes)")
        ax.set_ylabel("steady-state position RMS [km]\n(median over trials)")
        ax.set_title(
            f"{titles[fam]}\n{f['trials']} trials per point, {f['diverged']} diverged in all", fontsize=9
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    ax = axes[2]
    if quick:
        ax.text(
            0.5,
            0.5,
            "external field and crust:\nfull run only (make figures)",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        ax.set_axis_off()
    else:
        cases = ("ideal", "crust", *DST_NT)
        labels = ["ideal", "+ crust\n(deg 14+)", "quiet\nDst −10", "moderate\nDst −50", "storm\nDst −200"]
        for i, (fam, c) in enumerate((("od", "tab:green"), ("par", "tab:purple"))):
            f = numbers[fam]
            v = [f["bias"]["b0"]["off"] if k == "ideal" else f["field"][k] for k in cases]
            ax.bar(
                np.arange(len(cases)) + (i - 0.5) * 0.38,
                v,
                width=0.38,
                color=c,
                label="mag-OD" if fam == "od" else "parallel",
            )
        ax.set_yscale("log")
        ax.set_xticks(np.arange(len(cases)), labels, fontsize=8)
        ax.set_ylabel("steady-state position RMS [km]")
        ax.set_title("field the filters do not model (no bias, no bias states)", fontsize=9)
        ax.grid(alpha=0.3, axis="y", which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    image = out / "world-sensitivity.png"
    fig.savefig(image, dpi=110)
    plt.close(fig)
    return FigureReport(image, [], numbers)
