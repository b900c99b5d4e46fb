"""odad sweep: value forms, the sweep: block, cell validation, the grid of campaigns and its outputs."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from odad.campaign import registry, store
from odad.campaign.engine import CampaignError
from odad.campaign.sweep import (
    cell_dir_name,
    median_ci,
    metric_columns,
    run_sweep,
    short_names,
)
from odad.cli import app
from odad.scenario import (
    ScenarioError,
    apply_value,
    json_schema,
    load_scenario,
    parse_values,
    plan_sweep,
    scenario_hash,
)

ROOT = Path(__file__).resolve().parents[1]
EKF = ROOT / "scenarios" / "mag-od-ekf.yaml"
SHORT = ["duration={seconds: 600}", "campaign.steady_state={from_s: 300}", "campaign.output_step_s=30"]
ACCEL = "filter.process_noise.accel_m_s2_per_rthz"
NOISE = "sensors.magnetometer.noise_nT"

runner = CliRunner()

BASE = """\
name: sweep-case
epoch: "2025-06-01T00:00:00Z"
duration: {seconds: 600}
orbit: {kind: keplerian, altitude_km: 700, ecc: 0.001, inc_deg: 98.19, raan_deg: 30}
sensors:
  magnetometer: {noise_nT: 100}
filter: {kind: ekf}
campaign: {runs: 6, seed: 7, output_step_s: 30, steady_state: {from_s: 300}}
"""


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def with_block(block: str) -> str:
    return BASE + "sweep:\n" + "".join(f"  {line}\n" for line in block.strip("\n").splitlines())


def problems_of(path: Path, overrides=(), params=()) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        plan_sweep(path, overrides, params)
    return [p.format() for p in info.value.problems]


# --------------------------------------------------------------------------- value forms


def test_comma_list_items_are_yaml_scalars() -> None:
    assert parse_values("50,100,200") == ([50, 100, 200], False)
    assert parse_values("ekf, ukf") == (["ekf", "ukf"], False)
    assert parse_values("0.5,1e-3,null,true") == ([0.5, "1e-3", None, True], False)  # YAML 1.1: 1e-3 is text
    assert parse_values("ukf") == (["ukf"], False)
    assert parse_values("[0, 0, 0],[10, -5, 2]") == ([[0, 0, 0], [10, -5, 2]], False)
    assert parse_values("{seconds: 600},{orbits: 1}") == ([{"seconds": 600}, {"orbits": 1}], False)
    assert parse_values("'a,b',c") == (["a,b", "c"], False)


def test_linear_range_exact_values() -> None:
    assert parse_values("0:1:11")[0] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert parse_values("50:200:4") == ([50.0, 100.0, 150.0, 200.0], False)
    assert parse_values("-1:1:5")[0] == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert parse_values("10:0:3")[0] == [10.0, 5.0, 0.0]  # descending, like numpy.linspace
    thirds = parse_values("0:1:4")[0]
    assert thirds == [0.0, 1 / 3, 2 / 3, 1.0]
    np.testing.assert_allclose(parse_values("0.5:2:7")[0], np.linspace(0.5, 2, 7), rtol=0, atol=1e-15)


def test_log_range_exact_values() -> None:
    assert parse_values("log:1:1000:4") == ([1.0, 10.0, 100.0, 1000.0], True)
    assert parse_values("log:1e-7:1e-5:3") == ([1e-7, 1e-6, 1e-5], True)
    assert parse_values("LOG:10:1000:3") == ([10.0, 100.0, 1000.0], True)
    values = parse_values("log:2:32:5")[0]
    assert values == [2.0, 4.0, 8.0, 16.0, 32.0]
    np.testing.assert_allclose(parse_values("log:3:7:6")[0], np.geomspace(3, 7, 6), rtol=1e-15)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1:10", "malformed range: 2 parts instead of 3"),
        ("log:1:10", "malformed range: 2 parts instead of 3"),
        ("1:2:3:4", "malformed range: 4 parts instead of 3"),
        ("1:10:x", "num must be an integer >= 2, not 'x'"),
        ("1:10:1", "num must be an integer >= 2, not '1'"),
        ("1:10:2.5", "num must be an integer >= 2"),
        ("x:10:3", "start 'x' is not a number"),
        ("log:1:y:3", "stop 'y' is not a number"),
        ("log:0:10:3", "a log range needs start > 0 and stop > 0"),
        ("log:-1:10:3", "a log range needs start > 0"),
        ("5:5:3", "start and stop are equal"),
        ("1:inf:3", "must be finite"),
        ("1:2:100000", "num must be at most"),
        ("50,,100", "empty item in the comma list"),
        ("", "no values given"),
        ("1:30,2", "reads as a YAML base-60 number"),
        ("[1,", "is not valid YAML"),
    ],
)
def test_malformed_value_forms(text: str, message: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_values(text)
    assert message in str(info.value)


def test_median_interval_by_order_statistics() -> None:
    x = np.arange(1.0, 21.0)  # n = 20: ranks 6 and 15 (P(B <= 5) = 0.0207 <= 0.025 < P(B <= 6))
    assert median_ci(x) == (10.5, 6.0, 15.0)
    assert median_ci(x[::-1]) == (10.5, 6.0, 15.0)
    assert median_ci(np.arange(1.0, 7.0)) == (3.5, 1.0, 6.0)  # n = 6: 2 * 0.5**6 < 5 %
    med, lo, hi = median_ci([3.0, 1.0, 2.0, np.nan, 5.0, 4.0])  # NaN ignored: n = 5, no interval
    assert med == 3.0 and math.isnan(lo) and math.isnan(hi)
    assert all(math.isnan(v) for v in median_ci([]))
    # coverage check against the binomial tail for a larger n
    from scipy import stats

    n = 101
    _, lo, hi = median_ci(np.arange(n, dtype=float))
    rank = int(lo) + 1
    assert stats.binom.cdf(rank - 1, n, 0.5) <= 0.025 < stats.binom.cdf(rank, n, 0.5)
    assert hi == n - rank


def test_cell_directory_names_are_filesystem_safe() -> None:
    plan = plan_sweep(EKF, SHORT, [f"{NOISE}=50,1e-7", "filter.kind=ekf", "epoch=2025-06-01T00:00:00Z"])
    paths = [a.path for a in plan.axes]
    names = [cell_dir_name(c, paths, len(plan.cells)) for c in plan.cells]
    assert names == [
        "00-noise_nT-50_kind-ekf_epoch-2025-06-01T00-00-00+00-00",
        "01-noise_nT-1e-7_kind-ekf_epoch-2025-06-01T00-00-00+00-00",
    ]
    assert short_names(["truth.magnetic.degree", "filter_model.magnetic.degree", "step_s"]) == {
        "truth.magnetic.degree": "truth.magnetic.degree",
        "filter_model.magnetic.degree": "filter_model.magnetic.degree",
        "step_s": "step_s",
    }


def test_apply_value_sets_python_values() -> None:
    data = yaml.safe_load(BASE)
    out = apply_value(data, NOISE, 1e-7)
    assert out["sensors"]["magnetometer"]["noise_nT"] == 1e-7
    assert data["sensors"]["magnetometer"]["noise_nT"] == 100  # a copy
    with pytest.raises(ScenarioError, match="did you mean 'noise_nT'"):
        apply_value(data, "sensors.magnetometer.noise_nt", 1.0)


# --------------------------------------------------------------------------- the sweep: block


def test_block_forms_build_the_grid(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        with_block(
            f"""
