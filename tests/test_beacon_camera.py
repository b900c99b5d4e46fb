"""Beacon camera (odad.sensors.beacon_camera): LOS geometry against an independent scipy
computation, Jacobian and Hessian w.r.t. [drho, dtheta] against central differences (with
and without camera offset / mounting rotation), unit norm and noise statistics, FOV and
back-facing visibility, layouts, tangent-plane noise model, and batch invariance."""

from __future__ import annotations

import numpy as np
import pytest
from batchcheck import assert_batch_invariant
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from odad.dynamics import quaternion as Q
from odad.sensors.beacon_camera import (
    BeaconCamera,
    beacon_layout,
    beacon_normals,
    los_hessian,
    los_jacobian,
    los_vectors,
    tangent_basis,
    unit_vector_covariance,
)

RNG = np.random.default_rng(11)
FLIP_X = Q.quat_from_rotvec(np.array([np.pi, 0.0, 0.0]))  # chief faces the camera (+z ring → −z)


def _poses(n, rng, rng_m=(3.0, 8.0)):
    """Chief in front of the deputy camera (+z), random relative attitudes."""
    rho = rng.standard_normal((n, 3)) * 0.6
    rho[:, 2] = rng.uniform(*rng_m, n)
    q = Q.quat_normalize(rng.standard_normal((n, 4)))
    return rho, q


def _u_of_x(cam, rho, q, b):
    """u(x) for the error state x = [drho, dtheta]: rho + drho, dq(dtheta) x q."""

    def f(x):
        return cam.predict(rho + x[..., :3], Q.quat_multiply(Q.quat_from_rotvec(x[..., 3:]), q), b)

    return f


def _fd_jac_hess(f, h_jac=1e-6, h_hess=1e-4):
    J, G = [], []
    for a in range(6):
        ea = np.zeros(6)
        ea[a] = h_jac
        J.append((f(ea) - f(-ea)) / (2 * h_jac))
        row = []
        for b in range(6):
            pa, pb = np.zeros(6), np.zeros(6)
            pa[a], pb[b] = h_hess, h_hess
            row.append((f(pa + pb) - f(pa - pb) - f(-pa + pb) + f(-pa - pb)) / (4 * h_hess * h_hess))
        G.append(np.stack(row, axis=-1))
    return np.stack(J, axis=-1), np.stack(G, axis=-2)


CAMERAS = {
    "no-offset": BeaconCamera(1e-3, None),
    "offset": BeaconCamera(1e-3, None, offset_m=(0.4, -0.3, 0.8)),
    "offset+mount": BeaconCamera(
        1e-3, None, offset_m=(-0.2, 0.5, 0.3), mounting_quat=Q.quat_from_rotvec(np.array([0.3, -0.5, 1.1]))
    ),
}


@pytest.mark.parametrize("name", list(CAMERAS))
def test_jacobian_and_hessian_match_central_differences(name):
    cam = CAMERAS[name]
    rho, q = _poses(6, RNG)
    b = beacon_layout("random", 5, 2.0, seed=3)
    u, H, G = cam.predict_jacobian_hessian(rho, q, b)
    u2, H2 = cam.predict_and_jacobian(rho, q, b)
    np.testing.assert_array_equal(u, u2)
    np.testing.assert_array_equal(H, H2)
    np.testing.assert_array_equal(u, cam.predict(rho, q, b))
    Jfd, Gfd = _fd_jac_hess(_u_of_x(cam, rho, q, b))
    assert np.abs(H).max() > 0.05 and np.abs(H[..., 3:]).max() > 0.02  # attitude columns matter
    np.testing.assert_allclose(H, Jfd, rtol=0, atol=1e-9)
    assert np.abs(G[..., 3:, 3:]).max() > 0.01 and np.abs(G[..., :3, :3]).max() > 0.005
    np.testing.assert_allclose(G, Gfd, rtol=0, atol=2e-7)
    np.testing.assert_array_equal(G, np.swapaxes(G, -1, -2))
    # the LOS Jacobian is tangent: u^T H = 0
    uH = np.sum(u[..., :, None] * H, axis=-2)
    np.testing.assert_allclose(uH, 0.0, atol=1e-15)


def test_predict_against_scipy_rotation_and_offset():
    rho, q = _poses(8, RNG)
    b = beacon_layout("tetrahedron", 6, 1.2)
    c = np.array([0.1, 0.2, -0.4])
    q_sd = Q.quat_from_rotvec(np.array([0.2, 0.1, -0.7]))
    cam = BeaconCamera(1e-3, None, offset_m=c, mounting_quat=q_sd)
    A_dc = Rotation.from_quat(q).inv().as_matrix()  # v_D = A v_C (passive)
    A_sd = Rotation.from_quat(q_sd).inv().as_matrix()
    d = np.stack([A_dc @ bi for bi in b], axis=1) + rho[:, None, :] - c
    u_ref = (d / np.linalg.norm(d, axis=-1, keepdims=True)) @ A_sd.T
    np.testing.assert_allclose(cam.predict(rho, q, b), u_ref, atol=1e-14)
    u_d, r = los_vectors(rho, q, b, c)
    np.testing.assert_allclose(r, np.linalg.norm(d, axis=-1), rtol=1e-14)
    np.testing.assert_allclose(cam.to_deputy(cam.predict(rho, q, b)), u_d, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(u_ref, axis=-1), 1.0, atol=1e-15)


