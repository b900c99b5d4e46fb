r"""The deputy's magnetometer fails: chief first, then the deputy through the camera (method M14).

``formation-chief-first`` (:class:`FormationChiefFirstFilter`) on the formation world of the
absolute-state filters (:mod:`odad.estimators.formation_abs`: the same data, the same 24-state
error in the coordinates u, the same groups and ``runs.parquet`` columns):

* **the chief first**: its own parallel magnetometer + gyro MEKF, exactly the standalone
  filter's (:class:`~odad.estimators.mag_gyro.MagGyroFilter`, mode ``parallel``); nothing the
  deputy or the camera sees reaches it;
* **then the deputy**, from the chief's estimate *with its covariance* ⊕ the camera's lines of
  sight (⊕ its own magnetometer while that works), in an unscented filter on a choice of
  sigma-point set (``filter.sigma_points``: ``symmetric``, the scaled 2n+1 set, or
  ``spherical-simplex``, Julier's n+2 set; :mod:`odad.filters.sigma_points`).

The deputy filter's state
-------------------------
The deputy's 12 states are its position and velocity *as the baseline from the chief's
estimate*, ``r̂_D = r̂_C + b̂``, ``v̂_D = v̂_C + ḃ̂`` (ECI), its attitude ``q̂_D`` and its gyro bias
``β̂_D`` — so their errors are exactly the deputy block of the formation's coordinates u
(``[e_rD − e_rC, e_vD − e_vC, δθ_D, δβ_D]``, :func:`~odad.estimators.formation_abs.to_u`), the
baseline known to centimetres while both absolute positions are uncertain by kilometres; in
absolute coordinates the deputy's and the chief's position errors are correlated to 1 − 10⁻¹⁰
and their joint covariance does not survive rounding (measured in the centralised filter).
When the chief's own filter moves its position, the deputy's estimate moves with it.

How the chief's uncertainty enters, and the correlation
-------------------------------------------------------
The chief's 12 error states are carried beside the deputy's as **consider states** (a
Schmidt–Kalman filter in unscented form, :class:`~odad.filters.UnscentedKalmanFilter` with
``consider``): the UKF's state is ``[c (12), b, ḃ, q_D, β_D]`` with the 24-element error
``[δc, ε]``, ``δc`` the chief's error (mean zero: the chief's estimate *is* the chief filter's)
and the joint covariance ``[[P_C, P_Cε], [P_εC, P_ε]]`` — in the coordinates u, the reported
covariance itself.  Every sigma point carries a chief (``x̂_C ⊕ δc_i``) beside its deputy
(``r = r_C,i + b_i``, …), so the lines of sight (which depend on the chief's attitude through
``q_DC = q_D ⊗ q_C*``) and the deputy's magnetometer (the field at ``r̂_C + b``: the chief's
position error) see the chief's uncertainty *and its correlation with the deputy's error*.  The
gain's chief rows are zero: the deputy's data never change the chief, and ``P_C`` stays the
chief filter's.  The cross-covariance ``P_εC`` is kept exactly to first order:

- an update (Schmidt): ``P_εC⁺ = P_εC − K_ε P_zC``;
- the deputy's propagation (the sigma points: the baseline ``b⁺ = F(x̂_C + b) − F(x̂_C)`` with the
  filter's orbit model F about the chief's estimate, the attitude by the deputy's gyro, the chief
  part held): ``P_εC⁻ = Cov(ε⁺, δc)`` from the points;
- the chief filter's own step (propagation and its own updates) turns its error into
  ``e_C(k) = A_C e_C(k−1) + n_C`` with ``n_C`` (its process and measurement noise) independent of
  the deputy's error, so ``P_εC ← P_εC A_Cᵀ``.  ``A_C = M₂ Φ_o M₁ Φ_a`` is recorded from the
  chief filter's propagations (Φ of the attitude and the orbit block) and, for each update,
  ``M = I − K H = P⁺ (P⁻)⁻¹`` (exact for the optimal gain, Joseph form included), by
  :class:`ErrorMap` around the chief filter's joint MEKF.

Neglected (first-order small at 20 m): the dependence of the baseline's dynamics on the chief's
position error (the differential gravity's gradient: ~3 n² |b| / r ≈ 10⁻¹¹ s⁻² per km of
chief error), and the correlation of the chief's process noise with the baseline's (the baseline
takes the deputy's white acceleration as its own process noise: what neither filter models,
J3–J4 and the field, is common to both satellites 20 m apart).  The deputy does not take the
chief's own attitude corrections through the cross-covariance (that is the centralised filter's
joint update, which the chief-first split gives up): its attitude re-reads the chief's at every
camera frame.

Start and the deputy's magnetometer
-----------------------------------
Until the camera couples a trial — ``couple_after_s`` and the *chief's* attitude 1σ below
``couple_attitude_sigma`` (every axis), as in the centralised filter — the deputy runs its own
standalone parallel filter (with its magnetometer while that works; with a failed one, the gyro
alone: its attitude stays at its prior).  At the first frame after that which determines the
pose (its single-frame solution ``ρ_s``, ``q_s`` with covariance ``C_s``) the deputy filter
starts from the chief's estimate: the unscented transform of ``[δc (P_C), δρ, δθ_DC (C_s), δv
(σ_v² I), δβ]`` through ``q_D = q_DC ⊗ q_C``, ``b = −A(q_D)ᵀ ρ``, ``ḃ = ω × b + δv`` (at rest in
the chief's orbit frame, ``ω = r_C × v_C / |r_C|²``, to ``relative_velocity_sigma``), ``β_D`` the
standalone filter's bias with its variance — so the start is correlated with the chief as it
should be.  From then on the deputy filter uses the lines of sight of every frame and, **while
its magnetometer reports** (a design choice: it is the deputy's own absolute attitude
reference, with the chief's position uncertainty in its field model), the deputy's magnetometer;
a sample not available (``failure`` or ``dropout`` fault) is not used, and the first such time
of each trial is the switch to the camera alone (``switch_t_s`` in ``runs.parquet``, NaN when the
magnetometer never failed).  ``rel_init_t_s`` is the coupling time.

Cost: each step propagates L sigma points of the 24-state joint error (L = 49 symmetric, 26
spherical simplex) through the deputy's orbit and attitude models and predicts two measurements
on each; the chief's filter, the standalone deputy filter, the truth and the sensors are the
same for both sets.  Measured (``benchmarks/chief_first_cpu.py``, README): the simplex's
sigma-point part costs 0.80–0.89 × the symmetric one's at 20 trials (numpy's per-call cost and
the per-trial 24 × 24 factorisations do not scale with L) and 0.41–0.53 × at 200 (the per-point
arrays dominate); the whole step 0.85–0.94 × and 0.49–0.65 ×.  Accuracy: the two sets agree to
10⁻⁴ on the bundled scenario.
"""