params:
  {NOISE}: [50, 100]
  filter.kind: "ekf,ukf"
  {ACCEL}: "log:1e-7:1e-5:3"
"""
        ),
    )
    plan = plan_sweep(path)
    assert [a.path for a in plan.axes] == [NOISE, "filter.kind", ACCEL]
    assert plan.shape == (2, 2, 3) and len(plan.cells) == 12
    assert [a.log for a in plan.axes] == [False, False, True]
    assert plan.axes[2].values == (1e-7, 1e-6, 1e-5)
    assert plan.axes[0].source == str(path) and plan.axes[0].line == 11
    first, last = plan.cells[0], plan.cells[-1]
    assert first.values == {NOISE: 50, "filter.kind": "ekf", ACCEL: 1e-7}
    assert last.values == {NOISE: 100, "filter.kind": "ukf", ACCEL: 1e-5}
    assert last.resolved == {NOISE: 100.0, "filter.kind": "ukf", ACCEL: 1e-5}
    assert last.scenario.filter.kind == "ukf" and last.scenario.sensors.magnetometer.noise_nT == 100.0
    assert len({scenario_hash(c.scenario) for c in plan.cells}) == 12


def test_block_is_ignored_by_load_scenario_and_the_hash(tmp_path: Path) -> None:
    """odad run runs the base: the block changes neither the scenario nor its hash."""
    plain = load_scenario(write(tmp_path, BASE, "plain.yaml"))
    swept = load_scenario(write(tmp_path, with_block(f"params: {{{NOISE}: [50, 200]}}")))
    assert swept == plain and scenario_hash(swept) == scenario_hash(plain)
    assert "sweep" not in yaml.safe_load(json.dumps(swept.model_dump(mode="json")))
    plan = plan_sweep(tmp_path / "s.yaml")
    assert plan.base_hash == scenario_hash(plain)
    for cell, value in zip(plan.cells, (50, 200), strict=True):  # cell = base + value, nothing else
        expected = load_scenario(tmp_path / "plain.yaml", [f"{NOISE}={value}"])
        assert scenario_hash(cell.scenario) == scenario_hash(expected)
    assert "sweep" in json_schema()["properties"]


def test_param_replaces_a_block_entry_and_adds_axes(tmp_path: Path) -> None:
    path = write(tmp_path, with_block(f"params: {{{NOISE}: [50, 200], filter.kind: [ekf, ukf]}}"))
    plan = plan_sweep(path, params=[f"{NOISE}=10,20,30", "step_s=0.5,1"])
    assert [(a.path, a.values, a.source) for a in plan.axes] == [
        (NOISE, (10, 20, 30), "--param"),
        ("filter.kind", ("ekf", "ukf"), str(path)),
        ("step_s", (0.5, 1), "--param"),
    ]
    assert len(plan.cells) == 12


@pytest.mark.parametrize(
    ("block", "expected"),
    [
        ("[1, 2]", "s.yaml:9: sweep: must be a mapping with 'params'"),
        ("{parms: {step_s: [1, 2]}}", "s.yaml:9: sweep.parms: unknown field; did you mean 'params'?"),
        ("{}", "s.yaml:9: sweep.params: field required"),
        ("{params: [step_s]}", "s.yaml:9: sweep.params: must be a mapping of field paths to values"),
        ("{params: {}}", "s.yaml:9: sweep.params: must name at least one field to sweep"),
        ("{params: {step_s: []}}", "s.yaml:9: sweep.params.step_s: empty list; give at least one value"),
        ("{params: {step_s: 2}}", "s.yaml:9: sweep.params.step_s: must be a list of values or a string"),
        ("{params: {campaign.runs: 1:30:5}}", "quote ranges: YAML reads 1:30:5 as a number) (got 5405)"),
        ("{params: {step_s: '1:2'}}", "s.yaml:9: sweep.params.step_s: malformed range: 2 parts instead of 3"),
        ("{params: {step_s: [1, 2, 1]}}", "s.yaml:9: sweep.params.step_s: value given twice (got 1)"),
        ("{params: {step_s: [1, 1.0]}}", "sweep.params.step_s: value given twice (got 1.0)"),
        ("{params: {sensors.magnetometer.noize_nT: [1]}}", "unknown field; did you mean 'noise_nT'?"),
        ("{params: {sensor.magnetometer.noise_nT: [1]}}", "at 'sensor': unknown field; did you mean"),
        ("{params: {name.first: [a]}}", "sweep.params.name.first: 'name' is a single value and has no field"),
        ("{params: {filter: [{kind: ekf}], filter.kind: [ukf]}}", "overlaps the swept field 'filter'"),
    ],
)
def test_bad_blocks(tmp_path: Path, block: str, expected: str) -> None:
    path = write(tmp_path, BASE + f"sweep: {block}\n")
    found = problems_of(path)
    assert any(expected in f for f in found), found
    with pytest.raises(ScenarioError):  # the block is part of the file: load_scenario refuses it too
        load_scenario(path)


def test_block_element_lines(tmp_path: Path) -> None:
    path = write(tmp_path, with_block(f"params:\n  {NOISE}:\n    - 50\n    - -5\n    - 50"))
    assert problems_of(path) == [f"{path}:14: sweep.params.{NOISE}: value given twice (got 50)"]


def test_invalid_cell_names_the_cell_and_the_rule(tmp_path: Path) -> None:
    path = write(tmp_path, with_block(f"params:\n  filter.kind: [ekf]\n  {NOISE}:\n    - 50\n    - -5"))
    assert problems_of(path) == [
        f"{path}:14: cell filter.kind=ekf, {NOISE}=-5: {NOISE}: must be > 0 (got -5)"
    ]
    found = problems_of(write(tmp_path, BASE, "plain.yaml"), params=["filter.kind=ekf", f"{NOISE}=50,-5.0"])
    assert found == [f"--param: cell filter.kind=ekf, {NOISE}=-5: {NOISE}: must be > 0 (got -5.0)"]
    # a field that is valid alone but not with the base: the UKF-only alpha on an EKF
    found = problems_of(tmp_path / "plain.yaml", params=["filter.alpha=0.5,1"])
    assert found[0] == (
        "--param: cell filter.alpha=0.5: filter.alpha: unknown field for kind 'ekf'; "
        "only kind 'ukf' or kind 'parallel-ukf' or kind 'relnav-ukf' or kind 'formation-chief-first' "
        "has it"
    )


def test_many_invalid_cells_are_counted(tmp_path: Path) -> None:
    found = problems_of(write(tmp_path, BASE), params=[f"{NOISE}=-1:-30:30"])
    assert len(found) == 11 and found[-1] == "--param: ... and 20 more invalid cells (30 of 30)"


def test_cells_that_resolve_alike_are_refused(tmp_path: Path) -> None:
    found = problems_of(write(tmp_path, BASE), params=["campaign.jobs=1,2"])  # execution-only field
    assert "are the same scenario once validated" in found[0]


def test_param_problems(tmp_path: Path) -> None:
    path = write(tmp_path, BASE)
    assert problems_of(path, params=["step_s"])[0].startswith("--param: must look like 'dotted.path=VALUES'")
    assert problems_of(path, params=["step_s=1,2", "step_s=3"]) == [
        "--param: step_s: given twice; give each field once"
    ]
    assert problems_of(path, params=["steps_s=1,2"]) == [
        "--param: steps_s: unknown field; did you mean 'step_s'?"
    ]
    assert problems_of(path, params=["step_s=1:2"])[0].startswith("--param: step_s: malformed range")
    assert problems_of(path, [f"{NOISE}=20"], [f"{NOISE}=1,2"]) == [
        f"--set: {NOISE}: is swept; every cell sets its own value, so this --set would be ignored"
    ]
    assert problems_of(path)[0].startswith(f"{path}: nothing to sweep")
    assert problems_of(path, params=["step_s=1:100:100", f"{NOISE}=1:100:101"])[0].startswith(
        "--param: the grid has 10100 cells (100 x 101); at most 10000"
    )


# --------------------------------------------------------------------------- running a sweep


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A 2 x 2 sweep (filter kind x process noise) of 6 trials, run once for several tests."""
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, with_block(f"params:\n  filter.kind: [ekf, ukf]\n  {ACCEL}: [1.0e-6, 1.0e-5]"))
    plan = plan_sweep(path)
    res = run_sweep(plan, tmp / "out", jobs=1)
    return plan, res


