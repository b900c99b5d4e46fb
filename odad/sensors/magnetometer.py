"""Magnetometer: simulation of body-frame measurements, and the field-magnitude model
used by attitude-independent orbit determination.

Frames: ECI (inertial), ECEF (Earth-fixed, rotated from ECI by GMST), body.
Units: field in tesla, positions in metres.
"""

from __future__ import annotations

import math

import numpy as np

from odad.dynamics.timeframes import rotate


class SampleClock:
    """Which simulation steps carry a sample of a sensor running at ``rate_hz``.

    Step k (time k·step_s) carries a sample when ⌊k·step_s·rate⌋ increases; step 0 is
    not sampled (the filter starts from its prior).
    """

    def __init__(self, rate_hz: float, step_s: float):
        self.rate_hz, self.step_s = float(rate_hz), float(step_s)

    def due(self, k: int) -> bool:
        if k <= 0:
            return False
        a = math.floor(k * self.step_s * self.rate_hz + 1e-9)
        b = math.floor((k - 1) * self.step_s * self.rate_hz + 1e-9)
        return a > b


class Magnetometer:
    """Three-axis magnetometer: ``z = B_body + bias + σ·n``, n ~ N(0, I₃), white.

    ``noise_T`` is the 1σ per axis (T); ``bias_T`` the constant bias (3,) in the body frame;
    ``faults`` an optional :class:`~odad.sensors.faults.FaultSchedule` applied on top.
    """

    name = "magnetometer"

    def __init__(self, noise_T: float, bias_T: np.ndarray, rate_hz: float, faults=None):
        self.noise_T = float(noise_T)
        self.bias_T = np.asarray(bias_T, dtype=float).reshape(3)
        self.rate_hz = float(rate_hz)
        self.faults = faults

    def measure(self, B_body_T: np.ndarray, unit_noise: np.ndarray, t: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """Simulated measurement ``(B, 3)`` from the true body-frame field ``(B, 3)`` at time
        ``t`` (s), and the availability mask ``(B,)`` (None = every trial has data)."""
        if self.faults:
            return self.faults.apply(t, B_body_T, self.bias_T, unit_noise)
        return B_body_T + self.bias_T + self.noise_T * unit_noise, None


class FieldMagnitudeModel:
    """Measurement model h(x) = |B(r)| for an orbit state x = [r (m), v (m/s)] in ECI.

    The magnitude of the field does not depend on attitude, which makes orbit
    determination from a magnetometer alone possible (Psiaki 1993; Shorshi &
    Bar-Itzhack 1995).  With B_E = field at R·r (R: ECI→ECEF at time t),

        ∂|B|/∂r = (B_Eᵀ G_E / |B|) R,     G_E = ∂B_E/∂r_E.

    ``sigma_T`` is the 1σ of |z| (for isotropic noise of σ per axis, σ_|B| ≈ σ).
    """

    def __init__(self, field, earth_rotation, sigma_T: float, state_dim: int = 6):
        self.field = field
        self.earth = earth_rotation
        self.R = np.array([[float(sigma_T) ** 2]])
        self.n = state_dim

    def predict(self, x: np.ndarray, t: float) -> np.ndarray:
        Rm = self.earth.eci_to_ecef(t)
        B = self.field.field_ecef(rotate(Rm, x[..., :3]))
        return np.linalg.norm(B, axis=-1, keepdims=True)

    def predict_and_jacobian(self, x: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        Rm = self.earth.eci_to_ecef(t)
        B, G = self.field.field_and_gradient_ecef(rotate(Rm, x[..., :3]))
        mag = np.linalg.norm(B, axis=-1, keepdims=True)
        dmag_dre = np.einsum("...i,...ij->...j", B, G) / mag
        H = np.zeros(x.shape[:-1] + (1, self.n))
        H[..., 0, :3] = rotate(Rm.T, dmag_dre)
        return mag, H

    def noise_covariance(self, x: np.ndarray, t: float) -> np.ndarray:
        return self.R