from __future__ import annotations

import numpy as np

from odad.dynamics.quaternion import quat_conjugate, quat_multiply, quat_rotate
from odad.filters import GaussianState, UnscentedKalmanFilter
from odad.filters.linalg import symmetrize
from odad.filters.manifolds import QuaternionErrorState
from odad.filters.sigma_points import UnscentedParams, weighted_cov, weighted_mean
from odad.sensors.beacon_camera import BeaconCamera

from .attitude_models import OrbitAttitudeState, attitude_reset
from .formation_abs import (
    DEG,
    MEMBERS,
    N1,
    T_U,
    X1,
    AbsoluteLineOfSight,
    FormationConfig,
    _Embedded,
    _FormationScoring,
    _Streams,
    formation_error,
    member_data,
    relative_pose,
    single_frame_pose,
)
from .mag_gyro import MagGyroFilter

__all__ = ["ErrorMap", "FormationChiefFirstFilter", "DEPUTY_STATE"]

#: ⊕ / ⊖ of the deputy filter's state [c (12), b (3), ḃ (3), q_D (4), β_D (3)] (error 24)
DEPUTY_STATE = QuaternionErrorState(2 * N1 - 6, "rotvec")
CHIEF = tuple(range(N1))  # the consider states: the chief's error


def _right_divide(Pn: np.ndarray, Pl: np.ndarray) -> np.ndarray:
    """``Pn Pl⁻¹`` (B, n, n) for symmetric ``Pn``, ``Pl`` (Pl positive definite), solved on the
    correlation matrix of ``Pl`` (km² and (rad/s)² in one matrix)."""
    d = np.sqrt(np.diagonal(Pl, axis1=-2, axis2=-1))
    C = Pl / (d[..., :, None] * d[..., None, :])
    X = np.linalg.solve(C, Pn / d[..., :, None]) / d[..., :, None]  # Pl⁻¹ Pn
    return np.swapaxes(X, -1, -2)