def test_sweep_table_has_one_row_per_cell(swept) -> None:
    plan, res = swept
    table = pd.read_parquet(res.out_dir / "sweep.parquet")
    assert len(table) == 4 and list(table["cell"]) == [0, 1, 2, 3]
    accel = "filter_process_noise_accel_m_s2_per_rthz"  # dotted paths as identifiers: query()-able
    assert list(table.columns[:6]) == ["cell", "dir", "filter_kind", accel, "runs", "diverged"]
    assert store.parquet_metadata(res.out_dir / "sweep.parquet", "odad.swept_fields") == {
        "filter_kind": "filter.kind", accel: ACCEL}
    assert list(table.query("filter_kind == 'ukf' and " + accel + " > 5e-6")["cell"]) == [3]
    assert list(table.columns[-2:]) == ["wall_s", "cpu_s"]
    assert list(table["dir"]) == [
        "cells/00-kind-ekf_accel_m_s2_per_rthz-1e-06",
        "cells/01-kind-ekf_accel_m_s2_per_rthz-1e-05",
        "cells/02-kind-ukf_accel_m_s2_per_rthz-1e-06",
        "cells/03-kind-ukf_accel_m_s2_per_rthz-1e-05",
    ]
    assert isinstance(table["filter_kind"].dtype, pd.CategoricalDtype)
    assert list(table["filter_kind"].cat.categories) == ["ekf", "ukf"]
    assert table[accel].dtype == np.float64 and list(table[accel]) == [1e-6, 1e-5, 1e-6, 1e-5]
    for metric in ("pos_rms_km", "vel_rms_m_s", "nees_mean", "pos_final_km"):
        for suffix in ("median", "lo", "hi", "mean"):
            assert table[f"{metric}_{suffix}"].dtype == np.float64, (metric, suffix)
        assert (table[f"{metric}_lo"] <= table[f"{metric}_median"]).all()
        assert (table[f"{metric}_median"] <= table[f"{metric}_hi"]).all()
    assert not any(c.startswith(("init_", "trial", "cpu_s_", "diverged_t_s")) for c in table.columns)
    assert (table["runs"] == 6).all() and table["diverged"].dtype == np.int64
    assert (table["nees_dim"] == 6).all()  # the NEES reference the sweep figures draw: E[NEES] = n
    for row in table.itertuples():  # the statistics are those of the cell's own runs.parquet
        runs = pd.read_parquet(res.out_dir / row.dir / "runs.parquet")
        ok = runs[~runs["diverged"]]
        assert row.pos_rms_km_median == pytest.approx(float(np.median(ok["pos_rms_km"])), rel=1e-15)
        assert row.pos_rms_km_lo == ok["pos_rms_km"].min() and row.pos_rms_km_hi == ok["pos_rms_km"].max()
        assert row.diverged == int(runs["diverged"].sum())