def test_offsets_couple_attitude_into_the_los():
    """Beacons at the chief CoM and no camera offset: attitude is invisible (zero columns);
    an offset beacon makes it visible."""
    rho, q = _poses(3, RNG)
    _, H = los_jacobian(rho, q, np.zeros((2, 3)))
    np.testing.assert_array_equal(H[..., 3:], 0.0)
    _, H = los_jacobian(rho, q, np.array([[0.5, 0.0, 0.0]]))
    assert np.abs(H[..., 3:]).max() > 1e-3


def test_measurement_unit_norm_and_perpendicular_noise_statistics():
    """angle(y, u)^2/sigma^2 summed is chi2(2 n): sigma per perpendicular axis (small angle)."""
    sigma = 1e-3
    cam = BeaconCamera(sigma, None)
    rho, q = _poses(4000, RNG, rng_m=(5.0, 30.0))
    b = beacon_layout("ring", 4, 1.0)
    y, vis = cam.measure(rho, q, b, RNG.standard_normal((4000, 4, 3)))
    assert vis.all()
    np.testing.assert_allclose(np.linalg.norm(y, axis=-1), 1.0, atol=1e-15)
    u = cam.predict(rho, q, b)
    ang = np.arctan2(np.linalg.norm(np.cross(u, y), axis=-1), np.sum(u * y, axis=-1))
    n = ang.size
    stat = np.sum(np.tan(ang) ** 2) / sigma**2  # gnomonic: tan(angle) is the Gaussian radius
    assert chi2.ppf(1e-4, 2 * n) < stat < chi2.ppf(1 - 1e-4, 2 * n)
    # tangent-plane components: zero mean, covariance sigma^2 I2, uncorrelated
    z = np.sum(tangent_basis(u) * y[..., None, :], axis=-1).reshape(-1, 2)
    C = np.cov(z.T) / sigma**2
    np.testing.assert_allclose(C, np.eye(2), atol=0.03)
    np.testing.assert_allclose(z.mean(axis=0) / sigma, 0.0, atol=0.03)


