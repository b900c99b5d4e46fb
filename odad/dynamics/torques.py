r"""Disturbance torques: residual magnetic dipole and aerodynamic (flat plates / box).

Frames and conventions as :mod:`odad.dynamics.attitude`: ``q = q_BI`` (scalar last),
``v_B = A(q) v_I``; torques in body axes [N m]; the attitude error is ``q = dq(dtheta) (x) q_hat``
so that a body-frame vector moves as ``v_B + [v_B x] dtheta`` to first order.

Residual magnetic dipole
------------------------
A spacecraft with a net magnetic moment ``m`` [A m^2] (body axes; currents in harnesses and
panels, magnetised parts) in the field ``B`` [T] feels (Wertz 1978, *Spacecraft Attitude
Determination and Control*, sec. 17.2, eq. 17-26; Markley & Crassidis 2014, eq. 3.160)::

    tau = m x B_B
    d tau / d dtheta = [m x] [B_B x]          d tau / d B_B = [m x]

Aerodynamic torque
------------------
Free-molecular flat-plate model without shadowing and without lift (Wertz sec. 17.2,
eq. 17-12; Markley & Crassidis sec. 3.3.6.3, eqs. 3.167-3.168): plate ``i`` of area
``A_i``, outward unit normal ``n_i`` and centre of pressure ``c_i`` (its centroid, relative
to the centre of mass, body axes) in a flow of relative velocity ``v`` (the spacecraft's
velocity relative to the atmosphere, body axes) gets::

    F_i = -1/2 rho C_D A_i max(n_i . v, 0) v           ( = -1/2 rho C_D |v|^2 A_i cos(a_i) v_hat )
    tau = sum_i c_i x F_i
    d F_i / d v = -1/2 rho C_D A_i [(n_i . v) I + v n_i^T]   (exposed plates)
    d tau / d dtheta = (d tau / d v) [v x]

For a closed convex box the exposed faces give ``sum_i A_i max(n_i.v_hat, 0) n_i`` with
``A_i L_i = volume``, so the torque about the geometric centre vanishes: the centre of
pressure of a box is its centroid, and with the centre of mass at ``d`` from the centroid
``tau = -d x F`` with ``F = -1/2 rho C_D A_proj |v| v``,
``A_proj = L_y L_z |v_x| + L_x L_z |v_y| + L_x L_y |v_z|`` over ``|v|`` (closed form used
by the tests).  ``rho`` [kg/m^3] comes from a density model (e.g.
:class:`odad.dynamics.atmosphere.MsisDrag`'s or :class:`~odad.dynamics.gravity.ExponentialDrag`'s).

All inputs batched ``(..., 3)``; outputs ``(..., 3)`` and ``(..., 3, 3)``.
"""

from __future__ import annotations

import numpy as np

from .constants import OMEGA_EARTH
from .quaternion import quat_rotate, skew
from .timeframes import rotate
from .vec3 import cross

__all__ = [
    "AerodynamicTorque",
    "FlatPlates",
    "ResidualDipoleTorque",
    "aerodynamic_force_torque",
    "aerodynamic_torque_jacobian",
    "magnetic_dipole_torque",
    "magnetic_dipole_torque_jacobian",
]


# ----------------------------------------------------------------------------- magnetic
def magnetic_dipole_torque(dipole_Am2, b_body_T) -> np.ndarray:
    """``tau = m x B`` [N m] for a body dipole ``m`` [A m^2] and the body-frame field [T]."""
    return cross(np.asarray(dipole_Am2, dtype=float), np.asarray(b_body_T, dtype=float))