def test_cell_values_reach_the_cell_campaign(swept) -> None:
    plan, res = swept
    for cell, d in zip(plan.cells, res.table["dir"], strict=True):
        out = res.out_dir / d
        resolved = yaml.safe_load((out / "scenario.resolved.yaml").read_text())
        assert resolved["filter"]["kind"] == cell.values["filter.kind"]
        assert resolved["filter"]["process_noise"]["accel_m_s2_per_rthz"] == cell.values[ACCEL]
        assert "sweep" not in resolved
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["scenario_hash"] == scenario_hash(cell.scenario)
        assert manifest["runs"] == 6 and manifest["seed"] == 7
        again = load_scenario(out / "scenario.resolved.yaml")
        assert scenario_hash(again) == manifest["scenario_hash"]


def test_each_cells_runs_carry_its_swept_values_and_join(swept) -> None:
    """The cells' runs.parquet concatenate into one table grouped by the swept columns; those
    columns are inputs, not metrics (the sweep table has no statistics of them)."""
    _, res = swept
    accel = "filter_process_noise_accel_m_s2_per_rthz"
    runs = pd.concat([pd.read_parquet(res.out_dir / d / "runs.parquet") for d in res.table["dir"]])
    assert len(runs) == 24 and set(runs["filter_kind"]) == {"ekf", "ukf"}
    per_cell = runs.groupby(["filter_kind", accel], observed=True)["pos_rms_km"].median()
    np.testing.assert_array_equal(per_cell.to_numpy(), res.table["pos_rms_km_median"].to_numpy())
    one = pd.read_parquet(res.out_dir / res.table["dir"][0] / "runs.parquet")
    assert one.attrs["constant_columns"] == ["filter_kind", accel]
    assert accel not in metric_columns(one) and f"{accel}_median" not in res.table