def test_noise_covariance_and_tangent_basis():
    u = RNG.standard_normal((50, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    u[0] = [0.0, 0.0, 1.0]
    u[1] = [-1.0, 0.0, 0.0]
    T = tangent_basis(u)
    np.testing.assert_allclose(T @ np.swapaxes(T, -1, -2), np.broadcast_to(np.eye(2), (50, 2, 2)), atol=1e-15)
    np.testing.assert_allclose(np.sum(T * u[:, None, :], axis=-1), 0.0, atol=1e-15)
    sigma = 2e-4
    R = BeaconCamera(sigma, None).noise_covariance(u)
    np.testing.assert_allclose(R, unit_vector_covariance(u, sigma), rtol=0, atol=0)
    np.testing.assert_allclose(np.swapaxes(T, -1, -2) @ T * sigma**2, R, atol=1e-22)
    assert (np.linalg.matrix_rank(R, tol=1e-3 * sigma**2) == 2).all()
    Rp = np.linalg.pinv(R, rcond=1e-10)
    np.testing.assert_allclose(Rp * sigma**2, np.eye(3) - u[:, :, None] * u[:, None, :], atol=1e-9)


# ---------------------------------------------------------------- visibility
def test_field_of_view_mask():
    """Beacons at known angles off the boresight; a 10 deg half-cone keeps those inside,
    also through a mounting rotation (camera boresight along deputy +x)."""
    L = 10.0
    ang = np.deg2rad([0.0, 5.0, 9.9, 10.1, 30.0])
    b = np.stack([L * np.tan(ang), np.zeros(5), np.zeros(5)], axis=-1)
    cam = BeaconCamera(1e-3, np.deg2rad(10.0))
    vis = cam.visible(np.array([0.0, 0.0, L]), Q.quat_identity(), b)
    assert vis.tolist() == [True, True, True, False, False]
    # boresight +z of the camera = deputy +x  (A(q_SD) e_x = e_z)
    q_sd = Q.quat_from_rotvec(np.array([0.0, np.pi / 2, 0.0]))
    np.testing.assert_allclose(Q.quat_rotate(q_sd, np.array([1.0, 0, 0])), [0, 0, 1], atol=1e-15)
    cam2 = BeaconCamera(1e-3, np.deg2rad(10.0), mounting_quat=q_sd)
    b2 = np.stack([np.zeros(5), L * np.tan(ang), np.zeros(5)], axis=-1)
    assert cam2.visible(np.array([L, 0.0, 0.0]), Q.quat_identity(), b2).tolist() == [True] * 3 + [False] * 2
    # behind the camera is never in a < 90 deg cone
    assert not cam.visible(np.array([0.0, 0.0, -L]), Q.quat_identity(), b).any()


def test_back_facing_beacons_are_hidden():
    cam = BeaconCamera(1e-3, None, offset_m=(0.0, 0.0, 0.3))
    b = beacon_layout("ring", 6, 1.0)
    nrm = beacon_normals("ring", b)
    rho = np.array([0.2, -0.1, 15.0])
    # ring faces +z (chief axes) = away from a camera on the deputy's -z side of the chief
    assert not cam.visible(rho, Q.quat_identity(), b, nrm).any()
    assert cam.visible(rho, FLIP_X, b, nrm).all()
    assert cam.visible(rho, Q.quat_identity(), b).all()  # no normals: always visible
    # zero normal = no normal
    nrm0 = nrm.copy()
    nrm0[2] = 0.0
    assert cam.visible(rho, Q.quat_identity(), b, nrm0).tolist() == [False, False, True, False, False, False]


def test_back_facing_against_camera_position_in_chief_frame():
    """Visible iff n_i . (camera - beacon) > 0 with the camera position computed in chief
    axes: cam_C = A(q_DC)^T (c - rho)."""
    c = np.array([0.1, 0.0, 0.4])
    cam = BeaconCamera(1e-3, None, offset_m=c)
    b = beacon_layout("tetrahedron", 7, 1.5)
    nrm = beacon_normals("tetrahedron", b)
    rho, q = _poses(200, RNG, rng_m=(4.0, 10.0))
    vis = cam.visible(rho, q, b, nrm)
    cam_c = Rotation.from_quat(q).apply(c - rho)  # A^T v = R v (scipy active)
    ref = np.sum(nrm[None] * (cam_c[:, None, :] - b[None]), axis=-1) > 0
    np.testing.assert_array_equal(vis, ref)
    assert 0.2 < vis.mean() < 0.8  # both cases occur


# ---------------------------------------------------------------- layouts
def test_layouts():
    ring = beacon_layout("ring", 5, 2.0)
    np.testing.assert_allclose(np.linalg.norm(ring, axis=1), 2.0)
    np.testing.assert_array_equal(ring[:, 2], 0.0)
    np.testing.assert_allclose(ring.sum(axis=0), 0.0, atol=1e-15)
    cross = beacon_layout("cross", 8, 1.0)
    np.testing.assert_allclose(np.sort(np.linalg.norm(cross, axis=1)), [0.5] * 4 + [1.0] * 4)
    assert np.all(np.sum(cross != 0.0, axis=1) == 1)  # on the arms
    tet = beacon_layout("tetrahedron", 4, 1.0)
    dist = np.linalg.norm(tet[:, None] - tet[None], axis=-1)[np.triu_indices(4, 1)]
    np.testing.assert_allclose(dist, np.sqrt(8.0 / 3.0))  # regular, circumradius 1
    np.testing.assert_allclose(np.linalg.norm(tet, axis=1), 1.0)
    tet6 = beacon_layout("tetrahedron", 6, 1.0)
    np.testing.assert_array_equal(tet6[:4], tet)
    assert np.linalg.matrix_rank(tet6 - tet6.mean(0)) == 3
    r1, r2 = beacon_layout("random", 9, 3.0, seed=5), beacon_layout("random", 9, 3.0, seed=5)
    np.testing.assert_array_equal(r1, r2)
    assert np.all(np.abs(r1) <= 1.5) and not np.array_equal(r1, beacon_layout("random", 9, 3.0, seed=6))
    np.testing.assert_allclose(np.linalg.norm(beacon_normals("random", r1), axis=1), 1.0)
    np.testing.assert_array_equal(beacon_layout("tetrahedron", 3, 1.0), tet[:3])  # fewer: first vertices
    with pytest.raises(ValueError, match="unknown beacon layout"):
        beacon_layout("hexagon", 6, 1.0)
    with pytest.raises(ValueError, match="noise_rad"):
        BeaconCamera(-1.0, None)


# ---------------------------------------------------------------- batch invariance
NB = 23



def _check(fn, *args):
    assert_batch_invariant(fn, *args, n=NB)


def test_beacon_camera_batch_invariant():
    cam = CAMERAS["offset+mount"]
    rho, q = _poses(NB, RNG)
    b = beacon_layout("tetrahedron", 6, 1.0)
    b_trial = b + 0.01 * RNG.standard_normal((NB, 6, 3))
    nrm = beacon_normals("tetrahedron", b)
    noise = RNG.standard_normal((NB, 6, 3))
    for beacons in (b, b_trial):
        _check(cam.predict, rho, q, beacons)
        _check(cam.predict_and_jacobian, rho, q, beacons)
        _check(cam.predict_jacobian_hessian, rho, q, beacons)
        _check(cam.visible, rho, q, beacons, nrm)
        _check(cam.measure, rho, q, beacons, noise, nrm)
        _check(los_hessian, rho, q, beacons, cam.offset_m)
    _check(tangent_basis, cam.predict(rho, q, b))
