"""The figure of the relative-only orbit determination (issue 11, both magnetometers failed):
the observability of both absolute orbits from the relative position vs separation, geometry
and gravity model (:mod:`odad.estimators.formation_relonly`), beside the filter
(``formation-relative-only``) at 20 m and at 10 km.

Observability panels: the local observability analysis (:mod:`odad.analysis.observability`,
windows of one orbit) of the 12 orbit states on the bundled formation's orbit (500 km SSO), the
relative position in ECI with σ_ρ = 1 cm per axis every 10 s, a-priori 10 km / 10 m/s per axis.
Deterministic (no random numbers): those bands sit ±30 % about the measurement, the ranks exact.

Filter panels: the bundled ``formation-relative-only.yaml`` (20 m along-track) and the same at
10 km (``formation.range_m=10000``), the same seed (paired initial errors); full 20 trials over 6
orbits, quick 4 trials over 3 orbits; steady state the last orbit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .registry import SCENARIOS, Band, CampaignSpec, FigureReport, _run_all, register, spec

GEOMETRIES = ("along-track", "radial", "cross-track")
GRAVITY = {0: "point mass", 2: "J2", 4: "J2–J4"}
SEPARATIONS = {False: [0.0, 20.0, 60.0, 200.0, 600.0, 2000.0, 6000.0, 20000.0, 60000.0],
               True: [0.0, 20.0, 200.0, 2000.0, 20000.0]}
NOISE_M = 0.01
GRID_S = 10.0
INF = float("inf")
SIGMA = np.array([1e4] * 3 + [10.0] * 3 + [1e4] * 3 + [10.0] * 3)


FILTER_SCENARIO = "formation-relative-only.yaml"
FILTER_RUNS = {False: ["campaign.runs=20"], True: ["campaign.runs=4", "duration.orbits=3"]}
FAR_M = 10000.0


#: the full run's further along-track separations [m] (panel 6: accuracy vs separation)
MORE_M = (300.0, 1000.0, 3000.0)


def _separation_of(key: str) -> float:
    """The separation [m] of a filter campaign's key ("20 m", "10 km", "300 m", …)."""
    value, unit = key.split()
    return float(value) * (1e3 if unit == "km" else 1.0)


def relonly_campaigns(quick: bool) -> dict[str, CampaignSpec]:
    q = "-quick" if quick else ""
    base = FILTER_RUNS[quick]
    out = {"20 m": spec(FILTER_SCENARIO, base, tag=f"relonly-20m{q}"),
           "10 km": spec(FILTER_SCENARIO, base + [f"formation.range_m={FAR_M:g}"], tag=f"relonly-10km{q}")}
    if not quick:
        for m in MORE_M:
            over = base + [f"formation.range_m={m:g}"]
            out[f"{m:g} m"] = spec(FILTER_SCENARIO, over, tag=f"relonly-{m:g}m")
    return out


def _chief_x0() -> np.ndarray:
    from odad.campaign.build import initial_state
    from odad.scenario import load_scenario

    return np.asarray(initial_state(load_scenario(SCENARIOS / "formation-centralised.yaml")), dtype=float)


def _threshold(seps, smin) -> float:
    """The separation [m] where the median smallest singular value crosses 1: log-log
    interpolation between the grid points; below the first nonzero grid point (already above
    1 there) extrapolated linearly in the separation (the first-order gravity-gradient
    difference: smin ∝ s); NaN if it never reaches 1."""
    s, v = np.asarray(seps[1:], dtype=float), np.asarray(smin[1:], dtype=float)
    above = np.flatnonzero(v >= 1.0)
    if not len(above):
        return float("nan")
    i = above[0]
    if i == 0:
        return float(s[0] / v[0])
    a, b = np.log(v[i - 1]), np.log(v[i])
    return float(np.exp(np.log(s[i - 1]) + (0.0 - a) / (b - a) * (np.log(s[i]) - np.log(s[i - 1]))))


