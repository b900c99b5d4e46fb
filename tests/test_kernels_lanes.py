"""The field of several trials side by side (odad.kernels.lanes) against the one-trial kernels.

Oracle: :func:`odad.kernels.attitude._field_eci` / ``_field_and_gradient_eci`` (themselves
checked against the numpy IGRF and finite differences in test_kernels), evaluated trial by
trial; the lane functions must give the same numbers bit for bit, for full and partial blocks
and for an offset block start.
"""

from __future__ import annotations

import numpy as np
import pytest

from odad.dynamics.geomag import IGRFModel
from odad.kernels.attitude import _field_and_gradient_eci, _field_eci
from odad.kernels.core import earth_rotation, field_and_gradient, field_tables, rotate
from odad.kernels.lanes import LANES, field_and_gradient_eci_lanes, field_eci_lanes, lane_scratch


def _positions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    x = np.zeros((n, 6))
    x[:, :3] = u * rng.uniform(6.6e6, 7.6e6, (n, 1))
    x[:, 3:] = rng.standard_normal((n, 3))  # velocities: ignored, rows as the kernels' states
    return x


@pytest.mark.parametrize("degree", [10, 13])
def test_lanes_equal_the_one_trial_field_bit_for_bit(degree):
    f = field_tables(IGRFModel(degree, 2025.0))
    T, V = lane_scratch(f)
    S = np.zeros((8, LANES))
    Rm = np.zeros((3, 3))
    earth_rotation(np.array([1.234, 7.292115e-5]), 4321.0, Rm)
    n = 2 * LANES + 5  # two full blocks and a partial one
    x = _positions(n, degree)
    B1, B2, G2 = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3))  # one trial at a time
    B3, B4, G4 = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3))  # side by side
    B5, G5, B6, G6 = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3))  # ECEF
    r_e = np.zeros(3)
    for b in range(n):
        _field_eci(Rm, x[b, :3], f, B1[b])
        _field_and_gradient_eci(Rm, x[b, :3], f, B2[b], G2[b])
        rotate(Rm, x[b, :3], r_e)
        field_and_gradient(r_e, f, B5[b], G5[b])
    for b0 in range(0, n, LANES):
        nb = min(LANES, n - b0)
        field_eci_lanes(Rm, x, b0, nb, f, T, V, B3)
        field_and_gradient_eci_lanes(Rm, x, b0, nb, f, T, V, S, B4, G4)
        field_and_gradient_eci_lanes(Rm, x, b0, nb, f, T, V, S, B6, G6, True)
    assert np.array_equal(B3, B1)
    assert np.array_equal(B4, B2)
    assert np.array_equal(G4, G2)
    assert np.array_equal(B6, B5) and np.array_equal(G6, G5)
    assert np.linalg.norm(B1, axis=1).min() > 1e-5 and np.abs(G2).max() > 1e-12  # a real field, not zeros


def test_a_block_leaves_the_other_rows_alone():
    f = field_tables(IGRFModel(10, 2025.0))
    T, V = lane_scratch(f)
    Rm = np.eye(3)
    x = _positions(10, 3)
    out = np.full((10, 3), 7.0)
    field_eci_lanes(Rm, x, 4, 3, f, T, V, out)
    assert np.all(out[:4] == 7.0) and np.all(out[7:] == 7.0) and np.all(out[4:7] != 7.0)
