r"""Beacon camera: line-of-sight unit vectors from a deputy's camera to point beacons on a chief.

Geometry and conventions (VISNAV-type sensor: Junkins, Hughes, Wazni & Pariyapong 1999,
"Vision-based navigation for rendezvous, docking and proximity operations", AAS 99-021;
Crassidis, Alonso & Junkins 2000, "Optimal attitude and position determination from
line-of-sight measurements", J. Astronaut. Sci. 48(2-3); Kim, Crassidis, Cheng, Fosbury &
Junkins 2007, "Kalman filtering for relative spacecraft attitude and position estimation",
J. Guid. Control Dyn. 30(1))
-----------------------------------------------------------------------------------------
Frames

* **C** -- chief body frame, origin at the chief's centre of mass (CoM).
* **D** -- deputy body frame, origin at the deputy's CoM.
* **S** -- camera (sensor) frame, origin at the camera's optical centre.  ``S = D`` (same
  axes) unless a mounting quaternion ``q_SD`` is given (``v_S = A(q_SD) v_D``).

Quantities (SI: m, rad)

* ``b_i`` (``(N, 3)``) -- beacon i's position relative to the chief CoM, chief axes C
  (fixed on the chief, e.g. :func:`beacon_layout`).
* ``n_i`` (``(N, 3)``, optional) -- beacon i's outward normal, chief axes C.
* ``c`` (``(3,)``, ``offset_m``) -- camera optical centre relative to the deputy CoM, deputy
  axes D.
* **Relative position** ``ρ`` (``(B, 3)``) -- the position of the **chief CoM relative to the
  deputy CoM**, ``ρ = r_chief − r_deputy``, in **deputy axes D**.  This one convention is used
  throughout :mod:`odad.sensors.beacon_camera`, :mod:`odad.analysis.fisher` and
  :mod:`odad.analysis.pose_solver`.
* **Relative attitude** ``q_DC`` (``(B, 4)``) -- scalar-last quaternion whose attitude matrix
  maps chief components to deputy components, ``v_D = A(q_DC) v_C``
  (convention of :mod:`odad.dynamics.quaternion`; ``q_DC = q_DI ⊗ q_CI*``).

Line of sight from the camera to beacon i, deputy axes::

    a_i = A(q_DC) b_i                  (beacon relative to the chief CoM, D axes)
    d_i = ρ + a_i − c                  (camera → beacon, D axes)   [m]
    u_i = d_i / |d_i|,   u_i^S = A(q_SD) u_i                        (unit vector, S axes)

``b_i ≠ 0`` and ``c ≠ 0`` are what couples relative attitude into the measurement (M10:
beacons off the centre of mass): with ``b_i = c = 0`` every beacon would be seen along ρ.

Error state (6): ``x = [δρ, δθ]`` with ``ρ = ρ̂ + δρ`` [m, D axes] and the multiplicative
attitude error ``q_DC = δq(δθ) ⊗ q̂_DC`` [rad, D axes], so ``A(q_DC) ≈ (I₃ − [δθ×]) A(q̂_DC)``
(Markley & Crassidis 2014, *Fundamentals of Spacecraft Attitude Determination and Control*,
sec. 6.2).

Derivatives (exact at ``x = 0``; ``δq(φ)`` the rotation-vector quaternion, so
``A(δq(φ)) = exp(−[φ×]) = I − [φ×] + ½[φ×]² − …``)::

    d(x) = d̂ + δρ + [â×] δθ + ½ δθ × (δθ × â) + O(|δθ|³)
    ∂d/∂x = D = [I₃, [â×]]                                        (3 × 6)
    ∂²d_j/∂δθ_a∂δθ_b = ½ (δ_ja â_b + â_a δ_jb) − â_j δ_ab          (zero in the δρ rows/cols)

    ∂u/∂d = M = (I₃ − u uᵀ)/r,    r = |d|
    ∂²u_k/∂d_j∂d_l = −(δ_kj u_l + δ_kl u_j + δ_jl u_k − 3 u_k u_j u_l)/r²

    H = ∂u/∂x = M D = [M, ([â×] − u (u × â)ᵀ)/r]                   (3 × 6, uᵀ H = 0)
    ∂²u_k/∂x_a∂x_b = −(D_ka w_b + w_a D_kb + u_k (DᵀD)_ab − 3 u_k w_a w_b)/r²
                     + [θθ block] ½ (m_k âᵀ + â m_kᵀ) − (M â)_k I₃,

with ``w = Dᵀ u = [u; u × â]``, ``DᵀD = [[I, [â×]], [−[â×], |â|² I − â âᵀ]]`` and ``m_k`` the
k-th row of ``M``.  Generalised Rodrigues parameters with ``δp ≈ δθ`` (Gibbs, MRP×4, ...)
agree with the rotation vector to second order, so the Hessian holds for them too.

A Gauss second-order filter (Gelb 1974, *Applied Optimal Estimation*, sec. 6.3) uses the
Hessians ``G_k = ∂²u_k/∂x²`` in its predicted measurement ``û_k + ½ tr(G_k P)`` and
innovation covariance ``H P Hᵀ + R + ½ [tr(G_k P G_l P)]_kl``.

Measurement noise (QUEST model; Shuster & Oh 1981, "Three-axis attitude determination from
vector observations", J. Guid. Control 4(1)): small-angle noise perpendicular to the true
LOS, ``σ`` = ``noise_rad`` [rad] 1σ per perpendicular axis, renormalised::

    ỹ_i = (u_i + e_i)/|u_i + e_i|,   e_i = σ (n_i − (n_i·u_i) u_i),   n_i ~ N(0, I₃)

with covariance ``R_i = σ² (I₃ − u_i u_iᵀ)`` (rank 2).  A filter uses it either through its
pseudo-inverse ``R_i⁺ = σ⁻² (I₃ − u_i u_iᵀ)`` (and since ``(I − u uᵀ) H_i = H_i`` the
information is ``σ⁻² H_iᵀ H_i``), or by projecting residual and Jacobian onto the 2-D tangent
plane, ``z_i = T_i (ỹ_i − û_i)``, ``H_i^T = T_i H_i``, ``R = σ² I₂`` with ``T_i``
(:func:`tangent_basis`) a 2 × 3 orthonormal basis ⊥ ``û_i``; or, in an EKF, the full-rank
surrogate ``σ² I₃`` (Shuster & Oh 1981; M&C sec. 6.2.4).

Visibility: beacon i is seen when it is inside the half-cone ``fov_half_angle_rad`` about
the boresight (S axes) and, if it has a normal, when that normal faces the camera,
``n_i · (camera − beacon) > 0``, i.e. ``(A(q_DC) n_i) · d_i < 0``.  A zero normal means
"no normal" (always visible).  Occlusion by the chief's body is not modelled otherwise.

Batch invariance: everything is element-wise over ``(B, N)`` (no BLAS matmul or einsum
over the batch), so a trial's result is bit-identical whatever the number of trials.
"""