def span_posterior_sigma(separation_m: float, orbits: float) -> float:
    """The chief's position 1σ [m] (RSS of its 3 axes) at the start of one window spanning the
    filter's whole run (``orbits``), along-track, J2–J4 model, from the window's data **and** the
    a-priori 10 km / 10 m/s: ``(OᵀO + I)⁻¹`` in σ-scaled coordinates -- the linear (Cramér–Rao)
    counterpart of what the filter can reach over that span, at the window start."""
    from odad.dynamics.relative_geometry import mean_motion
    from odad.estimators.formation_relonly import separation_problem

    x0 = _chief_x0()
    span = orbits * 2 * np.pi / mean_motion(x0)
    pr = separation_problem(x0, "along-track", separation_m, 4, SIGMA, NOISE_M, GRID_S, span)
    r = pr.analyse(span - GRID_S, span).result
    V, sv = r.right_singular_vectors[0], r.singular_values[0]
    post = V @ np.diag(1.0 / (sv**2 + 1.0)) @ V.T
    return float(np.sqrt(np.sum(np.diag(post)[0:3])) * SIGMA[0])


def relonly_observability_numbers(quick: bool) -> tuple[dict, dict]:
    """The analysis: per geometry and gravity model, per separation, the median over the windows
    of the smallest singular value, the condition number, the minimum rank, and the chief's
    position 1σ from one window's data alone (RSS of its 3 axes) [m]; plus time series."""
    from odad.dynamics.relative_geometry import mean_motion
    from odad.estimators.formation_relonly import data_only_sigma, separation_problem

    x0 = _chief_x0()
    period = 2 * np.pi / mean_motion(x0)
    duration = (1.25 if quick else 2.0) * period
    seps = SEPARATIONS[quick]
    out: dict = {"separations_m": seps}
    series: dict = {}
    for geo in GEOMETRIES:
        out[geo] = {}
        for z, gname in GRAVITY.items():
            rows = {"smin": [], "kappa": [], "rank_min": [], "pos_sigma_m": []}
            for s in seps:
                pr = separation_problem(x0, geo, s, z, SIGMA, NOISE_M, GRID_S, duration)
                r = pr.analyse(period, period / 4).result
                pos = np.sqrt(np.sum(data_only_sigma(r, pr.sigma)[:, 0:3] ** 2, axis=1))
                rows["smin"].append(float(np.median(r.singular_values[:, -1])))
                rows["kappa"].append(float(np.median(r.condition_number)))
                rows["rank_min"].append(int(r.rank.min()))
                rows["pos_sigma_m"].append(float(np.median(pos)))
            rows["threshold_m"] = _threshold(seps, rows["smin"])
            out[geo][gname] = rows
    for geo, s in (("along-track", 20.0), ("along-track", 2000.0), ("cross-track", 2000.0), ("radial", 20.0)):
        pr = separation_problem(x0, geo, s, 2, SIGMA, NOISE_M, GRID_S, duration)
        res = pr.analyse(period, period / (8 if quick else 16))
        series[f"{geo} {s:g} m"] = (res.t_start_s, res.result.singular_values[:, -1],
                                    np.interp(res.t_start_s, pr.t_s, pr.context["separation_m"]))
    out["period_s"] = float(period)
    return out, series


#: the references of the bands: what was measured (full: 2 orbits, windows of one orbit every
#: quarter orbit; quick: 1.25 orbits, 2 windows), see RECORDED_OBS
_REF = {False: {"at_smin20": 0.0489, "at_ratio": 10.45, "pm_ratio": 100.0, "at_thr": 373.6,
                "rad_smin20": 7.35, "ct_thr": 496.0},
        True: {"at_smin20": 0.0494, "at_ratio": 9.86, "pm_ratio": 100.0, "at_thr": 409.5,
               "rad_smin20": 6.98, "ct_thr": 460.0}}