def test_common_random_numbers(swept) -> None:
    """Trial k of every cell draws the same initial error; the swept filter setting changes the result."""
    _, res = swept
    runs = [pd.read_parquet(res.out_dir / d / "runs.parquet") for d in res.table["dir"]]
    for other in runs[1:]:
        np.testing.assert_array_equal(other["init_pos_err_km"], runs[0]["init_pos_err_km"])
        np.testing.assert_array_equal(other["init_vel_err_m_s"], runs[0]["init_vel_err_m_s"])
    assert not np.array_equal(runs[0]["pos_rms_km"], runs[1]["pos_rms_km"])  # differ only in accel noise


def test_sweep_manifest_written_last(swept) -> None:
    plan, res = swept
    m = json.loads((res.out_dir / "sweep.json").read_text())
    assert m == res.manifest
    assert m["base_scenario_hash"] == plan.base_hash
    assert [p["path"] for p in m["params"]] == ["filter.kind", ACCEL]
    assert m["params"][1]["values"] == [1e-6, 1e-5] and m["params"][0]["values"] == ["ekf", "ukf"]
    assert m["shape"] == [2, 2] and m["runs"] == 6 and m["seed"] == 7
    assert [c["dir"] for c in m["cells"]] == list(res.table["dir"])
    assert m["cells"][3]["values"] == {"filter.kind": "ukf", ACCEL: 1e-5}
    assert {"odad_version", "wall_s", "created_utc", "metrics", "files"} <= set(m)
    newest = max(p.stat().st_mtime_ns for p in res.out_dir.rglob("*") if p.is_file())
    assert (res.out_dir / "sweep.json").stat().st_mtime_ns == newest