class ErrorMap:
    """The chief filter's joint MEKF (:class:`~odad.estimators.mag_gyro.JointMEKF`) with its error
    transition over a step recorded: between :meth:`begin` and :meth:`finish`, the errors of the
    chief's estimate map as ``e(k) = A e(k−1) + n`` with ``A = … M Φ …`` — Φ of each propagated
    block (returned by the inner filter) and ``M = P⁺ (P⁻)⁻¹ = I − K H`` for the updates between
    two propagations (exact for the optimal gain)."""

    def __init__(self, inner):
        self.inner = inner
        self.filter = inner.filter
        self.A: np.ndarray | None = None
        self._P: np.ndarray | None = None

    def begin(self, B: int) -> None:
        self.A = np.broadcast_to(np.eye(N1), (B, N1, N1)).copy()
        self._P = None

    def _fold(self, P: np.ndarray) -> None:
        """The updates since the last propagation: ``A ← P (P_last)⁻¹ A``."""
        if self._P is not None:  # trial by trial (a batch-wide test would make it batch-dependent)
            moved = np.flatnonzero(np.any(P != self._P, axis=(1, 2)))
            if len(moved):
                self.A[moved] = _right_divide(P[moved], self._P[moved]) @ self.A[moved]
        self._P = None

    def propagate_attitude(self, st, omega_meas, t, dt):
        self._fold(st.joint()[1])
        Phi_a, Qa = self.inner.propagate_attitude(st, omega_meas, t, dt)
        if self.A is not None:
            self.A[:, 6:] = Phi_a @ self.A[:, 6:]
            self._P = st.joint()[1]
        return Phi_a, Qa

    def propagate_orbit(self, st, t):
        self._fold(st.joint()[1])
        Phi_o, Qo = self.inner.propagate_orbit(st, t)
        if self.A is not None:
            self.A[:, :6] = Phi_o @ self.A[:, :6]
            self._P = st.joint()[1]
        return Phi_o, Qo

    def finish(self, P: np.ndarray) -> np.ndarray:
        """``A`` (B, 12, 12) of the step, ``P`` the chief's covariance at its end."""
        self._fold(P)
        A, self.A = self.A, None
        return A

    def after_update(self, idx, B: int) -> None:
        self.inner.after_update(idx, B)

    def take_not_positive_definite(self):
        return self.inner.take_not_positive_definite()


def absolute_states(x: np.ndarray, xc: np.ndarray) -> np.ndarray:
    """The 26-element absolute state [chief r, v, q, β, deputy r, v, q, β] of the deputy filter's
    states ``x`` (…, 25) about the chief's estimate ``xc`` (…, 13): the chief ``x̂_C ⊕ δc`` and the
    deputy ``[r_C + b, v_C + ḃ, q_D, β_D]``."""
    chief = OrbitAttitudeState.add(xc, x[..., :N1])
    out = np.empty(chief.shape[:-1] + (2 * X1,))
    out[..., :X1] = chief
    out[..., X1 : X1 + 6] = chief[..., :6] + x[..., N1 : N1 + 6]
    out[..., X1 + 6 :] = x[..., N1 + 6 :]
    return out