def relonly_observability_bands(n: dict, quick: bool) -> list[Band]:
    """Bands ±30 % about the (deterministic) measurement (:data:`_REF`); the ranks exact."""
    at, rad, ct = n["along-track"], n["radial"], n["cross-track"]
    seps = SEPARATIONS[quick]
    i20, i200, i2k = seps.index(20.0), seps.index(200.0), seps.index(2000.0)
    ref = _REF[quick]

    def pm30(what, value, r):
        return [Band(what, value, ">=", round(0.7 * r, 4)), Band(what, value, "<=", round(1.3 * r, 4))]

    ranks0 = [n[g][m]["rank_min"][0] for g in GEOMETRIES for m in GRAVITY.values()]
    bands = [
        Band("rank at zero separation, max over geometries and gravity", float(max(ranks0)), "<=", 6.0),
        Band("rank at zero separation, min over geometries and gravity", float(min(ranks0)), ">=", 6.0),
        Band("rank from 2 km on, min over geometries and gravity models (observable)",
             float(min(min(n[g][m]["rank_min"][i2k:]) for g in GEOMETRIES for m in GRAVITY.values())),
             ">=", 12.0),
    ]
    bands += pm30("along-track J2: smallest singular value at 20 m", at["J2"]["smin"][i20], ref["at_smin20"])
    bands += pm30("along-track J2: smin(200 m) / smin(20 m) (linear in s)",
                  at["J2"]["smin"][i200] / at["J2"]["smin"][i20], ref["at_ratio"])
    bands += pm30("along-track point mass: smin(200 m) / smin(20 m) (quadratic in s)",
                  at["point mass"]["smin"][i200] / at["point mass"]["smin"][i20], ref["pm_ratio"])
    bands += pm30("along-track J2: separation where smin = 1 [m]", at["J2"]["threshold_m"], ref["at_thr"])
    bands += pm30("radial J2: smallest singular value at 20 m", rad["J2"]["smin"][i20], ref["rad_smin20"])
    bands += pm30("cross-track J2: separation where smin = 1 [m]", ct["J2"]["threshold_m"], ref["ct_thr"])
    return bands