def magnetic_dipole_torque_jacobian(dipole_Am2, b_body_T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tau, d tau/d dtheta = [m x][B x], d tau/d B_B = [m x])`` (module docstring)."""
    m = np.asarray(dipole_Am2, dtype=float)
    b = np.asarray(b_body_T, dtype=float)
    sm = skew(np.broadcast_to(m, np.broadcast_shapes(m.shape, b.shape)))
    return cross(m, b), sm @ skew(b), sm


class ResidualDipoleTorque:
    """Torque model ``tau = m x A(q) R^T B_E(R r)`` for :class:`RigidBodyAttitude`.

    Call as ``torque(q, w, t, r_eci)`` (``extra`` = ECI position [m], as for the gravity
    gradient).  ``field`` is any model with ``field_ecef(r_ecef)`` [T] (IGRF, a dipole, or a
    sum of main, external and crustal fields); ``earth`` an
    :class:`~odad.dynamics.timeframes.EarthRotation` (R = ECI -> ECEF at ``t``).
    ``dipole_Am2`` is ``(3,)`` or per trial ``(B, 3)``.  Provides :meth:`jacobian`.
    """

    __slots__ = ("dipole_Am2", "field", "earth")

    def __init__(self, dipole_Am2, field, earth) -> None:
        self.dipole_Am2 = np.asarray(dipole_Am2, dtype=float)
        if self.dipole_Am2.shape[-1:] != (3,):
            raise ValueError(f"dipole_Am2 must have shape (3,) or (B, 3), got {self.dipole_Am2.shape}")
        self.field = field
        self.earth = earth

    def __repr__(self) -> str:
        return f"ResidualDipoleTorque(dipole_Am2={self.dipole_Am2.tolist()}, field={self.field!r})"

    def field_body(self, q: np.ndarray, t: float, r_eci: np.ndarray) -> np.ndarray:
        """``B_B = A(q) R^T B_E(R r)`` [T]."""
        if r_eci is None:
            raise ValueError("the magnetic torque needs the ECI position r_eci [m]")
        R = self.earth.eci_to_ecef(float(t))
        b_eci = rotate(R.T, self.field.field_ecef(rotate(R, np.asarray(r_eci, dtype=float))))
        return quat_rotate(q, b_eci)

    def __call__(self, q: np.ndarray, w: np.ndarray, t: float, r_eci: np.ndarray) -> np.ndarray:
        return magnetic_dipole_torque(self.dipole_Am2, self.field_body(q, t, r_eci))

    def jacobian(self, q: np.ndarray, w: np.ndarray, t: float, r_eci: np.ndarray):
        """``(d tau/d dtheta (..., 3, 3), None)`` -- no dependence on the rate."""
        return magnetic_dipole_torque_jacobian(self.dipole_Am2, self.field_body(q, t, r_eci))[1], None


# ----------------------------------------------------------------------------- aerodynamic
class FlatPlates:
    """A set of flat plates: outward normals ``(k, 3)`` (unit), areas ``(k,)`` [m^2] and
    centres of pressure ``(k, 3)`` [m] relative to the centre of mass, body axes."""

    __slots__ = ("normals", "areas_m2", "centres_m")

    def __init__(self, normals, areas_m2, centres_m) -> None:
        n = np.array(normals, dtype=float).reshape(-1, 3)
        a = np.array(areas_m2, dtype=float).reshape(-1)
        c = np.array(centres_m, dtype=float).reshape(-1, 3)
        if not (n.shape[0] == a.shape[0] == c.shape[0]):
            raise ValueError("normals, areas_m2 and centres_m must describe the same number of plates")
        if np.any(a < 0) or not np.allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-12):
            raise ValueError("plate areas must be >= 0 and normals unit vectors")
        for x in (n, a, c):
            x.setflags(write=False)
        self.normals, self.areas_m2, self.centres_m = n, a, c

    @classmethod
    def box(cls, size_m, com_offset_m=(0.0, 0.0, 0.0)) -> FlatPlates:
        """Rectangular box of edge lengths ``(L_x, L_y, L_z)`` [m], faces along the body axes,
        centre of mass at ``com_offset_m`` from the geometric centre (body axes)."""
        L = np.asarray(size_m, dtype=float).reshape(3)
        d = np.asarray(com_offset_m, dtype=float).reshape(3)
        normals, areas, centres = [], [], []
        for axis in range(3):
            o1, o2 = [k for k in range(3) if k != axis]
            for sign in (1.0, -1.0):
                e = np.zeros(3)
                e[axis] = sign
                normals.append(e)
                areas.append(L[o1] * L[o2])
                centres.append(sign * 0.5 * L[axis] * np.eye(3)[axis] - d)
        return cls(normals, areas, centres)

    def __repr__(self) -> str:
        return f"FlatPlates({self.areas_m2.size} plates, total area {self.areas_m2.sum():.4g} m^2)"


def _plate_terms(plates: FlatPlates, v: np.ndarray):
    """``n_i . v`` clipped at 0, ``(..., k)``."""
    nv = v[..., None, 0] * plates.normals[:, 0] + v[..., None, 1] * plates.normals[:, 1]
    nv = nv + v[..., None, 2] * plates.normals[:, 2]
    return np.maximum(nv, 0.0)


def aerodynamic_force_torque(plates: FlatPlates, rho, v_rel_body, cd=2.2) -> tuple[np.ndarray, np.ndarray]:
    """Aerodynamic force [N] and torque about the centre of mass [N m], body axes.

    ``rho`` [kg/m^3] scalar or ``(...)``; ``v_rel_body`` ``(..., 3)`` [m/s] the velocity of
    the spacecraft relative to the atmosphere in body axes; ``cd`` [-] scalar or ``(...)``.
    """
    v = np.asarray(v_rel_body, dtype=float)
    k = 0.5 * np.asarray(rho, dtype=float) * np.asarray(cd, dtype=float)  # (...)
    w = _plate_terms(plates, v) * plates.areas_m2  # A_i max(n_i . v, 0), (..., k)
    # F = -k sum_i w_i v ;  tau = sum_i c_i x F_i = -k (sum_i w_i c_i) x v
    s = w.sum(axis=-1)
    wc = w[..., 0:1] * plates.centres_m[0]
    for i in range(1, plates.areas_m2.size):
        wc = wc + w[..., i : i + 1] * plates.centres_m[i]
    kk = k[..., None] if np.ndim(k) else k
    force = -(kk * s[..., None]) * v
    torque = -kk * cross(wc, v)
    return force, torque


def aerodynamic_torque_jacobian(plates: FlatPlates, rho, v_rel_body, cd=2.2):
    """``(tau, d tau/d v (..., 3, 3), d tau/d dtheta (..., 3, 3))`` (module docstring);
    ``d tau / d dtheta = (d tau / d v) [v x]`` since the body-frame flow moves as
    ``v + [v x] dtheta``."""
    v = np.asarray(v_rel_body, dtype=float)
    k = 0.5 * np.asarray(rho, dtype=float) * np.asarray(cd, dtype=float)
    nv = _plate_terms(plates, v)
    exposed = nv > 0.0
    _, tau = aerodynamic_force_torque(plates, rho, v, cd)
    dtau = np.zeros(v.shape + (3,))
    eye = np.eye(3)
    for i in range(plates.areas_m2.size):
        a = plates.areas_m2[i] * exposed[..., i]
        n = plates.normals[i]
        dF = -(a * nv[..., i])[..., None, None] * eye - a[..., None, None] * (v[..., :, None] * n)
        dtau = dtau + skew(plates.centres_m[i]) @ dF
    kk = k[..., None, None] if np.ndim(k) else k
    dtau = kk * dtau
    return tau, dtau, dtau @ skew(v)


class AerodynamicTorque:
    """Torque model for :class:`RigidBodyAttitude` with ``extra = (r_eci, v_eci)``.

    ``density(r_eci, t) -> rho`` [kg/m^3] (e.g. ``MsisDrag(...).density`` or
    ``lambda r, t: ExponentialDrag().density(ExponentialDrag().altitude(r))``); the flow in
    body axes is ``A(q) (v - omega x r)`` (co-rotating atmosphere).  Provides :meth:`jacobian`.
    """

    __slots__ = ("plates", "density", "cd", "omega")

    def __init__(self, plates: FlatPlates, density, cd=2.2, omega: float = OMEGA_EARTH) -> None:
        self.plates = plates
        self.density = density
        self.cd = np.asarray(cd, dtype=float)
        self.omega = float(omega)

    def __repr__(self) -> str:
        return f"AerodynamicTorque({self.plates!r}, cd={self.cd})"

    def wind(self, r, v, t) -> tuple[np.ndarray, np.ndarray]:
        """The attitude-free part: density ``rho`` [kg/m^3] ``(...)`` and the velocity relative to
        the co-rotating atmosphere ``v - omega x r`` [m/s] (ECI) at ``r``, ``v`` and ``t`` [s]
        (a caller holding the orbit fixed over several attitude steps evaluates it once)."""
        r = np.asarray(r, dtype=float)
        vr = np.array(v, dtype=float, copy=True)
        vr[..., 0] += self.omega * r[..., 1]
        vr[..., 1] -= self.omega * r[..., 0]
        return self.density(r, t), vr

    def torque_in_wind(self, q, rho, v_rel_eci) -> np.ndarray:
        """Body torque [N m] at attitude ``q`` in the wind of :meth:`wind`."""
        return aerodynamic_force_torque(self.plates, rho, quat_rotate(q, v_rel_eci), self.cd)[1]

    def _wind_of(self, t, extra):
        if extra is None or len(extra) != 2:
            raise ValueError("the aerodynamic torque needs extra = (r_eci [m], v_eci [m/s])")
        return self.wind(*extra, t)

    def _flow(self, q, t, extra):
        rho, vr = self._wind_of(t, extra)
        return rho, quat_rotate(q, vr)

    def __call__(self, q, w, t, extra) -> np.ndarray:
        return self.torque_in_wind(q, *self._wind_of(t, extra))

    def jacobian(self, q, w, t, extra):
        """``(d tau/d dtheta, None)``."""
        rho, vb = self._flow(q, t, extra)
        return aerodynamic_torque_jacobian(self.plates, rho, vb, self.cd)[2], None