class _OnPoints:
    """A measurement model of the 26-element absolute state acting on the deputy filter's states
    (rows L per trial: its sigma points) about the chief's estimates ``xc`` (B, 13)."""

    def __init__(self, model, xc: np.ndarray):
        self.model, self.xc = model, xc

    def _abs(self, x):
        return absolute_states(x, np.repeat(self.xc, len(x) // len(self.xc), axis=0))

    def predict(self, x, t):
        return self.model.predict(self._abs(x), t)

    def noise_covariance(self, x, t):
        return self.model.noise_covariance(self._abs(x), t)


class _DeputyProcess:
    """The deputy filter's propagation over one step of its states (rows L per trial): the
    baseline ``b⁺ = F(x̂_C + b) − F(x̂_C)`` (F the filter's orbit model from the chief's estimate
    ``xc`` (B, 6) at the step's start), ``q_D⁺ = δq((ω̃_D − β_D) Δt) ⊗ q_D``, β_D and the chief's
    error held; Q (24 × 24) the deputy's white acceleration and gyro noise, none on the chief's."""

    def __init__(self, xc: np.ndarray, omega: np.ndarray, orbit, Q: np.ndarray):
        self.xc, self.omega, self.orbit, self.Q = xc, omega, orbit, Q

    def propagate(self, x, t, dt):
        B = len(self.xc)
        L = len(x) // B
        xc = np.repeat(self.xc, L, axis=0)
        moved = self.orbit.propagate(np.concatenate([self.xc, xc + x[:, N1 : N1 + 6]]), t, dt)
        out = x.copy()
        out[:, N1 : N1 + 6] = moved[B:] - np.repeat(moved[:B], L, axis=0)
        w = np.repeat(self.omega, L, axis=0)
        out[:, N1 + 6 : N1 + 10] = attitude_reset(x[:, N1 + 6 : N1 + 10], (w - x[:, N1 + 10 :]) * dt)
        return out

    def process_noise(self, x, t, dt):
        return self.Q


class FormationChiefFirstFilter(_FormationScoring):
    """``formation-chief-first`` (module docstring); a sequential estimator of a
    :class:`~odad.simulation.FormationWorld` with both satellites' sensors.  ``unscented`` the
    deputy filter's sigma-point set (:class:`~odad.filters.sigma_points.UnscentedParams`, over the
    24-dimensional joint error)."""

    def __init__(self, cfg: FormationConfig, unscented: UnscentedParams):
        self.cfg, self.unscented = cfg, unscented
        self.chief = MagGyroFilter(cfg.chief)
        self.deputy = MagGyroFilter(cfg.deputy)
        for p in (self.chief, self.deputy):
            if p.dynamic or p.robust is not None or p.cfg.usque is not None:
                raise ValueError("the chief-first filter needs each satellite's gyro, the nominal update "
                                 "and the multiplicative EKF")
        self.chief.joint = ErrorMap(self.chief.joint)
        cam = cfg.camera
        self.beacons = np.asarray(cam.beacons, dtype=float)
        self.camera = BeaconCamera(cam.noise_rad, cam.fov_half_angle, cam.boresight, cam.offset_m)
        self.sp = unscented.sigma_points(2 * N1)
        self.ukf = UnscentedKalmanFilter(self.sp, DEPUTY_STATE.add, DEPUTY_STATE.sub, consider=CHIEF)
        self.dt = cfg.chief.orbit.step_s
        Q = np.zeros((2 * N1, 2 * N1))
        Q[N1 : N1 + 6, N1 : N1 + 6] = self.deputy.Qo
        Q[N1 + 6 :, N1 + 6 :] = self.deputy.propagation.Q
        self.Q = Q
        self.mag = _Embedded(self.deputy.joint_meas, 1)

    # ------------------------------------------------------------------ the trial
    def start(self, truth, data, streams) -> None:
        for m, f in ((m, getattr(self, m)) for m in MEMBERS):
            f.start(truth.member(m), member_data(data, m), _Streams(streams, f"{m}."))
        B = len(truth.xc)
        self.x = np.zeros((B, 2 * N1 + 1))
        self.P = np.broadcast_to(np.eye(2 * N1), (B, 2 * N1, 2 * N1)).copy()
        self.coupled = np.zeros(B, dtype=bool)
        self.frozen = np.zeros(B, dtype=bool)
        self.rel_init_t = np.full(B, np.nan)
        self.switch_t = np.full(B, np.nan)
        self._not_pd = np.zeros(B, dtype=bool)
        self.P0 = self._standalone_covariance()
        self._score_start(B)
        self.innovations: dict = {}
        self._couple(0.0, data["camera"])

    def step(self, k: int, t: float, data) -> None:
        self.innovations = {}
        xc_prev = self.chief.st.joint()[0]
        B = len(xc_prev)
        self.chief.joint.begin(B)
        self.chief.step(k, t, member_data(data, "chief"))
        A = self.chief.joint.finish(self.chief.covariance())
        self.deputy.step(k, t, member_data(data, "deputy"))  # standalone, for the uncoupled trials
        for m in MEMBERS:
            self.innovations.update({f"{m}.{n}": v for n, v in getattr(self, m).innovations.items()})
        mag = data.get("deputy.magnetometer")
        if mag is not None:
            lost = ~mag.mask() & np.isnan(self.switch_t)
            self.switch_t[lost] = t
        idx = np.flatnonzero(self.coupled)
        if len(idx):
            self._predict(idx, xc_prev[idx], A[idx], t, data["deputy.gyro"].z[idx])
            self._updates(idx, t, data)
        cam = data.get("camera")
        if cam is not None and not self.coupled.all():
            self._couple(t, cam)

    def _predict(self, idx, xc_prev, A, t, omega) -> None:
        """The deputy filter's propagation of the trials ``idx`` (module docstring) and the chief's
        step folded into its cross-covariance."""
        s = GaussianState(self.x[idx], self.P[idx])
        s = self.ukf.predict(s, _DeputyProcess(xc_prev[:, :6], omega, self.deputy.od.process, self.Q),
                             t - self.dt, self.dt)
        self._not_pd[idx] |= ~self.ukf.ok
        x, P = s.x, s.P
        x[:, :N1] = 0.0
        P[:, :N1, :N1] = self.chief.covariance()[idx]
        P[:, N1:, :N1] = P[:, N1:, :N1] @ np.swapaxes(A, 1, 2)
        P[:, :N1, N1:] = np.swapaxes(P[:, N1:, :N1], 1, 2)
        self.x[idx], self.P[idx] = x, P

    def _update(self, name, idx, z, model, t, active) -> None:
        s, inn = self.ukf.update(GaussianState(self.x[idx], self.P[idx]), z, model, t, active=active)
        self._not_pd[idx] |= ~self.ukf.ok
        self.x[idx], self.P[idx] = s.x, s.P
        self.innovations[name] = (idx, inn)

    def _updates(self, idx, t, data) -> None:
        """The deputy's magnetometer (while it reports) and the camera frame, trials ``idx``."""
        xc = self.chief.st.joint()[0][idx]
        mag = data.get("deputy.magnetometer")
        if mag is not None:
            act = mag.mask()[idx]
            if act.any():
                self._update("deputy.mag_vector_ukf", idx, mag.z[idx], _OnPoints(self.mag, xc), t, act)
        cam = data.get("camera")
        if cam is not None:
            seen = None if cam.available is None else cam.available[idx]
            meas = AbsoluteLineOfSight(self.camera, self.beacons, cam.z[idx], seen)
            z = meas.linearise_at(absolute_states(self.x[idx], xc))
            self._update("los", idx, z, _OnPoints(meas, xc), t, None)

    def _couple(self, t: float, cam) -> None:
        """Start the deputy filter of the trials due (module docstring) from the chief's estimate
        and this frame's single-frame pose."""
        if t < self.cfg.couple_after_s - 1e-9:
            return
        Pc_all = self.chief.covariance()
        att_var = np.max(np.diagonal(Pc_all, axis1=1, axis2=2)[:, 6:9], axis=1)
        want = ~self.coupled & ~self.frozen & (att_var <= self.cfg.couple_attitude_sigma**2)
        if not want.any():
            return
        idx = np.flatnonzero(want)
        xs = self.state_vector()[idx]
        sol, good = single_frame_pose(self.camera, self.beacons, self.cfg.nominal_pose, cam, idx,
                                      relative_pose(xs)[1])
        idx = idx[good]
        if not len(idx):
            return
        n = len(idx)
        xc, Pc = self.chief.st.joint()[0][idx], Pc_all[idx]
        xd, Pd = self.deputy.st.joint()[0][idx], self.deputy.covariance()[idx]
        P0 = np.zeros((n, 2 * N1, 2 * N1))
        P0[:, :N1, :N1] = Pc
        P0[:, N1 : N1 + 6, N1 : N1 + 6] = symmetrize(sol.covariance[good])
        P0[:, N1 + 6 : N1 + 9, N1 + 6 : N1 + 9] = np.eye(3) * self.cfg.relative_velocity_sigma**2
        P0[:, N1 + 9 :, N1 + 9 :] = Pd[:, 9:, 9:]
        E, ok = self.sp.points(np.zeros((n, 2 * N1)), P0)
        L = E.shape[1]
        chief = OrbitAttitudeState.add(np.repeat(xc[:, None], L, axis=1), E[..., :N1])
        rho = sol.rho[good][:, None] + E[..., N1 : N1 + 3]
        q_dc = attitude_reset(np.repeat(sol.q_DC[good][:, None], L, axis=1), E[..., N1 + 3 : N1 + 6])
        q_d = quat_multiply(q_dc, chief[..., 6:10])
        b = -quat_rotate(quat_conjugate(q_d), rho)
        r, v = chief[..., 0:3], chief[..., 3:6]
        w = np.cross(r, v) / np.sum(r * r, axis=-1, keepdims=True)
        y = np.concatenate([b, np.cross(w, b) + E[..., N1 + 6 : N1 + 9], q_d,
                            xd[:, None, 10:13] + E[..., N1 + 9 :]], axis=-1)
        d = OrbitAttitudeState.sub(y, y[:, :1])
        e = weighted_mean(self.sp.Wm, d)
        y_mean = OrbitAttitudeState.add(y[:, 0], e)
        D = np.concatenate([E[..., :N1], d - e[:, None]], axis=-1)
        P = symmetrize(weighted_cov(self.sp.Wc, D, D))
        P[:, :N1, :N1] = Pc
        x = np.zeros((n, 2 * N1 + 1))
        x[:, N1:] = y_mean
        ok &= np.all(np.isfinite(P), axis=(1, 2))
        idx, x, P = idx[ok], x[ok], P[ok]
        self.x[idx], self.P[idx] = x, P
        self.coupled[idx] = True
        self.rel_init_t[idx] = t

    # ------------------------------------------------------------------ what the loop reads
    def state_vector(self) -> np.ndarray:
        """The 26-element state [chief r, v, q, β, deputy r, v, q, β] (B, 26), SI."""
        xc = self.chief.st.joint()[0]
        x = np.concatenate([xc, self.deputy.st.joint()[0]], axis=1)
        idx = np.flatnonzero(self.coupled)
        if len(idx):  # the deputy's part (the chief's is its filter's estimate, not x̂_C ⊕ 0)
            x[idx, X1:] = absolute_states(self.x[idx], xc[idx])[:, X1:]
        return x

    def error(self, truth) -> np.ndarray:
        return formation_error(self.state_vector(), truth)

    def _standalone_covariance(self) -> np.ndarray:
        Pc, Pd = self.chief.covariance(), self.deputy.covariance()
        P = np.zeros((len(Pc), 2 * N1, 2 * N1))
        P[:, :N1, :N1], P[:, N1:, N1:] = Pc, Pd
        return T_U @ P @ T_U.T

    def covariance(self) -> np.ndarray:
        P = self._standalone_covariance()
        P[self.coupled] = self.P[self.coupled]
        return P

    def take_not_positive_definite(self) -> np.ndarray | None:
        flags = [f.take_not_positive_definite() for f in (self.chief, self.deputy)]
        flags = [f for f in flags if f is not None] + [self._not_pd]
        out = np.logical_or.reduce(flags)
        self._not_pd = np.zeros_like(self._not_pd)
        return out

    def freeze(self, mask: np.ndarray, truth) -> None:
        for m in MEMBERS:
            getattr(self, m).freeze(mask, truth.member(m))
        self.coupled[mask] = False
        self.frozen |= mask

    def runs_columns(self, rec) -> dict[str, np.ndarray]:
        cols = self._score_columns(rec)
        cols["rel_init_t_s"] = self.rel_init_t.copy()
        cols["switch_t_s"] = self.switch_t.copy()
        for m in MEMBERS:
            p = getattr(self, m)
            cols[f"{m}_init_pos_err_km"] = np.linalg.norm(p.d0[:, :3], axis=1) * 1e-3
            cols[f"{m}_init_att_err_deg"] = np.linalg.norm(p.dth0, axis=1) / DEG
        return cols

    def state_columns(self) -> dict[str, np.ndarray]:
        from odad.simulation.orbit import orbit_columns

        x = self.state_vector()
        out = {}
        for i, m in enumerate(MEMBERS):
            o = i * X1
            out.update({f"est_{m}_{n}": v for n, v in orbit_columns(x[:, o : o + 6]).items()})
            out.update({f"est_{m}_q{j + 1}": x[:, o + 6 + j] for j in range(4)})
            out.update({f"est_{m}_bias_deg_h_{a}": x[:, o + 10 + j] * 180 / np.pi * 3600
                        for j, a in enumerate("xyz")})
        return out

    innovation_units = {**{f"{m}.{n}": u for m in MEMBERS for n, u in MagGyroFilter.innovation_units.items()},
                        "deputy.mag_vector_ukf": ("nT", 1e9), "los": ("urad", 1e6)}