from __future__ import annotations

import math

import numpy as np

from odad.dynamics.quaternion import quat_normalize, quat_rotate, skew
from odad.dynamics.vec3 import cross as _cross
from odad.dynamics.vec3 import dot as _dot

__all__ = [
    "BeaconCamera",
    "LAYOUTS",
    "beacon_layout",
    "beacon_normals",
    "los_hessian",
    "los_jacobian",
    "los_vectors",
    "tangent_basis",
    "unit_vector_covariance",
]

LAYOUTS = ("ring", "cross", "tetrahedron", "random")


def _f(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., :, None] * b[..., None, :]


def _rotate_each(q: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A(q) b_i`` (``(..., N, 3)``) for quaternions ``q`` ``(..., 4)`` and vectors ``b``
    ``(N, 3)`` or ``(..., N, 3)``: :func:`quat_rotate` of ``q[..., None, :]`` and ``b``, computed
    with the vector axis leading so that every elementwise operation runs over the long axis of
    the poses (sigma points × trials) instead of over the N vectors (the same operations on the
    same numbers: identical results, ≈ 2× faster at N = 4)."""
    pad = max(q.ndim - 1 - (b.ndim - 2), 0)
    b = b.reshape((1,) * pad + b.shape)
    nd = b.ndim
    lead = b.transpose((nd - 2, *range(nd - 2), nd - 1))  # (N, ..., 3)
    a = quat_rotate(q[None], lead)
    nd = a.ndim
    return a.transpose((*range(1, nd - 1), 0, nd - 1))


def _geometry(rho, q_DC, beacons, offset_m):
    """``a_i = A(q) b_i`` and ``d_i = ρ + a_i − c`` (``(..., N, 3)``, D axes)."""
    rho, q, b, c = _f(rho), _f(q_DC), _f(beacons), _f(offset_m)
    if b.ndim < 2 or b.shape[-1] != 3:
        raise ValueError(f"beacons must have shape (N, 3) or (B, N, 3), got {b.shape}")
    a = _rotate_each(q, b)
    d = (a + rho[..., None, :]) - c
    return a, d


def los_vectors(rho, q_DC, beacons, offset_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Unit lines of sight ``u_i`` and ranges ``r_i = |d_i|`` [m], deputy axes D.

    ``d_i = ρ + A(q_DC) b_i − c``, ``u_i = d_i/|d_i|`` (see the module docstring).
    ``rho`` ``(B, 3)`` [m], ``q_DC`` ``(B, 4)``, ``beacons`` ``(N, 3)`` or ``(B, N, 3)`` [m],
    ``offset_m`` ``(3,)`` [m].  Returns ``u`` ``(B, N, 3)`` and ``r`` ``(B, N)``.
    """
    _, d = _geometry(rho, q_DC, beacons, offset_m)
    r = np.sqrt(_dot(d, d))
    return d / r[..., None], r


def los_jacobian(rho, q_DC, beacons, offset_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(u (B, N, 3), H (B, N, 3, 6))``: LOS and ``H_i = ∂u_i/∂[δρ, δθ]`` in deputy axes::

        H_i = [ (I₃ − u_i u_iᵀ)/r_i ,  ([â_i×] − u_i (u_i × â_i)ᵀ)/r_i ]

    for ``ρ = ρ̂ + δρ`` [m] and ``q_DC = δq(δθ) ⊗ q̂_DC`` [rad] (Crassidis, Alonso & Junkins
    2000, eq. 9 in this module's sign convention).  ``u_iᵀ H_i = 0``.
    """
    a, d = _geometry(rho, q_DC, beacons, offset_m)
    r = np.sqrt(_dot(d, d))
    u = d / r[..., None]
    inv_r = (1.0 / r)[..., None, None]
    H = np.empty(u.shape[:-1] + (3, 6))
    H[..., :3] = (np.eye(3) - _outer(u, u)) * inv_r
    H[..., 3:] = (skew(a) - _outer(u, _cross(u, a))) * inv_r
    return u, H


def los_hessian(rho, q_DC, beacons, offset_m=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(u, H, G)`` with ``G`` (``(B, N, 3, 6, 6)``) the second derivatives
    ``G[..., k, a, b] = ∂²u_k/∂x_a∂x_b`` w.r.t. ``x = [δρ, δθ]`` (deputy axes)::

        G_kab = −(D_ka w_b + w_a D_kb + u_k (DᵀD)_ab − 3 u_k w_a w_b)/r²
                + (θθ block only)  ½ (M_ka' â_b' + â_a' M_kb') − (M â)_k δ_a'b'

    with ``D = [I₃, [â×]]``, ``w = Dᵀu``, ``M = (I₃ − u uᵀ)/r`` (derivation in the module
    docstring; second-order Taylor series of ``exp(−[δθ×])``).  Symmetric in ``(a, b)``.
    """
    a, d = _geometry(rho, q_DC, beacons, offset_m)
    r = np.sqrt(_dot(d, d))
    u = d / r[..., None]
    inv_r = 1.0 / r
    shape = u.shape[:-1]
    Sa = skew(a)
    M = (np.eye(3) - _outer(u, u)) * inv_r[..., None, None]
    H = np.empty(shape + (3, 6))
    H[..., :3] = M
    H[..., 3:] = (Sa - _outer(u, _cross(u, a))) * inv_r[..., None, None]
    # D = [I, [a×]],  w = Dᵀ u = [u, u × a],  DᵀD
    D = np.empty(shape + (3, 6))
    D[..., :3] = np.eye(3)
    D[..., 3:] = Sa
    w = np.concatenate([u, _cross(u, a)], axis=-1)
    DtD = np.empty(shape + (6, 6))
    DtD[..., :3, :3] = np.eye(3)
    DtD[..., :3, 3:] = Sa
    DtD[..., 3:, :3] = -Sa
    DtD[..., 3:, 3:] = _dot(a, a)[..., None, None] * np.eye(3) - _outer(a, a)
    uk = u[..., :, None, None]
    T = (
        D[..., :, :, None] * w[..., None, None, :]
        + w[..., None, :, None] * D[..., :, None, :]
        + uk * DtD[..., None, :, :]
        - 3.0 * uk * (w[..., None, :, None] * w[..., None, None, :])
    )
    G = -T * (inv_r * inv_r)[..., None, None, None]
    # curvature of the rotation, mapped through ∂u/∂d
    Ma = M[..., 0] * a[..., None, 0] + M[..., 1] * a[..., None, 1] + M[..., 2] * a[..., None, 2]
    rot = 0.5 * (M[..., :, :, None] * a[..., None, None, :] + a[..., None, :, None] * M[..., :, None, :])
    rot = rot - Ma[..., None, None] * np.eye(3)
    G[..., 3:, 3:] += rot
    return u, H, G


def tangent_basis(u: np.ndarray) -> np.ndarray:
    """Orthonormal 2 × 3 basis ``T`` (``(..., 2, 3)``) of the plane ⊥ the unit vector ``u``.

    ``T Tᵀ = I₂``, ``Tᵀ T = I₃ − u uᵀ``, ``T u = 0``.  Row 1 is ``u × e_k/|u × e_k|`` with
    ``e_k`` the axis of the smallest ``|u_k|`` (well conditioned), row 2 is ``u × row 1``.
    Projecting a LOS residual with ``T`` gives a 2-vector with covariance ``σ² I₂`` under the
    QUEST model (the tangent-plane form of ``σ² (I₃ − u uᵀ)``).
    """
    u = _f(u)
    ax = np.abs(u)
    k = np.where(
        (ax[..., 0] <= ax[..., 1]) & (ax[..., 0] <= ax[..., 2]), 0, np.where(ax[..., 1] <= ax[..., 2], 1, 2)
    )
    zero = np.zeros(u.shape[:-1])
    # u × e_k for k = 0, 1, 2
    c0 = np.stack([zero, u[..., 2], -u[..., 1]], axis=-1)
    c1 = np.stack([-u[..., 2], zero, u[..., 0]], axis=-1)
    c2 = np.stack([u[..., 1], -u[..., 0], zero], axis=-1)
    kk = k[..., None]
    t1 = np.where(kk == 0, c0, np.where(kk == 1, c1, c2))
    t1 = t1 / np.sqrt(_dot(t1, t1))[..., None]
    t2 = _cross(u, t1)
    return np.stack([t1, t2], axis=-2)


def unit_vector_covariance(u: np.ndarray, noise_rad) -> np.ndarray:
    """QUEST covariance ``σ² (I₃ − u uᵀ)`` [rad²] (``(..., 3, 3)``, rank 2) of a measured unit
    vector ``u`` (``(..., 3)``) with 1σ ``noise_rad`` per perpendicular axis (Shuster & Oh
    1981).  Singular by construction: use its pseudo-inverse ``σ⁻² (I₃ − u uᵀ)`` or the
    tangent-plane form ``T R Tᵀ = σ² I₂`` (:func:`tangent_basis`) in a filter.
    """
    u = _f(u)
    s2 = _f(noise_rad) ** 2
    return s2[..., None, None] * (np.eye(3) - _outer(u, u))


# ---------------------------------------------------------------- layouts
def beacon_layout(kind: str, count: int, size_m: float, *, seed: int = 0) -> np.ndarray:
    """Beacon positions ``b_i`` [m] (``(N, 3)``) in the chief frame C, relative to its CoM.

    * ``ring`` -- ``count`` beacons equally spaced on a circle of radius ``size_m`` in the
      chief x–y plane, ``b_i = size (cos 2πi/N, sin 2πi/N, 0)``, facing +z.
    * ``cross`` -- in the x–y plane on the four arms +x, +y, −x, −y (beacon i on arm
      ``i mod 4``, at radius ``size (⌊i/4⌋ + 1)/⌈N/4⌉``), facing +z.
    * ``tetrahedron`` -- 3-D for ``count ≥ 4`` (fewer: its first ``count`` vertices): the
      vertices of a regular tetrahedron of circumradius ``size_m`` (apex ``(0, 0, size)``,
      base triangle at ``z = −size/3``,
      radius ``size·2√2/3``, azimuths 0°, 120°, 240°); beacons 5.. on a second ring of
      radius ``size_m`` in the plane ``z = 0``, azimuths ``60° + 360° j/(N − 4)``.
    * ``random`` -- uniform in the cube ``[−size/2, size/2]³``, seeded (``seed``).

    Outward normals for the visibility test: :func:`beacon_normals`.
    """
    n = int(count)
    s = float(size_m)
    if kind not in LAYOUTS:
        raise ValueError(f"unknown beacon layout {kind!r}; choose one of {', '.join(LAYOUTS)}")
    if n < 1:
        raise ValueError(f"beacon count must be >= 1, got {count!r}")
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError(f"size_m must be a finite length > 0, got {size_m!r}")
    if kind == "ring":
        ang = 2.0 * np.pi * np.arange(n) / n
        return np.stack([s * np.cos(ang), s * np.sin(ang), np.zeros(n)], axis=-1)
    if kind == "cross":
        per_arm = -(-n // 4)
        arms = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        i = np.arange(n)
        radius = s * (i // 4 + 1) / per_arm
        return arms[i % 4] * radius[:, None]
    if kind == "tetrahedron":
        if n < 4:  # the first vertices (apex, then the base): planar, kept so count sweeps work
            return beacon_layout("tetrahedron", 4, s)[:n]
        rb = s * 2.0 * math.sqrt(2.0) / 3.0
        az = np.deg2rad([0.0, 120.0, 240.0])
        pts = [
            np.array([[0.0, 0.0, s]]),
            np.stack([rb * np.cos(az), rb * np.sin(az), np.full(3, -s / 3.0)], -1),
        ]
        extra = n - 4
        if extra:
            az2 = np.deg2rad(60.0) + 2.0 * np.pi * np.arange(extra) / extra
            pts.append(np.stack([s * np.cos(az2), s * np.sin(az2), np.zeros(extra)], axis=-1))
        return np.concatenate(pts, axis=0)
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.5 * s, 0.5 * s, (n, 3))


def beacon_normals(kind: str, positions: np.ndarray) -> np.ndarray:
    """Outward unit normals (``(N, 3)``, chief frame) for a layout of :func:`beacon_layout`:
    ``+z`` for the planar ``ring`` and ``cross``; radial ``b_i/|b_i|`` for ``tetrahedron`` and
    ``random`` (beacons on a convex body about the CoM; a beacon at the CoM gets the zero
    vector = always visible)."""
    p = _f(positions)
    if kind in ("ring", "cross"):
        return np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape).copy()
    if kind in ("tetrahedron", "random"):
        r = np.sqrt(_dot(p, p))
        return np.where(r[..., None] > 0.0, p / np.where(r > 0.0, r, 1.0)[..., None], 0.0)
    raise ValueError(f"unknown beacon layout {kind!r}; choose one of {', '.join(LAYOUTS)}")


# ---------------------------------------------------------------- sensor
class BeaconCamera:
    """Camera on the deputy measuring unit vectors to N beacons on the chief.

    Parameters
    ----------
    noise_rad : float
        1σ angular noise per axis perpendicular to each LOS [rad] (QUEST model).
    fov_half_angle_rad : float or None
        Half-cone field of view about ``boresight`` [rad], ``0 < · ≤ π``; ``None`` = no limit.
    boresight : (3,)
        Boresight direction in camera axes S (normalised).
    offset_m : (3,)
        Camera optical centre ``c`` relative to the deputy CoM, deputy axes [m].
    mounting_quat : (4,) or None
        ``q_SD`` (deputy axes → camera axes); ``None``: camera axes = deputy axes.

    Inputs of the methods: ``rho`` ``(B, 3)`` [m] chief CoM relative to deputy CoM in deputy
    axes, ``q_DC`` ``(B, 4)`` chief → deputy, ``beacons`` ``(N, 3)`` or ``(B, N, 3)`` [m] in
    chief axes (or ``(3,)``/``(4,)`` without the batch axis).  Outputs are in camera axes S.
    """

    name = "beacon_camera"
    __slots__ = ("noise_rad", "fov_half_angle_rad", "boresight", "offset_m", "mounting_quat")

    def __init__(
        self,
        noise_rad: float,
        fov_half_angle_rad: float | None,
        boresight=(0.0, 0.0, 1.0),
        offset_m=(0.0, 0.0, 0.0),
        mounting_quat=None,
    ) -> None:
        if not (math.isfinite(float(noise_rad)) and float(noise_rad) >= 0.0):
            raise ValueError(f"noise_rad must be a finite sigma >= 0 [rad], got {noise_rad!r}")
        if fov_half_angle_rad is not None and not 0.0 < float(fov_half_angle_rad) <= math.pi:
            raise ValueError(f"fov_half_angle_rad must be in (0, pi] or None, got {fov_half_angle_rad!r}")
        bs = _f(boresight).reshape(3)
        nb = float(np.sqrt(_dot(bs, bs)))
        if not (math.isfinite(nb) and nb > 0.0):
            raise ValueError(f"boresight must be a non-zero finite 3-vector, got {boresight!r}")
        c = _f(offset_m).reshape(3)
        if not np.all(np.isfinite(c)):
            raise ValueError(f"offset_m must be a finite 3-vector [m], got {offset_m!r}")
        self.noise_rad = float(noise_rad)
        self.fov_half_angle_rad = None if fov_half_angle_rad is None else float(fov_half_angle_rad)
        self.boresight = bs / nb
        self.offset_m = c
        self.mounting_quat = None if mounting_quat is None else quat_normalize(_f(mounting_quat).reshape(4))

    def __repr__(self) -> str:
        return (
            f"BeaconCamera(noise_rad={self.noise_rad:.4g}, fov_half_angle_rad={self.fov_half_angle_rad}, "
            f"boresight={self.boresight.tolist()}, offset_m={self.offset_m.tolist()})"
        )

    # -- frames
    def _to_camera(self, v: np.ndarray) -> np.ndarray:
        """Deputy-axes vectors ``(..., 3)`` → camera axes."""
        return v if self.mounting_quat is None else quat_rotate(self.mounting_quat, v)

    def to_deputy(self, v_S: np.ndarray) -> np.ndarray:
        """Camera-axes vectors ``(..., 3)`` → deputy axes (``A(q_SD)ᵀ v_S``)."""
        if self.mounting_quat is None:
            return _f(v_S)
        qc = self.mounting_quat.copy()
        qc[:3] = -qc[:3]
        return quat_rotate(qc, v_S)

    # -- model
    def predict(self, rho, q_DC, beacons) -> np.ndarray:
        """Predicted unit vectors ``u_i^S`` (``(B, N, 3)``, camera axes), no noise."""
        u, _ = los_vectors(rho, q_DC, beacons, self.offset_m)
        return self._to_camera(u)

    def predict_and_jacobian(self, rho, q_DC, beacons) -> tuple[np.ndarray, np.ndarray]:
        """``(u (B, N, 3), H (B, N, 3, 6))`` in camera axes, ``H = ∂u/∂[δρ, δθ]``
        (:func:`los_jacobian`, rows rotated by ``A(q_SD)``)."""
        u, H = los_jacobian(rho, q_DC, beacons, self.offset_m)
        if self.mounting_quat is None:
            return u, H
        return self._to_camera(u), np.swapaxes(self._to_camera(np.swapaxes(H, -1, -2)), -1, -2)

    def predict_jacobian_hessian(self, rho, q_DC, beacons) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(u, H, G)`` with the Hessian ``G`` (``(B, N, 3, 6, 6)``) of :func:`los_hessian`,
        camera axes."""
        u, H, G = los_hessian(rho, q_DC, beacons, self.offset_m)
        if self.mounting_quat is None:
            return u, H, G
        Hs = np.swapaxes(self._to_camera(np.swapaxes(H, -1, -2)), -1, -2)
        Gs = np.moveaxis(self._to_camera(np.moveaxis(G, -3, -1)), -1, -3)
        return self._to_camera(u), Hs, Gs

    def visible(self, rho, q_DC, beacons, normals=None) -> np.ndarray:
        """``(B, N)`` bool: inside the FOV cone and (with ``normals`` ``(N, 3)``, chief axes)
        facing the camera, ``(A(q_DC) n_i) · d_i < 0``; zero normals are always visible."""
        _, d = _geometry(rho, q_DC, beacons, self.offset_m)
        r = np.sqrt(_dot(d, d))
        ok = r > 0.0
        if self.fov_half_angle_rad is not None:
            u_s = self._to_camera(d / np.where(ok, r, 1.0)[..., None])
            ok = ok & (_dot(u_s, self.boresight) >= math.cos(self.fov_half_angle_rad))
        if normals is not None:
            nrm = _f(normals)
            n_d = _rotate_each(_f(q_DC), nrm)
            no_normal = _dot(nrm, nrm) == 0.0
            ok = ok & (no_normal | (_dot(n_d, d) < 0.0))
        return ok

    def measure(self, rho, q_DC, beacons, unit_noise, normals=None) -> tuple[np.ndarray, np.ndarray]:
        """Simulated measurement ``(ỹ (B, N, 3), visible (B, N))`` from the true pose and unit
        normals ``unit_noise`` (``(B, N, 3)``)::

            ỹ_i = (u_i + e_i)/|u_i + e_i|,   e_i = σ (n_i − (n_i·u_i) u_i)

        (camera axes).  Hidden beacons still get a finite vector: use the mask.
        """
        u = self.predict(rho, q_DC, beacons)
        n = _f(unit_noise)
        e = self.noise_rad * (n - _dot(n, u)[..., None] * u)
        y = u + e
        return y / np.sqrt(_dot(y, y))[..., None], self.visible(rho, q_DC, beacons, normals)

    def noise_covariance(self, u: np.ndarray) -> np.ndarray:
        """QUEST covariance ``σ² (I₃ − u uᵀ)`` (``(..., 3, 3)``, rank 2); see
        :func:`unit_vector_covariance` for how a filter uses it."""
        return unit_vector_covariance(u, self.noise_rad)