#: the measured numbers (odad figures --only relonly_observability [--quick]; its numbers.json), to
#: 4 digits; INF: no information (zero separation)
RECORDED_OBS: dict[bool, dict] = {
    False: {
        'separations_m': [0.0, 20.0, 60.0, 200.0, 600.0, 2000.0, 6000.0, 20000.0, 60000.0],
        'period_s': 5677.0,
        'along-track': {
            'point mass': {
                'smin': [1.111e-08, 0.0003841, 0.003457, 0.03841, 0.3457, 3.841, 34.57, 384.1, 3456.0],
                'rank_min': [6, 11, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 16440000.0, 1827000.0, 164400.0, 18270.0, 1644.0, 182.7, 16.45, 1.837],
                'threshold_m': 1021.0},
            'J2': {
                'smin': [1.109e-08, 0.04886, 0.1482, 0.5111, 1.664, 6.576, 31.02, 387.1, 3454.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 87240.0, 29080.0, 8777.0, 2899.0, 830.1, 249.7, 17.73, 1.854],
                'threshold_m': 373.6},
            'J2–J4': {
                'smin': [9.747e-09, 0.04871, 0.147, 0.5074, 1.653, 6.534, 30.84, 386.9, 3453.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 87410.0, 29130.0, 8779.0, 2907.0, 835.8, 251.1, 17.73, 1.854],
                'threshold_m': 376.0}},
        'radial': {
            'point mass': {
                'smin': [1.111e-08, 7.466, 22.4, 74.67, 224.1, 746.9, 2242.0, 7481.0, 22520.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 774.5, 258.2, 77.45, 25.82, 7.74, 2.576, 0.7682, 0.252],
                'threshold_m': 2.679},
            'J2': {
                'smin': [1.109e-08, 7.351, 22.05, 73.52, 220.6, 736.1, 2214.0, 7451.0, 22490.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 776.9, 259.0, 77.69, 25.89, 7.765, 2.586, 0.7747, 0.2545],
                'threshold_m': 2.721},
            'J2–J4': {
                'smin': [9.747e-09, 7.351, 22.05, 73.52, 220.6, 736.1, 2214.0, 7451.0, 22490.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 776.9, 259.0, 77.69, 25.89, 7.765, 2.586, 0.7747, 0.2545],
                'threshold_m': 2.721}},
        'cross-track': {
            'point mass': {
                'smin': [1.111e-08, 0.0005485, 0.004937, 0.05486, 0.4937, 5.485, 49.32, 541.8, 4510.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 8648000.0, 960800.0, 86470.0, 9608.0, 864.9, 96.23, 8.789, 1.086],
                'threshold_m': 853.9},
            'J2': {
                'smin': [1.109e-08, 0.0377, 0.113, 0.3782, 1.226, 6.474, 49.84, 539.5, 4499.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 125900.0, 42010.0, 12560.0, 3870.0, 732.8, 95.2, 8.826, 1.089],
                'threshold_m': 496.0},
            'J2–J4': {
                'smin': [9.747e-09, 0.03766, 0.1129, 0.3776, 1.221, 6.458, 49.79, 539.3, 4499.0],
                'rank_min': [6, 12, 12, 12, 12, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 126100.0, 42060.0, 12580.0, 3888.0, 734.6, 95.3, 8.829, 1.089],
                'threshold_m': 497.8}}},
    True: {
        'separations_m': [0.0, 20.0, 200.0, 2000.0, 20000.0],
        'period_s': 5677.0,
        'along-track': {
            'point mass': {
                'smin': [9.971e-09, 0.0005671, 0.05671, 5.671, 567.1],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 8806000.0, 88060.0, 880.7, 8.829],
                'threshold_m': 839.8},
            'J2': {
                'smin': [1.167e-08, 0.04936, 0.4867, 4.921, 557.4],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 93640.0, 9429.0, 872.8, 8.875],
                'threshold_m': 409.5},
            'J2–J4': {
                'smin': [8.757e-09, 0.04926, 0.4869, 4.867, 556.7],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 93840.0, 9439.0, 881.7, 8.887],
                'threshold_m': 410.8}},
        'radial': {
            'point mass': {
                'smin': [9.971e-09, 7.005, 70.05, 700.8, 7033.0],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 758.7, 75.87, 7.586, 0.7571],
                'threshold_m': 2.855},
            'J2': {
                'smin': [1.167e-08, 6.976, 69.76, 697.9, 7004.0],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 761.2, 76.12, 7.611, 0.7596],
                'threshold_m': 2.867},
            'J2–J4': {
                'smin': [8.757e-09, 6.976, 69.76, 697.9, 7004.0],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 761.2, 76.12, 7.611, 0.7596],
                'threshold_m': 2.867}},
        'cross-track': {
            'point mass': {
                'smin': [9.971e-09, 0.0003774, 0.03773, 3.773, 373.1],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 12560000.0, 125600.0, 1256.0, 12.73],
                'threshold_m': 1030.0},
            'J2': {
                'smin': [1.167e-08, 0.03933, 0.3924, 5.211, 369.3],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 120700.0, 12100.0, 911.2, 12.88],
                'threshold_m': 460.0},
            'J2–J4': {
                'smin': [8.757e-09, 0.03924, 0.3914, 5.195, 369.2],
                'rank_min': [6, 12, 12, 12, 12],
                'pos_sigma_m': [INF, 121000.0, 12130.0, 914.0, 12.89],
                'threshold_m': 461.1}}},
}


def _filter_numbers(res: dict) -> dict:
    """Per campaign: trials, diverged (a count), medians over the trials of the last orbit's RMS
    (chief and deputy position [km]) and mean NEES, and at the last output time the RMS over
    the trials of the chief's position error per RTN axis and its mean 3σ [km]."""
    out = {}
    for k, r in res.items():
        runs, ts = r.runs, r.timeseries
        ok = runs[~runs["diverged"]]
        last = ts.iloc[-1]
        row = {"trials": int(len(runs)), "diverged": int(runs["diverged"].sum()),
               "chief_pos_rms_km": float(np.median(ok["chief_pos_rms_km"])),
               "deputy_pos_rms_km": float(np.median(ok["deputy_pos_rms_km"])),
               "nees_median": float(np.median(ok["nees_mean"]))}
        for a in "rtn":
            row[f"final_{a}_rms_km"] = float(last[f"chief_pos_{a}_err_rms_km"])
            row[f"final_{a}_sigma3_km"] = float(last[f"chief_pos_{a}_sigma3_mean_km"])
        row["final_in_plane_rms_km"] = float(np.hypot(row["final_r_rms_km"], row["final_t_rms_km"]))
        out[k] = row
    return out


