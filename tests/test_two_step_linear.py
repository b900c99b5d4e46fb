"""The two-step filter (``formation-two-step``'s method) on the linear-Gaussian test problem of
``benchmarks/two_step_linear.py``, against the centralised Kalman filter (the optimum):

* the centralised filter is consistent (NEES in its χ² band) -- the oracle is right;
* the two-step filter never beats it in mean square (paired, same data);
* with a pseudo-measurement at every step it re-uses the relative filter's memory and is
  overconfident in the relative direction (NEES above its χ² band) -- the correlation between
  the steps its docstring describes;
* spaced by the relative filter's correlation time it is consistent again, at a cost in the
  relative state's accuracy that grows with the spacing.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import two_step_linear as tsl  # noqa: E402

B, STEPS = 400, 300
EVAL = (150, 200, 250, 299)  # steps 50 apart: the relative filter's memory is ~10 steps


@pytest.fixture(scope="module")
def runs():
    xt, za, zr, m = tsl.problem(B, STEPS, seed=11)
    ref = tsl.centralised(za, zr, m)
    two = {n: tsl.two_step(za, zr, m, n) for n in (1, 20, 60)}
    return xt, ref, two


def _sums(xt, states):
    """NEES (4) and the relative direction's NEES (1), summed over the trials at ``EVAL``."""
    s = tsl.summary(xt, states, slice(None))
    return s["nees"][list(EVAL)].sum(axis=1), s["rel_nees"][list(EVAL)].sum(axis=1)


def _band(dof: int, p: float = 0.999) -> tuple[float, float]:
    return stats.chi2.ppf((1 - p) / 2, dof), stats.chi2.ppf((1 + p) / 2, dof)


def test_the_centralised_filter_is_consistent(runs):
    xt, ref, _ = runs
    nees, rel = _sums(xt, ref)
    lo4, hi4 = _band(4 * B)
    lo1, hi1 = _band(B)
    assert np.all((nees > lo4) & (nees < hi4)), nees / B
    assert np.all((rel > lo1) & (rel < hi1)), rel / B


@pytest.mark.parametrize("every", [1, 20, 60])
def test_two_step_is_never_better_than_the_centralised_filter(runs, every):
    xt, ref, two = runs
    win = slice(STEPS // 2, None)
    a, b = tsl.summary(xt, ref, win), tsl.summary(xt, two[every], win)
    assert b["pos_ms"] >= a["pos_ms"] * (1 - 1e-3)
    assert b["rel_rms"] >= a["rel_rms"] * (1 - 1e-3)


def test_a_pseudo_measurement_every_step_is_overconfident(runs):
    xt, _, two = runs
    _, rel = _sums(xt, two[1])
    assert np.all(rel > _band(B)[1]), rel / B


def test_spaced_pseudo_measurements_are_consistent_at_a_cost_in_relative_accuracy(runs):
    xt, ref, two = runs
    lo, hi = _band(4 * B)
    for every in (20, 60):
        nees, _ = _sums(xt, two[every])
        assert np.all((nees > lo) & (nees < hi)), (every, nees / B)
    win = slice(STEPS // 2, None)
    rel = [tsl.summary(xt, s, win)["rel_rms"] for s in (ref, two[1], two[20], two[60])]
    assert rel == sorted(rel), rel
