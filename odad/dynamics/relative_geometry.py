r"""Initial relative states of a two-satellite formation by separation geometry (M15).

Hill (LVLH) axes of the chief: x radial, y along-track, z orbit normal; positions [m],
velocities [m/s] relative to the chief, in the rotating frame.  The three geometries a
separation study compares, each a bounded (drift-free) Clohessy–Wiltshire motion of the
circular chief orbit with mean motion ``n`` [rad/s] (Clohessy & Wiltshire 1960; e.g.
Alfriend et al., *Spacecraft Formation Flying*, 2010, sec. 5.2)::

    x(t) = 4x₀ − 3x₀ cos nt + ẋ₀/n sin nt + 2ẏ₀/n (1 − cos nt)
    y(t) = y₀ + 6x₀ (sin nt − nt) − 2ẋ₀/n (1 − cos nt) + ẏ₀/n (4 sin nt − 3nt)
    z(t) = z₀ cos nt + ż₀/n sin nt

* ``along-track``: ``(0, −s, 0)`` at rest -- the deputy trails the chief on the same orbit
  (leader–follower; the separation stays ``s``, the relative position along the velocity);
* ``radial``: ``(s, 0, 0)`` with ``ẏ₀ = −2 n s`` (no drift): the 2:1 relative ellipse
  ``x = s cos nt``, ``y = −2 s sin nt`` (separation between ``s`` and ``2s``; radial at
  ``t = 0``, along-track a quarter orbit later) -- a different eccentricity / phase;
* ``cross-track``: ``(0, 0, s)`` at rest: ``z = s cos nt`` -- a different inclination / node;
  the separation passes through **zero** twice per orbit (every pure cross-track relative
  orbit does: ``z`` is a harmonic of the orbit frequency), where the relative measurement
  says nothing of the absolute orbits.
"""

from __future__ import annotations

import math

import numpy as np

from .constants import MU_EARTH

__all__ = ["GEOMETRIES", "hill_initial_state", "mean_motion"]

GEOMETRIES = ("along-track", "radial", "cross-track")


def hill_initial_state(geometry: str, separation_m: float, mean_motion_rad_s: float
                       ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``(position [m], velocity [m/s])`` of the deputy in the chief's Hill axes for the
    separation ``geometry`` (module docstring) with scale ``separation_m`` and the chief's
    mean motion ``mean_motion_rad_s``."""
    s, n = float(separation_m), float(mean_motion_rad_s)
    if not (math.isfinite(s) and s >= 0.0):
        raise ValueError(f"separation_m must be >= 0, got {separation_m!r}")
    if geometry == "along-track":
        return (0.0, -s, 0.0), (0.0, 0.0, 0.0)
    if geometry == "radial":
        return (s, 0.0, 0.0), (0.0, -2.0 * n * s, 0.0)
    if geometry == "cross-track":
        return (0.0, 0.0, s), (0.0, 0.0, 0.0)
    raise ValueError(f"geometry must be one of {', '.join(GEOMETRIES)}; got {geometry!r}")


def mean_motion(chief_x0) -> float:
    """Mean motion [rad/s] of the osculating point-mass orbit of ``chief_x0`` (6,) ECI [m, m/s]
    (vis-viva semi-major axis)."""
    x = np.asarray(chief_x0, dtype=float)
    r, v2 = float(np.linalg.norm(x[:3])), float(np.dot(x[3:], x[3:]))
    a = 1.0 / (2.0 / r - v2 / MU_EARTH)
    return float(np.sqrt(MU_EARTH / a**3))