def relonly_bands(n: dict, quick: bool) -> list[Band]:
    """The observability bands (:func:`relonly_observability_bands`) and the filter's (see
    :data:`_FILTER_REF`)."""
    bands = relonly_observability_bands(n["observability"], quick)
    f, ref = n["filter"], _FILTER_REF[quick]
    near, far = f["20 m"], f["10 km"]
    bands += [
        Band("10 km: median chief position RMS, last orbit [km]", far["chief_pos_rms_km"], "<=",
             ref["far_pos_km"]),
        Band("10 km: median mean NEES (12 states; matched gravity)", far["nees_median"], "<=",
             ref["far_nees_max"]),
        Band("10 km: median mean NEES (12 states; matched gravity)", far["nees_median"], ">=",
             ref["far_nees_min"], required=not quick),
        Band("20 m: chief in-plane (radial, along-track) position RMS at the end [km]",
             near["final_in_plane_rms_km"], "<=", ref["near_in_plane_km"]),
        Band("20 m: the filter's own cross-track 3σ at the end stays large [km]",
             near["final_n_sigma3_km"], ">=", ref["near_n_sigma3_km"]),
        Band("20 m: chief cross-track position RMS at the end (does not converge) [km]",
             near["final_n_rms_km"], ">=", ref["near_n_rms_km"]),
        Band("diverged trials (all campaigns)", float(sum(r["diverged"] for r in f.values())), "<=", 0.0),
    ]
    return bands


#: the filter bands' limits.  Stated from 4-trial pilots before the full run (10 km: the chief's
#: position RMS over the last orbit ~4 m; 20 m: the in-plane position converging to a few hundred
#: metres and the cross-track one not at all -- the analysis's weakest direction, the common
#: cross-track velocity), then set within 1.5x of what was measured (full: 20 trials over 6
#: orbits, 4.43 m; 0.232 km in plane; cross-track 3σ 12.8 km, RMS 4.20 km; quick: 4 trials
#: over 3 orbits, 16.2 m, 0.331 km, 19.4 km, 6.74 km), so a 2x regression trips each.  NEES:
#: 10 km, median of the trials' mean over the last orbit, 9.34 (full; 12 states) and 21.8 (quick:
#: after 3 orbits the cross-track is still converging from 10 km and the EKF is overconfident).
_FILTER_REF = {False: {"far_pos_km": 0.0066, "near_in_plane_km": 0.35, "near_n_sigma3_km": 8.5,
                       "near_n_rms_km": 2.8, "far_nees_max": 18.0, "far_nees_min": 6.0},
               True: {"far_pos_km": 0.024, "near_in_plane_km": 0.5, "near_n_sigma3_km": 13.0,
                      "near_n_rms_km": 4.5, "far_nees_max": 40.0, "far_nees_min": 0.0}}
