"""The compiled relative-navigation USQUE (odad.kernels.relnav) against the numpy reference path.

The same trials both ways: every per-trial column (the filter's RMS and NEES, the posterior
CRLB, the snapshot solver's errors and the CRLB of its frames, the NIS) and every
per-output-time series (errors, 1σ, NEES) agree to a relative 1e-9 (measured ≤ 2e-12 on the
columns: the same quantities by other operations — e.g. the update's Cholesky factor of S where
the numpy path solves with LU), integer and boolean columns exactly.  The compiled path is
deterministic, independent of its segment length, and declines the configurations it does not
implement.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import assert_runs_close as _close

from odad.campaign.registry import build_estimator
from odad.estimators import compiled
from odad.estimators.base import TIMING_COLUMNS
from odad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
SPAN = ["duration={seconds: 60}", "campaign.steady_state={from_s: 20}", "campaign.output_step_s=10"]
CASES = {
    "offset": ("relnav-ukf.yaml", []),
    "no-offset": ("relnav-ukf-no-offset.yaml", []),
    # a narrow field of view and a ring of beacons: some beacons hidden (zero rows of the update)
    "ring+fov": ("relnav-ukf.yaml", ["vision.beacons={count: 6, layout: ring, size_m: 1.0}",
                                     "vision.camera.fov_deg=8"]),
    # other sigma-point spread and GRP chart parameters
    "alpha+grp": ("relnav-ukf.yaml", ["filter.alpha=0.8", "filter.a=0.5", "filter.f=3.0"]),
}
B = 3


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_relnav_equals_the_numpy_path(case):
    file, overrides = CASES[case]
    est = build_estimator(load_scenario(ROOT / file, [*SPAN, *overrides]))
    ref = est.run_reference(np.arange(B))
    out = est.run(np.arange(B))
    assert est._compiled, f"{case}: expected a compiled kernel"
    _close(ref, out)
    assert np.any(out.runs["snapshot_frames"] > 0) and np.all(np.isfinite(out.runs["pcrb_pos_m"]))
    again = est.run(np.arange(B))
    for k, v in out.runs.items():
        if k not in TIMING_COLUMNS:
            a = np.asarray(v)
            assert np.array_equal(a, np.asarray(again.runs[k]), equal_nan=a.dtype.kind == "f"), k


def test_hidden_beacons_occur_in_the_fov_case():
    """The ring+fov case exercises the hidden-beacon rows (else it would test nothing new)."""
    file, overrides = CASES["ring+fov"]
    est = build_estimator(load_scenario(ROOT / file, [*SPAN, *overrides]))
    est.run(np.arange(B))
    seen = est.estimator.last_seen
    assert not seen.all() and seen.sum(axis=1).max() >= 3


def test_the_segment_length_does_not_matter(monkeypatch):
    file, overrides = CASES["offset"]
    est = build_estimator(load_scenario(ROOT / file, SPAN))
    long = est.run(np.arange(B))
    monkeypatch.setattr(compiled, "SEGMENT", 7)  # not a multiple of the output step
    short = build_estimator(load_scenario(ROOT / file, SPAN)).run(np.arange(B))
    for k, v in long.series.items():
        assert np.array_equal(v, short.series[k], equal_nan=True), k
    for k, v in long.runs.items():
        if k not in TIMING_COLUMNS:
            a = np.asarray(v)
            assert np.array_equal(a, np.asarray(short.runs[k]), equal_nan=a.dtype.kind == "f"), k


@pytest.mark.parametrize("file", ["relnav-ekf.yaml", "relnav-gsof.yaml"])
def test_other_relnav_filters_run_on_the_numpy_path(file):
    est = build_estimator(load_scenario(ROOT / file, SPAN))
    est.run(np.arange(1))
    assert est._compiled is False


def test_a_controlled_attitude_runs_on_the_numpy_path():
    facing = "formation.chief.attitude.control=facing"
    est = build_estimator(load_scenario(ROOT / "relnav-ukf.yaml", [*SPAN, facing]))
    est.run(np.arange(1))
    assert est._compiled is False


def test_the_estimator_cpu_column():
    """``cpu_estimator_s`` on the compiled USQUE: the filter and the evaluation, a positive part
    of ``cpu_share_s`` (the world, the posterior CRLB and the snapshot solver are the rest)."""
    est = build_estimator(load_scenario(ROOT / "relnav-ukf.yaml", SPAN))
    out = est.run(np.arange(B))
    assert est._compiled
    share, own = np.asarray(out.runs["cpu_share_s"]), np.asarray(out.runs["cpu_estimator_s"])
    assert np.all(own > 0) and np.all(own < share), (share, own)
