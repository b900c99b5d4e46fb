"""CLI conventions: -h, odad list, odad init, odad validate on several files, --resolved."""

from __future__ import annotations

from pathlib import Path

import yaml
from typer.testing import CliRunner

from odad.cli import app, bundled_scenarios
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def test_dash_h_is_help():
    for args in (["-h"], ["run", "-h"], ["validate", "-h"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0 and "Usage" in res.output, args


def test_list_names_every_bundled_scenario_with_its_first_sentence():
    res = runner.invoke(app, ["list"])
    assert res.exit_code == 0
    lines = res.output.strip().splitlines()
    names = [p.stem for p in sorted(bundled_scenarios().glob("*.yaml"))]
    assert [ln.split()[0] for ln in lines] == names
    assert all(len(ln.split()) > 3 for ln in lines)  # a description follows each name


def test_init_writes_a_valid_commented_copy_with_the_new_name(tmp_path):
    dest = tmp_path / "mine.yaml"
    res = runner.invoke(app, ["init", "mine", "--from", "mag-sun-parallel", "--out", str(dest)])
    assert res.exit_code == 0, res.output
    text = dest.read_text()
    assert text.startswith("#") and yaml.safe_load(text)["name"] == "mine"
    assert load_scenario(dest).sensors.sun_sensor is not None
    again = runner.invoke(app, ["init", "mine", "--out", str(dest)])
    assert again.exit_code == 2 and "--force" in again.output
    bad = runner.invoke(app, ["init", "x", "--from", "no-such", "--out", str(tmp_path / "x.yaml")])
    assert bad.exit_code == 2 and "--from" in bad.output and "mag-od-ekf" in bad.output


def test_validate_checks_every_file_and_fails_if_any_does():
    good = ROOT / "scenarios" / "mag-od-ekf.yaml"
    bad = ROOT / "tests" / "bad_scenarios" / "steady-state-too-long.yaml"
    res = runner.invoke(app, ["validate", str(good), str(bad), str(good)])
    assert res.exit_code == 2
    assert res.output.count(": ok — ") == 2 and "steady-state window" in res.output
    assert "35,558 steps" in runner.invoke(app, ["validate", str(good)]).output


def test_validate_resolved_prints_a_scenario_that_reloads(tmp_path):
    res = runner.invoke(app, ["validate", str(ROOT / "scenarios" / "mag-od-ekf.yaml"), "--resolved"])
    assert res.exit_code == 0
    (tmp_path / "r.yaml").write_text(res.output)
    assert load_scenario(tmp_path / "r.yaml").campaign.output_step_s > 0


def test_unit_mistakes_warn_but_run_and_an_epoch_past_igrf_is_refused(tmp_path):
    path = str(ROOT / "scenarios" / "mag-od-ekf.yaml")
    res = runner.invoke(app, ["validate", path, "--set", "sensors.magnetometer.noise_nT=1e-7",
                              "--set", "orbit.altitude_km=700000"])
    assert res.exit_code == 0 and res.output.count("warning: ") == 2, res.output
    assert "sensors.magnetometer.noise_nT" in res.output and "orbit: altitude 700,000 km" in res.output
    slow = ["--set", "step_s=700", "--set", "sensors.magnetometer.rate_hz=0.001",
            "--set", "campaign.output_step_s=700"]
    res = runner.invoke(app, ["validate", path, *slow])
    assert res.exit_code == 0 and "warning: step_s = 700 s" in res.output, res.output
    assert "warning" not in runner.invoke(app, ["validate", path]).output
    res = runner.invoke(app, ["validate", path, "--set", 'epoch="2029-12-31T20:00:00Z"'])
    assert res.exit_code == 2 and "IGRF-14" in res.output  # the run ends after 2030


def test_file_system_errors_are_one_line_exit_2(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    res = runner.invoke(app, ["run", str(ROOT / "scenarios" / "mag-od-ekf.yaml"), "--runs", "1",
                              "--set", "duration={seconds: 120}", "--out", str(afile), "-q"])
    assert res.exit_code == 2 and "Not a directory" in res.output and "Traceback" not in res.output
    res = runner.invoke(app, ["schema", "--out", str(tmp_path / "no" / "s.json")])
    assert res.exit_code == 2 and "--out:" in res.output


def test_help_is_wrapped_not_cut():
    """Long words in option help were truncated with '…' by the rich formatter; plain help wraps."""
    res = runner.invoke(app, ["run", "-h"])
    assert "sensors.magnetometer.noise_nT=50." in res.output and "…" not in res.output


def test_validate_summarises_every_bundled_scenario_and_every_separation_geometry():
    """The summary names what the filter uses (each satellite's sensors, the camera, the relative-
    position sensor) and the separation; a radial or cross-track formation once crashed it."""
    folder = ROOT / "scenarios"
    files = sorted(str(p) for p in folder.glob("*.yaml") if "sweep" not in p.name)
    res = runner.invoke(app, ["validate", "--no-estimate", *files])
    assert res.exit_code == 0, res.output
    assert res.output.count(": ok — ") == len(files)
    rel = str(folder / "formation-relative-only.yaml")
    for geometry in ("radial", "cross-track"):
        res = runner.invoke(app, ["validate", "--no-estimate", rel,
                                  "--set", f"formation.separation={geometry}"])
        assert res.exit_code == 0, res.output
        assert f"relative position (0.01 m, 0.1 Hz) at 20 m {geometry}" in res.output
    res = runner.invoke(app, ["validate", "--no-estimate", str(folder / "formation-chief-first.yaml")])
    assert "chief magnetometer+gyro, deputy magnetometer+gyro, camera to 4 beacons" in res.output