def test_same_sweep_twice_gives_identical_table(tmp_path: Path) -> None:
    plan = plan_sweep(EKF, [*SHORT, "campaign.runs=4"], [f"{NOISE}=50,200"])
    a = run_sweep(plan, tmp_path / "a", jobs=1)
    b = run_sweep(plan, tmp_path / "b", jobs=2)
    ta, tb = (pd.read_parquet(r.out_dir / "sweep.parquet").drop(columns=["wall_s", "cpu_s"]) for r in (a, b))
    pd.testing.assert_frame_equal(ta, tb, check_exact=True)
    assert ta["pos_rms_km_lo"].isna().all() and ta["pos_rms_km_median"].notna().all()  # 4 trials: no CI


def test_extra_columns_come_from_the_registry_entry(tmp_path: Path, monkeypatch) -> None:
    """A kind's registry entry adds its sweep columns to its cells only."""
    ukf = registry.ENTRIES["ukf"]
    monkeypatch.setitem(registry.ENTRIES, "ukf",
                        dataclasses.replace(ukf, sweep_columns=lambda s: {"ukf_alpha": s.filter.alpha}))
    plan = plan_sweep(EKF, [*SHORT, "campaign.runs=2"], ["filter.kind=ekf,ukf"])
    res = run_sweep(plan, tmp_path / "o", jobs=1)
    assert math.isnan(res.table["ukf_alpha"][0]) and res.table["ukf_alpha"][1] == 1.0


def test_output_directory_rules(tmp_path: Path) -> None:
    plan = plan_sweep(EKF, [*SHORT, "campaign.runs=2"], ["filter.kind=ekf"])
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(CampaignError, match="pass --resume to continue the sweep there or --force"):
        run_sweep(plan, tmp_path / "busy", jobs=1)
    with pytest.raises(CampaignError, match="does not look like odad results"):
        run_sweep(plan, tmp_path / "busy", jobs=1, force=True)
    assert (tmp_path / "busy" / "notes.txt").read_text() == "mine"


# --------------------------------------------------------------------------- command line


def test_cli_invalid_cell_stops_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "never"
    res = runner.invoke(
        app,
        ["sweep", str(EKF), "--param", "filter.kind=ekf,ukf", "--param", f"{NOISE}=50,-5", "--out", str(out)]
        + [a for s in SHORT for a in ("--set", s)],
    )
    assert res.exit_code == 2
    assert f"--param: cell filter.kind=ekf, {NOISE}=-5: {NOISE}: must be > 0 (got -5)" in res.output
    assert "nothing was run" in res.output
    assert not out.exists()
    res = runner.invoke(app, ["sweep", str(EKF), "--param", "filter.kind=ekf,pf", "--out", str(out)])
    assert res.exit_code == 2 and "unknown kind 'pf'" in res.output and not out.exists()
    res = runner.invoke(app, ["sweep", str(EKF), "--param", "sensors.magnetometer.noize_nT=1,2"])
    assert res.exit_code == 2 and "did you mean 'noise_nT'?" in res.output