#: the measured numbers (odad figures --only relonly [--quick]; relonly.numbers.json), to 4 digits
RECORDED: dict[bool, dict] = {
    False: {"observability": RECORDED_OBS[False], "filter": {
        "10 km": {
            'chief_pos_rms_km': 0.004433,
            'deputy_pos_rms_km': 0.004433,
            'diverged': 0,
            'final_in_plane_rms_km': 0.0006173,
            'final_n_rms_km': 0.003325,
            'final_n_sigma3_km': 0.01208,
            'final_r_rms_km': 0.0001638,
            'final_r_sigma3_km': 0.0006697,
            'final_t_rms_km': 0.0005952,
            'final_t_sigma3_km': 0.001759,
            'span_posterior_sigma_m': 4.175,
            'nees_median': 9.342,
            'trials': 20},
        "20 m": {
            'chief_pos_rms_km': 3.661,
            'deputy_pos_rms_km': 3.661,
            'diverged': 0,
            'final_in_plane_rms_km': 0.2315,
            'final_n_rms_km': 4.203,
            'final_n_sigma3_km': 12.77,
            'final_r_rms_km': 0.06789,
            'final_r_sigma3_km': 0.1914,
            'final_t_rms_km': 0.2213,
            'final_t_sigma3_km': 0.5459,
            'span_posterior_sigma_m': 4396.0,
            'nees_median': 27.48,
            'trials': 20},
        "300 m": {
            'chief_pos_rms_km': 0.6741,
            'deputy_pos_rms_km': 0.6741,
            'diverged': 0,
            'final_in_plane_rms_km': 0.02844,
            'final_n_rms_km': 0.6975,
            'final_n_sigma3_km': 1.105,
            'final_r_rms_km': 0.004554,
            'final_r_sigma3_km': 0.0127,
            'final_t_rms_km': 0.02808,
            'final_t_sigma3_km': 0.03575,
            'span_posterior_sigma_m': 378.6,
            'nees_median': 38.49,
            'trials': 20},
        "1000 m": {
            'chief_pos_rms_km': 0.2183,
            'deputy_pos_rms_km': 0.2183,
            'diverged': 0,
            'final_in_plane_rms_km': 0.006514,
            'final_n_rms_km': 0.2492,
            'final_n_sigma3_km': 0.374,
            'final_r_rms_km': 0.001701,
            'final_r_sigma3_km': 0.003859,
            'final_t_rms_km': 0.006288,
            'final_t_sigma3_km': 0.01146,
            'span_posterior_sigma_m': 130.3,
            'nees_median': 16.83,
            'trials': 20},
        "3000 m": {
            'chief_pos_rms_km': 0.2708,
            'deputy_pos_rms_km': 0.2708,
            'diverged': 0,
            'final_in_plane_rms_km': 0.002125,
            'final_n_rms_km': 0.4486,
            'final_n_sigma3_km': 0.4045,
            'final_r_rms_km': 0.0006793,
            'final_r_sigma3_km': 0.001428,
            'final_t_rms_km': 0.002013,
            'final_t_sigma3_km': 0.00454,
            'span_posterior_sigma_m': 157.5,
            'nees_median': 17.74,
            'trials': 20}}},
    True: {"observability": RECORDED_OBS[True], "filter": {
        "10 km": {
            'chief_pos_rms_km': 0.01624,
            'deputy_pos_rms_km': 0.01624,
            'diverged': 0,
            'final_in_plane_rms_km': 0.0006751,
            'final_n_rms_km': 0.01347,
            'final_n_sigma3_km': 0.03149,
            'final_r_rms_km': 0.000156,
            'final_r_sigma3_km': 0.0007574,
            'final_t_rms_km': 0.0006568,
            'final_t_sigma3_km': 0.001926,
            'span_posterior_sigma_m': 10.72,
            'nees_median': 21.78,
            'trials': 4},
        "20 m": {
            'chief_pos_rms_km': 6.03,
            'deputy_pos_rms_km': 6.03,
            'diverged': 0,
            'final_in_plane_rms_km': 0.3312,
            'final_n_rms_km': 6.739,
            'final_n_sigma3_km': 19.38,
            'final_r_rms_km': 0.08049,
            'final_r_sigma3_km': 0.283,
            'final_t_rms_km': 0.3213,
            'final_t_sigma3_km': 0.7576,
            'span_posterior_sigma_m': 6474.0,
            'nees_median': 11.87,
            'trials': 4}}},
}


@register("relonly", "Both magnetometers failed: observability of both absolute orbits from the "
          "relative position vs separation, and the relative-only filter at 20 m and 10 km",
          relonly_campaigns, bands=relonly_bands, recorded=RECORDED)
