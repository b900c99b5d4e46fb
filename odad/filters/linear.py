"""Linear-Gaussian models: the test problems on which every filter must equal the Kalman filter.

``LinearModel(F, Q, H, R)`` is both a process model (``x⁺ = F x + w``, ``w ~ N(0, Q)``) and a
measurement model (``z = H x + v``, ``v ~ N(0, R)``) of :mod:`odad.filters.base`, batched over
the leading axes of ``x``; either half may be left out.  Units are the caller's.
"""

from __future__ import annotations

import numpy as np


class LinearModel:
    """Constant matrices ``F`` (n × n), ``Q`` (n × n), ``H`` (m × n), ``R`` (m × m)."""

    def __init__(self, F=None, Q=None, H=None, R=None):
        self.F, self.Q, self.H, self.R = F, Q, H, R

    def propagate(self, x, t, dt):
        return x @ self.F.T

    def propagate_with_stm(self, x, t, dt):
        return x @ self.F.T, np.broadcast_to(self.F, x.shape[:-1] + self.F.shape)

    def process_noise(self, x, t, dt):
        return self.Q

    def predict(self, x, t):
        return x @ self.H.T

    def predict_and_jacobian(self, x, t):
        return x @ self.H.T, np.broadcast_to(self.H, x.shape[:-1] + self.H.shape)

    def noise_covariance(self, x, t):
        return self.R


def constant_velocity(q: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis of a constant-velocity point ``[p, v]`` driven by white acceleration of spectral
    density ``q``: its transition ``F`` and process noise ``Q`` over ``dt``."""
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return F, Q