def test_cli_sweep_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "s"
    args = ["sweep", str(EKF), "--param", f"{NOISE}=log:30:300:2", "--param", "filter.kind=ekf,ukf"]
    args += ["--runs", "2", "--seed", "3", "--jobs", "1", "--out", str(out)]
    args += [a for s in SHORT for a in ("--set", s)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "[4/4] cells/03-noise_nT-300_kind-ukf" in res.output
    assert "sweep — 4 cells × 2 trials" in res.output
    figures = {"figures/sensors.magnetometer.noise_nT.png", "figures/filter.kind.png"}
    for f in ("sweep.parquet", "sweep.json", *figures):
        assert (out / f).is_file(), f
    for d in ("00-noise_nT-30_kind-ekf", "03-noise_nT-300_kind-ukf"):
        for f in ("manifest.json", "runs.parquet", "timeseries.parquet", "figures/position_error.png"):
            assert (out / "cells" / d / f).is_file(), (d, f)
    m = json.loads((out / "sweep.json").read_text())
    assert m["seed"] == 3 and m["runs"] == 2 and m["params"][0]["log"] is True
    assert m["params"][0]["given"] == "log:30:300:2"
    assert set(m["files"]) == {"sweep.parquet", *figures}
    again = runner.invoke(app, args)
    assert again.exit_code == 2 and "is not empty; pass --resume" in again.output
    forced = runner.invoke(app, [*args, "--force", "--no-figures", "-q"])
    assert forced.exit_code == 0, forced.output
    assert not (out / "figures").exists() and "[1/4]" not in forced.output


def test_run_ignores_the_sweep_block(tmp_path: Path) -> None:
    path = write(tmp_path, with_block(f"params: {{{NOISE}: [50, 200]}}"))
    out = tmp_path / "r"
    res = runner.invoke(
        app, ["run", str(path), "--runs", "2", "--jobs", "1", "--out", str(out), "-q", "--no-figures"]
    )
    assert res.exit_code == 0, res.output
    resolved = yaml.safe_load((out / "scenario.resolved.yaml").read_text())
    assert "sweep" not in resolved and resolved["sensors"]["magnetometer"]["noise_nT"] == 100.0
    res = runner.invoke(app, ["validate", str(path)])
    assert res.exit_code == 0, res.output


def test_resume_keeps_finished_cells_resumes_unfinished_and_runs_missing(tmp_path: Path) -> None:
    """A sweep interrupted at any cell resumes to the uninterrupted sweep's table: a finished
    cell is read back untouched, a cell with only some chunks continues from them, a missing
    cell runs; a non-sweep directory is refused."""
    plan = plan_sweep(EKF, [*SHORT, "campaign.runs=4", "campaign.chunk_size=2"], [f"{NOISE}=50,100,200"])
    ref = run_sweep(plan, tmp_path / "ref", jobs=1)
    out = tmp_path / "o"
    run_sweep(plan, out, jobs=1)
    cells = sorted((out / "cells").iterdir())
    kept = {p: p.stat().st_mtime_ns for p in cells[0].rglob("*") if p.is_file()}
    for f in ("manifest.json", "runs.parquet", "timeseries.parquet"):  # cell 1: killed mid-campaign
        (cells[1] / f).unlink()
    sorted((cells[1] / "chunks").glob("chunk-*.npz"))[-1].unlink()
    import shutil

    shutil.rmtree(cells[2])  # cell 2: never started
    (out / "sweep.json").unlink()
    with pytest.raises(CampaignError, match="--resume"):
        run_sweep(plan, out, jobs=1)
    res = run_sweep(plan, out, jobs=1, resume=True)
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items())
    drop = ["wall_s", "cpu_s"]
    pd.testing.assert_frame_equal(res.table.drop(columns=drop), ref.table.drop(columns=drop),
                                  check_exact=True)
    assert (out / "sweep.json").is_file()
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "x.txt").write_text("")
    with pytest.raises(CampaignError, match="nothing to resume"):
        run_sweep(plan, tmp_path / "junk", jobs=1, resume=True)