def relonly_figure(out: Path, quick: bool, jobs: int | None) -> FigureReport:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = _run_all(relonly_campaigns(quick), out, jobs)
    n, series = relonly_observability_numbers(quick)
    seps = np.asarray(n["separations_m"][1:])
    fig, axes = plt.subplots(2, 3, figsize=(18, 9))
    axes = axes.ravel()
    colors = {"along-track": "tab:blue", "radial": "tab:red", "cross-track": "tab:green"}
    styles = {"point mass": ":", "J2": "-", "J2–J4": "--"}
    for geo in GEOMETRIES:
        for gname in GRAVITY.values():
            row = n[geo][gname]
            lbl = f"{geo}, {gname}"
            axes[0].loglog(seps, row["smin"][1:], styles[gname], color=colors[geo], marker=".", label=lbl)
            axes[1].loglog(seps, row["pos_sigma_m"][1:], styles[gname], color=colors[geo], marker=".")
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].text(seps[0], 1.3, "one orbit's data improve on the 10 km / 10 m/s prior", fontsize=7)
    axes[0].set_xlabel("separation scale s [m]")
    axes[0].set_ylabel("smallest singular value (σ-scaled, median over windows)")
    axes[0].set_title("observability of the 12 orbit states (windows of one orbit)", fontsize=9)
    axes[0].legend(fontsize=6, ncol=1)
    axes[1].axhline(1e4, color="k", lw=0.8, ls=":")
    axes[1].text(seps[0], 1.3e4, "a-priori 1σ per axis", fontsize=7)
    axes[1].set_xlabel("separation scale s [m]")
    axes[1].set_ylabel("chief position 1σ from one orbit's data alone [m]")
    axes[1].set_title("what one orbit of relative positions determines", fontsize=9)
    for name, (t, smin, _sep) in series.items():
        axes[2].semilogy(t / n["period_s"], smin, label=name)
    axes[2].axhline(1.0, color="k", lw=0.8)
    axes[2].set_xlabel("window start [orbits]")
    axes[2].set_ylabel("smallest singular value (J2 model)")
    axes[2].set_title("along the trajectory (windows of one orbit)", fontsize=9)
    axes[2].legend(fontsize=7)
    f = _filter_numbers(res)
    n_orbits = 3.0 if quick else 6.0
    for k in f:
        f[k]["span_posterior_sigma_m"] = span_posterior_sigma(_separation_of(k), n_orbits)
    for ax, key in ((axes[3], "10 km"), (axes[4], "20 m")):
        ts = res[key].timeseries
        t = ts["t_s"] / n["period_s"]
        ax.semilogy(t, ts["chief_pos_err_rms_km"] * 1e3, color="k", label="chief position error, RMS")
        ax.semilogy(t, ts["chief_pos_sigma3_mean_km"] * 1e3, color="k", ls="--", label="filter 3σ")
        for a, c, name in (("t", "tab:blue", "along-track"), ("n", "tab:green", "cross-track")):
            ax.semilogy(t, ts[f"chief_pos_{a}_err_rms_km"] * 1e3, color=c, lw=0.8, label=f"{name} error, RMS")
            ax.semilogy(t, ts[f"chief_pos_{a}_sigma3_mean_km"] * 1e3, color=c, lw=0.8, ls="--",
                        label=f"{name} 3σ")
        ax.set_xlabel("t [orbits]")
        ax.set_ylabel("chief absolute position [m]")
        row = f[key]
        ax.set_title(f"{key} along-track: filter from 10 km / 10 m/s per axis ({row['trials']} trials, "
                     f"{row['diverged']} diverged)", fontsize=9)
        ax.legend(fontsize=7)
    ax = axes[5]
    keys = sorted(f, key=_separation_of)
    xs = [_separation_of(k) for k in keys]
    ax.loglog(xs, [f[k]["chief_pos_rms_km"] * 1e3 for k in keys], "o-", color="k",
              label="filter: chief position RMS over the last orbit (median)")
    ax.loglog(xs, [f[k]["final_n_sigma3_km"] * 1e3 for k in keys], "s--", color="tab:green",
              label="filter: its own cross-track 3σ at the end")
    ax.loglog(xs, [f[k]["span_posterior_sigma_m"] for k in keys], "^-", color="tab:orange",
              label=f"analysis: {n_orbits:g} orbits of data + the prior (1σ, window start)")
    ax.loglog(seps, n["along-track"]["J2–J4"]["pos_sigma_m"][1:], ":", color="tab:blue",
              label="analysis: one orbit's data alone (J2–J4)")
    ax.axhline(1e4 * np.sqrt(3), color="k", lw=0.8, ls=":")
    ax.set_xlabel("along-track separation [m]")
    ax.set_ylabel("chief absolute position [m]")
    ax.set_title(f"accuracy after {n_orbits:g} orbits vs separation (Monte Carlo)", fontsize=9)
    ax.legend(fontsize=7)
    fig.suptitle(f"both magnetometers failed: relative position in ECI, σ = {NOISE_M * 100:g} cm per axis "
                 f"every {GRID_S:g} s, attitude known; 500 km SSO; s = along-track separation / radial "
                 "amplitude of the 2:1 ellipse / cross-track amplitude", fontsize=9)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    image = out / "relonly.png"
    fig.savefig(image, dpi=110)
    plt.close(fig)
    return FigureReport(image, [], {"observability": n, "filter": f})
