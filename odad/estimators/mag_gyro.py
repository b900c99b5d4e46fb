"""M2–M4 — orbit and attitude from a magnetometer and a gyro: serial, parallel, hybrid;
and from a magnetometer alone.

Truth: the orbit (the scenario's truth environment, RK4 at the magnetometer period, at
most 10 s) and the rigid-body attitude (Euler's equations in principal axes with the
gravity-gradient torque of the current orbit position — the orbit → attitude coupling —
RK4 at ``step_s``, the torque evaluated at the start of each step and held over it: over
0.1 s its direction moves by |ω|Δt, ≈ 0.1° for a 1°/s tumble).  The
magnetometer measures A(q) B_I(r) + bias + noise; the gyro measures the body rate with
Farrenkopf's noise model.

Filters share one error-state layout, [δr, δv, δθ, δβ] (12), stored as blocks
P_oo (orbit), P_aa (attitude/bias) and P_oa (cross-covariance):

- **serial** (M2): P_oa ≡ 0.  The orbit filter is the |B| EKF of M1; the attitude
  multiplicative EKF uses the body-frame B against the model field at the *estimated*
  position, with the position uncertainty mapped into its measurement noise.
- **parallel** (M3): one multiplicative EKF over all 12 error states with the full
  body-frame field vector.
- **hybrid** (M4): every trial starts serial and switches to parallel once its position
  1σ is below a threshold and its attitude NIS has stayed inside the χ² bound for K
  updates in a row (per-trial masks; the switch time is reported).

- **batch start** (optional, serial and hybrid): at the end of an initial window the serial
  orbit EKF's estimate and covariance are replaced by a Gauss–Newton fit of the window's |B|
  samples (odad.estimators.orbit_batch) — from large initial errors the EKF's early
  linearisation leaves it overconfident, the batch re-linearises all of the window's data.

- **mag-attitude** (no gyro, the PROBA-2 study's case): the parallel layout with the body
  rate in place of the gyro bias, propagated by Euler's equations under the gravity-gradient
  torque at the estimated position.

An optional Sun sensor adds body-frame Sun-vector updates (none in eclipse) to the
attitude filter (serial trials) or the joint filter (parallel trials); an optional star
tracker (comparison cases) adds attitude-quaternion updates the same way, its innovation the
small rotation from the estimate to the measured attitude with H = I₃ on δθ
(:class:`~odad.estimators.attitude_models.AttitudeQuaternionModel`).

Propagation is the same for all of them: the filter model has no dynamic orbit–attitude
coupling (gyro-driven kinematics), so Φ is block-diagonal and the attitude block is
advanced at every step while the orbit block is advanced once per magnetometer period —
exactly the full 12-state propagation, at a fraction of the cost.

References: Psiaki (1999) "Autonomous orbit and magnetic field determination using
magnetometer and star sensor data"; Crassidis & Markley (2003); Söken's thesis work on
integrated orbit/attitude determination (serial/parallel/hybrid schemes); Lefferts,
Markley & Shuster (1982) for the multiplicative EKF.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from odad.analysis.errors import ChunkOutput, ErrorGroup, ErrorRecorder, nees
from odad.dynamics.attitude import gravity_gradient_torque
from odad.dynamics.elements import rtn_matrix
from odad.dynamics.principal_body import PrincipalAxisRigidBody
from odad.dynamics.quaternion import (
    attitude_error_vector,
    dcm_to_quat,
    quat_from_rotvec,
    quat_multiply,
    quat_rotate,
)
from odad.dynamics.sun import in_eclipse_cylindrical, sun_direction_eci
from odad.dynamics.timeframes import rotate
from odad.filters import ExtendedKalmanFilter, GaussianState
from odad.filters.adaptive import AdaptState, adaptive_from_config
from odad.rng import TrialStreams
from odad.sensors import Magnetometer, SampleClock
from odad.sensors.faults import FaultSchedule
from odad.sensors.gyro import Gyro
from odad.sensors.star_tracker import StarTracker
from odad.sensors.sun_sensor import SunSensor

from .attitude_models import (
    AttitudeBiasState,
    AttitudeQuaternionModel,
    BodyFieldAttitudeModel,
    BodyFieldJointModel,
    DynamicAttitudePropagation,
    GyroAttitudePropagation,
    OrbitAttitudeState,
    ReferenceVectorModel,
    attitude_reset,
)
from .mag_od import MagODConfig, MagOrbitDetermination
from .orbit_batch import BatchInitConfig, MagnitudeWindow, batch_orbit_fit
from .orbit_models import white_acceleration_q

DEG = np.pi / 180.0
DEG_H = DEG / 3600.0

GROUPS = (
    ErrorGroup("pos", "km", ("r", "t", "n"), 1e-3),
    ErrorGroup("vel", "m_s", ("r", "t", "n"), 1.0),
    ErrorGroup("att", "deg", ("x", "y", "z"), 1.0 / DEG),
    ErrorGroup("bias", "deg_h", ("x", "y", "z"), 1.0 / DEG_H),
)
#: without a gyro the filter estimates the body rate instead of the gyro bias
GROUPS_RATE = GROUPS[:3] + (ErrorGroup("rate", "deg_s", ("x", "y", "z"), 1.0 / DEG),)


@dataclass(frozen=True)
class MagGyroConfig:
    """The attitude part of a magnetometer + gyro campaign, in SI; ``orbit`` holds the rest."""

    orbit: MagODConfig
    mode: str  # serial | parallel | parallel-ukf | hybrid | mag-attitude (no gyro: rate from dynamics)
    inertia: tuple[float, float, float]
    attitude_kind: str  # inertial | nadir | tumble
    attitude_q0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    rate0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_dispersion: float = 0.0
    rate_dispersion: float = 0.0
    constant_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_arw: float = 0.15 * DEG / 60.0  # rad/√s
    gyro_rrw: float = 1.0 * DEG_H / 60.0  # rad/s/√s
    gyro_bias_sigma: float = 5.0 * DEG_H
    gyro_rate_hz: float = 10.0
    init_att_sigma: float = 10.0 * DEG
    P0_att_sigma: float = 10.0 * DEG
    P0_bias_sigma: float = 5.0 * DEG_H
    switch_pos_sigma_m: float = 5e3
    switch_nis_probability: float = 0.99
    switch_consecutive: int = 20
    converged_pos_m: float = 5e3
    converged_att: float = 2.0 * DEG
    sun_noise_rad: float | None = None  # None = no Sun sensor
    init_rate_sigma: float = 0.05 * DEG  # mag-attitude: initial rate error, 1σ per axis
    P0_rate_sigma: float = 0.05 * DEG
    torque_noise: float = 1e-7  # mag-attitude: unmodelled torque, N·m/√Hz
    sun_rate_hz: float = 1.0
    sun_fov_half_angle_rad: float | None = None
    batch_init: BatchInitConfig | None = None  # serial orbit stage: batch start (orbit_batch)
    grp_a: float = 1.0  # parallel-ukf: generalised Rodrigues parameters of the attitude error
    grp_f: float | None = None  # None = 2 (a + 1)
    star_noise_rad: float | None = None  # star tracker, 1σ per body axis; None = no star tracker
    star_rate_hz: float = 1.0
    star_faults: tuple = ()  # FaultSpec records acting on the tracker's small-angle error (rad)


def nadir_quaternion(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_BI with z_B to nadir, y_B against the orbit normal, x_B ≈ along the velocity; and the
    body rate (0, −n, 0) of a nadir-pointing body (n = |r × v| / |r|²)."""
    r, v = x[..., :3], x[..., 3:]
    z = -r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    y = -h / np.linalg.norm(h, axis=-1, keepdims=True)
    xb = np.cross(y, z)
    A = np.stack([xb, y, z], axis=-2)
    n = np.linalg.norm(h, axis=-1) / np.sum(r * r, axis=-1)
    w = np.zeros(x.shape[:-1] + (3,))
    w[..., 1] = -n
    return dcm_to_quat(A), w


class MagGyroOrbitAttitude:
    """Batched serial / parallel / hybrid orbit–attitude determination (see module docstring)."""

    groups = GROUPS

    def __init__(self, cfg: MagGyroConfig):
        self.cfg = cfg
        o = cfg.orbit
        self.od = MagOrbitDetermination(o)  # truth/filter environments, |B| model, orbit filter
        self.earth = self.od.earth
        J = np.diag(cfg.inertia)
        self.att_dyn = PrincipalAxisRigidBody(cfg.inertia)
        self.inertia = J
        self.constant_torque = np.asarray(cfg.constant_torque, dtype=float)
        self.joint_meas = BodyFieldJointModel(self.od.filter_field, self.earth, o.mag_noise_T)
        self.att_meas = BodyFieldAttitudeModel(o.mag_noise_T)
        self.ekf_orbit = ExtendedKalmanFilter()
        self.ekf_joint = ExtendedKalmanFilter(state_add=OrbitAttitudeState.add)
        self.ekf_att = ExtendedKalmanFilter(state_add=AttitudeBiasState.add)
        dt = o.step_s
        self.n_steps = int(round(o.duration_s / dt))
        mag_every = max(1, int(round(1.0 / (o.mag_rate_hz * dt))))
        self.orbit_every = min(mag_every, max(1, int(round(10.0 / dt))))
        if mag_every % self.orbit_every:
            raise ValueError("the magnetometer period must be a multiple of the orbit step")
        out = max(1, int(round(o.output_step_s / dt)))
        self.out_every = max(self.orbit_every, out - out % self.orbit_every)
        self.dt_orbit = self.orbit_every * dt
        self.batch_steps = 0  # orbit steps in the batch-start window (0 = no batch start)
        if cfg.batch_init is not None:
            if cfg.mode not in ("serial", "hybrid"):
                raise ValueError("batch_init needs a serial orbit stage (mode serial or hybrid)")
            self.batch_steps = int(round(cfg.batch_init.window_s / self.dt_orbit))
            if not 0 < self.batch_steps * self.orbit_every < self.n_steps:
                raise ValueError("the batch_init window must end inside the run")
        self.dynamic = cfg.mode == "mag-attitude"
        if self.dynamic:
            self.gyro = None
            self.propagation = DynamicAttitudePropagation(cfg.inertia, cfg.torque_noise, dt)
            self.groups = GROUPS_RATE
        else:
            self.gyro = Gyro(cfg.gyro_arw, cfg.gyro_rrw, cfg.gyro_bias_sigma, cfg.gyro_rate_hz)
            self.propagation = GyroAttitudePropagation(self.gyro.discrete_process_noise(dt))
        self.Qo = white_acceleration_q(o.accel_noise_m_s2_per_rthz**2, self.dt_orbit)
        self.nis_bound = float(stats.chi2.ppf(cfg.switch_nis_probability, 3))
        self.robust = adaptive_from_config(o.adaptive)
        self.sun = None
        if cfg.sun_noise_rad is not None:
            self.sun = SunSensor(cfg.sun_noise_rad, cfg.sun_rate_hz, cfg.sun_fov_half_angle_rad)
            self.sun_joint = ReferenceVectorModel(cfg.sun_noise_rad, slice(6, 10), 6, 12)
            self.sun_att = ReferenceVectorModel(cfg.sun_noise_rad, slice(0, 4), 0, 6)
        self.star = None
        if cfg.star_noise_rad is not None:
            self.star = StarTracker(cfg.star_noise_rad, cfg.star_rate_hz)
            self.star_joint = AttitudeQuaternionModel(cfg.star_noise_rad, slice(6, 10), 6, 12)
            self.star_att = AttitudeQuaternionModel(cfg.star_noise_rad, slice(0, 4), 0, 6)

    def output_times(self) -> np.ndarray:
        return np.arange(0, self.n_steps + 1, self.out_every) * self.cfg.orbit.step_s

    # ------------------------------------------------------------------ run
    def run(self, trials: np.ndarray, progress: Callable[[int], None] | None = None,
            step_hook=None) -> ChunkOutput:
        cfg, o = self.cfg, self.cfg.orbit
        cpu0 = time.process_time()
        trials = np.asarray(trials, dtype=np.int64)
        B = len(trials)
        dt = o.step_s
        streams = TrialStreams(o.seed, trials)

        # --- truth initial state
        x_true = np.broadcast_to(np.asarray(o.x0, dtype=float), (B, 6)).copy()
        if cfg.attitude_kind == "nadir":
            q_true, w_true = nadir_quaternion(x_true)
        else:
            q_true = np.broadcast_to(np.asarray(cfg.attitude_q0, dtype=float), (B, 4)).copy()
            w_true = np.broadcast_to(np.asarray(cfg.rate0, dtype=float), (B, 3)).copy()
        q_true = quat_multiply(quat_from_rotvec(streams.normal("attitude.dispersion", (3,))
                                                * cfg.attitude_dispersion), q_true)
        w_true = w_true + streams.normal("attitude.rate_dispersion", (3,)) * cfg.rate_dispersion
        beta_true = streams.normal("sensors.gyro.bias", (3,)) * cfg.gyro_bias_sigma
        aux_name = self.groups[3].name  # "bias" (gyro) or "rate" (dynamics)

        # --- filter initial state
        sig0 = np.array([o.init_pos_sigma_m] * 3 + [o.init_vel_sigma_m_s] * 3)
        d0 = streams.normal("initial_error", (6,)) * sig0
        dth0 = streams.normal("initial_error.attitude", (3,)) * cfg.init_att_sigma
        xo = x_true + d0
        xo_prior = xo.copy()  # the batch start's prior mean (the filter's initial estimate)
        window = MagnitudeWindow() if self.batch_steps else None
        q_est = attitude_reset(q_true, dth0)  # q̂ = δq(δθ₀) ⊗ q
        if self.dynamic:  # the filter estimates the rate: start from a dispersed guess of it
            beta_est = w_true + streams.normal("initial_error.rate", (3,)) * cfg.init_rate_sigma
            aux_sigma0 = cfg.P0_rate_sigma
        else:  # the filter estimates the gyro bias, starting from zero
            beta_est = np.zeros((B, 3))
            aux_sigma0 = cfg.P0_bias_sigma
        P0o = np.diag(np.array([o.P0_pos_sigma_m] * 3 + [o.P0_vel_sigma_m_s] * 3) ** 2)
        P0a = np.diag(np.array([cfg.P0_att_sigma] * 3 + [aux_sigma0] * 3) ** 2)
        Po = np.broadcast_to(P0o, (B, 6, 6)).copy()
        Pa = np.broadcast_to(P0a, (B, 6, 6)).copy()
        Poa = np.zeros((B, 6, 6))

        self._adapt = None
        if self.robust is not None:  # one adaptation memory per measurement stream
            self._adapt = {"orbit": self.robust.init(B, 1), "att": self.robust.init(B, 3),
                           "joint": self.robust.init(B, 3)}
        self._detections = np.zeros(B, dtype=np.int64)
        parallel = np.full(B, cfg.mode in ("parallel", "parallel-ukf", "mag-attitude"))
        switch_t = np.where(parallel, 0.0, np.nan)
        streak = np.zeros(B, dtype=np.int64)

        mag_noise = streams.normal_stream("sensors.magnetometer", 3)
        gyro_v = streams.normal_stream("sensors.gyro.arw", 3)
        gyro_u = streams.normal_stream("sensors.gyro.rrw", 3)
        mag = Magnetometer(o.mag_noise_T, np.array(o.mag_bias_T), o.mag_rate_hz,
                           FaultSchedule(o.mag_faults, o.mag_noise_T, 3, streams))
        mag_clock = SampleClock(o.mag_rate_hz, dt)
        sun_clock = SampleClock(cfg.sun_rate_hz, dt)
        sun_noise = streams.normal_stream("sensors.sun_sensor", 3)
        if self.robust is not None and self.sun is not None:
            self._adapt["sun_att"], self._adapt["sun_joint"] = self.robust.init(B, 3), self.robust.init(B, 3)
        star_clock = SampleClock(cfg.star_rate_hz, dt)
        star_noise = streams.normal_stream("sensors.star_tracker", 3)
        star_faults = FaultSchedule(cfg.star_faults, cfg.star_noise_rad or 0.0, 3, streams)
        if self.robust is not None and self.star is not None:
            self._adapt["star_att"] = self.robust.init(B, 3)
            self._adapt["star_joint"] = self.robust.init(B, 3)
        gyro_clock = SampleClock(cfg.gyro_rate_hz, dt) if self.gyro is not None else None
        omega_meas = w_true + beta_true  # first reading: no noise yet (before step 1)
        aux_true = w_true if self.dynamic else beta_true

        t_out = self.output_times()
        rec = ErrorRecorder(B, len(t_out), self.groups, o.ss_start_s)
        self._record(rec, 0, 0.0, x_true, q_true, aux_true, xo, q_est, beta_est, Po, Pa, Poa)
        j = 1
        for k in range(1, self.n_steps + 1):
            t = k * dt
            # --- truth attitude (gravity gradient from the current truth position)
            w_prev = w_true
            tau = gravity_gradient_torque(x_true[:, :3], q_true, self.inertia) + self.constant_torque
            q_true, w_true = self.att_dyn.step(q_true, w_true, dt, tau)
            if gyro_clock is not None and gyro_clock.due(k):  # Farrenkopf's model, mean true rate
                omega_meas, beta_true = self.gyro.measure(
                    0.5 * (w_prev + w_true), beta_true, gyro_v.next(), gyro_u.next()
                )
            aux_true = w_true if self.dynamic else beta_true
            # --- filter attitude propagation (gyro-driven or by the dynamics, every step)
            q_est, beta_est, Pa, Poa = self._propagate_attitude(
                q_est, beta_est, omega_meas, xo, Po, Pa, Poa, t - dt, dt
            )
            if self.sun is not None and sun_clock.due(k):
                # the orbit block may lag (it is propagated once per orbit step): the update acts
                # on the joint Gaussian of (orbit at its last step, attitude now), which P_oa holds
                s_I = sun_direction_eci(o.epoch, t)
                b, seen = self.sun.measure(q_true, s_I, in_eclipse_cylindrical(x_true[:, :3], s_I),
                                           sun_noise.next())
                if seen.any():
                    xo, q_est, beta_est, Po, Pa, Poa = self._sun_update(
                        t, s_I, b, seen, parallel, xo, q_est, beta_est, Po, Pa, Poa)
            if self.star is not None and star_clock.due(k):
                n = star_noise.next()
                seen = np.ones(B, dtype=bool)
                if star_faults:  # the faults act on the small-angle error δq(v) ⊗ q_true
                    v, avail = star_faults.apply(t, np.zeros((B, 3)), np.zeros(3), n)
                    q_meas = quat_multiply(quat_from_rotvec(v), q_true)
                    seen = seen if avail is None else avail
                else:
                    q_meas = self.star.measure(q_true, n)
                if seen.any():
                    xo, q_est, beta_est, Po, Pa, Poa = self._star_update(
                        t, q_meas, seen, parallel, xo, q_est, beta_est, Po, Pa, Poa)
            if k % self.orbit_every:
                continue
            # --- orbit block: truth and filter, once per orbit step
            x_true = self.od.truth_dyn.step(x_true, self.dt_orbit)
            xo, Po, Poa = self._propagate_orbit(xo, beta_est, Po, Pa, Poa, t - self.dt_orbit)
            if mag_clock.due(k):  # magnetometer samples fall on orbit steps (checked in __init__)
                Rm = self.earth.eci_to_ecef(t)
                B_I = rotate(Rm.T, self.od.truth_field.field_ecef(rotate(Rm, x_true[:, :3])))
                z, available = mag.measure(quat_rotate(q_true, B_I), mag_noise.next(), t)
                act = np.ones(B, dtype=bool) if available is None else available
                if window is not None and k // self.orbit_every <= self.batch_steps:
                    window.add(k // self.orbit_every, t, np.linalg.norm(z, axis=-1), act)
                xo, q_est, beta_est, Po, Pa, Poa, nis_att = self._update(
                    t, z, act, parallel, xo, q_est, beta_est, Po, Pa, Poa)
                if cfg.mode == "hybrid":
                    serial = ~parallel & act
                    pos_sig = np.sqrt(np.trace(Po[:, :3, :3], axis1=1, axis2=2))
                    good = serial & (pos_sig < cfg.switch_pos_sigma_m) & (nis_att <= self.nis_bound)
                    streak = np.where(good, streak + 1, np.where(serial, 0, streak))
                    now = serial & (streak >= cfg.switch_consecutive)
                    if now.any():
                        parallel = parallel | now
                        switch_t[now] = t
            if window is not None and k == self.batch_steps * self.orbit_every:
                # batch start: the window's |B| refitted by Gauss–Newton replaces the orbit EKF's
                # estimate of the trials still serial (their P_oa is zero in serial mode)
                xb, Pb = batch_orbit_fit(self.od.process, self.od.meas, self.Qo, self.dt_orbit,
                                         self.batch_steps, xo_prior, P0o, window, cfg.batch_init)
                use = ~parallel & ~rec.diverged
                xo[use], Po[use], Poa[use] = xb[use], Pb[use], 0.0
                window = None
            if step_hook is not None:
                step_hook(k, t, x_true, (xo, q_est, beta_est, Po, Pa, Poa), None)
            # --- divergence and statistics (at orbit steps)
            e = xo - x_true
            epos2 = np.sum(e[:, :3] ** 2, axis=1)
            ea = attitude_error_vector(q_true, q_est)
            eb = beta_est - aux_true
            bad_num = ~(np.all(np.isfinite(xo), 1) & np.all(np.isfinite(q_est), 1)
                        & np.all(np.isfinite(Po), (1, 2)) & np.all(np.isfinite(Pa), (1, 2)))
            bad_err = ~bad_num & (epos2 > o.divergence_pos_m**2)
            newly = rec.mark_diverged(bad_num, t, "nan") | rec.mark_diverged(bad_err, t, "error_bound")
            bad_pd = self._take_not_positive_definite(B)
            if bad_pd is not None:
                newly |= rec.mark_diverged(bad_pd & ~bad_num, t, "not_positive_definite")
            if newly.any():
                xo[newly], q_est[newly], beta_est[newly] = x_true[newly], q_true[newly], aux_true[newly]
                Po[newly], Pa[newly], Poa[newly] = P0o, P0a, 0.0
            rec.accumulate(t, {"pos": epos2, "vel": np.sum(e[:, 3:] ** 2, axis=1),
                               "att": np.sum(ea * ea, axis=1), aux_name: np.sum(eb * eb, axis=1)})
            if k % self.out_every == 0:
                self._record(rec, j, t, x_true, q_true, aux_true, xo, q_est, beta_est, Po, Pa, Poa)
                j += 1
            if progress is not None and k % 5000 == 0:
                progress(5000)
        if progress is not None:
            progress(self.n_steps % 5000)
        e = xo - x_true
        ea = attitude_error_vector(q_true, q_est)
        rec.set_final({"pos": np.linalg.norm(e[:, :3], axis=1), "vel": np.linalg.norm(e[:, 3:], axis=1),
                       "att": np.linalg.norm(ea, axis=1),
                       aux_name: np.linalg.norm(beta_est - aux_true, axis=1)})
        units = {g.name: g.unit for g in self.groups}
        runs = rec.runs_columns(
            {g: f"{g}_rms_{u}" for g, u in units.items()}, {g: f"{g}_final_{u}" for g, u in units.items()}
        )
        runs["switch_t_s"] = switch_t if cfg.mode == "hybrid" else np.full(B, np.nan)
        runs["converged_t_s"] = self._converged_time(rec, t_out)
        if self.robust is not None:
            runs["fault_detections"] = self._detections
        runs["init_pos_err_km"] = np.linalg.norm(d0[:, :3], axis=1) * 1e-3
        runs["init_vel_err_m_s"] = np.linalg.norm(d0[:, 3:], axis=1)
        runs["init_att_err_deg"] = np.linalg.norm(dth0, axis=1) / DEG
        if not self.dynamic:
            runs["init_bias_deg_h"] = np.linalg.norm(beta_true, axis=1) / DEG_H
        runs["cpu_s"] = np.full(B, (time.process_time() - cpu0) / B)
        return ChunkOutput(trials, runs, t_out, rec.series, self.groups, 12, self.n_steps)

    # ------------------------------------------------------------------ updates
    def _update(self, t, z, act, parallel, xo, q_est, beta_est, Po, Pa, Poa):
        """Serial update for trials not in parallel mode, joint update for the others."""
        B = len(xo)
        nis_att = np.full(B, np.nan)
        ser = np.flatnonzero(act & ~parallel)
        par = np.flatnonzero(act & parallel)
        if len(ser):
            # orbit from |B|
            so = GaussianState(xo[ser], Po[ser])
            zmag = np.linalg.norm(z[ser], axis=-1, keepdims=True)
            so, _ = self._filter_update("orbit", ser, self.ekf_orbit, so, zmag, self.od.meas, t)
            xo[ser], Po[ser] = so.x, so.P
            # attitude from the body vector against the field at the estimated position
            Rm = self.earth.eci_to_ecef(t)
            B_E, G_E = self.od.filter_field.field_and_gradient_ecef(rotate(Rm, so.x[:, :3]))
            G_I = Rm.T @ G_E @ Rm
            self.att_meas.set_reference(rotate(Rm.T, B_E), G_I, so.P[:, :3, :3])
            sa = GaussianState(np.concatenate([q_est[ser], beta_est[ser]], axis=1), Pa[ser])
            sa, inn = self._filter_update("att", ser, self.ekf_att, sa, z[ser], self.att_meas, t)
            q_est[ser], beta_est[ser], Pa[ser] = sa.x[:, :4], sa.x[:, 4:], sa.P
            Poa[ser] = 0.0
            nis_att[ser] = inn.nis
        if len(par):
            self._joint_update("joint", par, z[par], self.joint_meas, t, xo, q_est, beta_est, Po, Pa, Poa)
        return xo, q_est, beta_est, Po, Pa, Poa, nis_att

    def _sun_update(self, t, s_I, b, seen, parallel, xo, q_est, beta_est, Po, Pa, Poa):
        """Sun-vector update: attitude filter for serial trials, joint filter for parallel ones."""
        ser = np.flatnonzero(seen & ~parallel)
        par = np.flatnonzero(seen & parallel)
        if len(ser):
            self.sun_att.set_reference(s_I)
            sa = GaussianState(np.concatenate([q_est[ser], beta_est[ser]], axis=1), Pa[ser])
            sa, _ = self._filter_update("sun_att", ser, self.ekf_att, sa, b[ser], self.sun_att, t)
            q_est[ser], beta_est[ser], Pa[ser] = sa.x[:, :4], sa.x[:, 4:], sa.P
        if len(par):
            self.sun_joint.set_reference(s_I)
            self._joint_update("sun_joint", par, b[par], self.sun_joint, t, xo, q_est, beta_est, Po, Pa, Poa)
        return xo, q_est, beta_est, Po, Pa, Poa

    def _star_update(self, t, q_meas, seen, parallel, xo, q_est, beta_est, Po, Pa, Poa):
        """Star-tracker update, z = err(q̂, q_meas), H = I₃ on δθ: attitude filter for serial
        trials, joint filter for parallel ones."""
        ser = np.flatnonzero(seen & ~parallel)
        par = np.flatnonzero(seen & parallel)
        if len(ser):
            self.star_att.set_reference(q_est[ser])
            z = self.star_att.residual(q_meas[ser])
            sa = GaussianState(np.concatenate([q_est[ser], beta_est[ser]], axis=1), Pa[ser])
            sa, _ = self._filter_update("star_att", ser, self.ekf_att, sa, z, self.star_att, t)
            q_est[ser], beta_est[ser], Pa[ser] = sa.x[:, :4], sa.x[:, 4:], sa.P
        if len(par):
            self.star_joint.set_reference(q_est[par])
            z = self.star_joint.residual(q_meas[par])
            self._joint_update("star_joint", par, z, self.star_joint, t, xo, q_est, beta_est, Po, Pa, Poa)
        return xo, q_est, beta_est, Po, Pa, Poa

    # ------------------------------------------------------------------ filter steps
    # The three steps a joint-filter variant replaces (see odad.estimators.usque).
    def _propagate_attitude(self, q_est, beta_est, omega_meas, xo, Po, Pa, Poa, t, dt):
        """One step of the attitude block (and of its cross-covariance with the orbit)."""
        q_est, beta_est, Phi_a, Qa = self.propagation.step(q_est, beta_est, omega_meas, xo[:, :3], t, dt)
        Phi_aT = np.swapaxes(Phi_a, 1, 2)
        return q_est, beta_est, Phi_a @ Pa @ Phi_aT + Qa, Poa @ Phi_aT

    def _propagate_orbit(self, xo, beta_est, Po, Pa, Poa, t):
        """One orbit step (``dt_orbit``) of the orbit block and of its cross-covariance."""
        xo, Phi_o = self.od.process.propagate_with_stm(xo, t, self.dt_orbit)
        Po = Phi_o @ Po @ np.swapaxes(Phi_o, 1, 2) + self.Qo
        Poa = Phi_o @ Poa
        return xo, Po, Poa

    def _joint_update(self, stream, par, z, model, t, xo, q_est, beta_est, Po, Pa, Poa):
        """Joint (parallel) update of the trials ``par`` with ``model``, written back in place."""
        x, P = self._joint(par, xo, q_est, beta_est, Po, Pa, Poa)
        s, _ = self._filter_update(stream, par, self.ekf_joint, GaussianState(x, P), z, model, t)
        xo[par], q_est[par], beta_est[par] = s.x[:, :6], s.x[:, 6:10], s.x[:, 10:]
        Po[par], Pa[par], Poa[par] = s.P[:, :6, :6], s.P[:, 6:, 6:], s.P[:, :6, 6:]

    def _take_not_positive_definite(self, B):
        """Trials whose covariance lost positive definiteness since the last call (None: the
        EKF does not check)."""
        return None

    @staticmethod
    def _joint(idx, xo, q_est, beta_est, Po, Pa, Poa):
        """The 13-element joint state and 12×12 covariance of the trials ``idx``."""
        x = np.concatenate([xo[idx], q_est[idx], beta_est[idx]], axis=1)
        P = np.empty((len(idx), 12, 12))
        P[:, :6, :6], P[:, 6:, 6:] = Po[idx], Pa[idx]
        P[:, :6, 6:] = Poa[idx]
        P[:, 6:, :6] = np.swapaxes(Poa[idx], 1, 2)
        return x, P

    def _filter_update(self, stream, idx, flt, state, z, model, t):
        """The nominal update, or the robust one with the adaptation memory of ``stream``
        restricted to the trials ``idx`` of the batch (and written back)."""
        if self.robust is None:
            return flt.update(state, z, model, t)
        full = self._adapt[stream]
        sub = AdaptState(full.y[idx], full.count[idx], full.detections[idx])
        r = self.robust.update(flt, state, z, model, t, sub)
        full.y[idx], full.count[idx], full.detections[idx] = r.adapt.y, r.adapt.count, r.adapt.detections
        self._detections[idx] += r.detected
        return r.state, r.innovation

    # ------------------------------------------------------------------ records
    def _record(self, rec, j, t, x_true, q_true, aux_true, xo, q_est, beta_est, Po, Pa, Poa):
        M = rtn_matrix(x_true)
        e = xo - x_true
        ea = attitude_error_vector(q_true, q_est)  # estimate relative to truth, body axes
        eb = beta_est - aux_true
        aux = self.groups[3].name
        Pr = M @ Po[:, :3, :3] @ np.swapaxes(M, 1, 2)
        Pv = M @ Po[:, 3:, 3:] @ np.swapaxes(M, 1, 2)
        diag = lambda P: np.sqrt(np.clip(np.diagonal(P, axis1=1, axis2=2), 0, None))  # noqa: E731
        P = np.empty((len(xo), 12, 12))
        P[:, :6, :6], P[:, 6:, 6:], P[:, :6, 6:] = Po, Pa, Poa
        P[:, 6:, :6] = np.swapaxes(Poa, 1, 2)
        # NEES of est − truth; the filter's δθ (q = δq(δθ) ⊗ q̂) is −ea to first order
        full = np.concatenate([e, ea, eb], axis=1)
        ne, _ = nees(full, P)
        rec.record(
            j, t,
            {"pos": np.einsum("bij,bj->bi", M, e[:, :3]), "vel": np.einsum("bij,bj->bi", M, e[:, 3:]),
             "att": ea, aux: eb},
            {"pos": diag(Pr), "vel": diag(Pv), "att": diag(Pa[:, :3, :3]), aux: diag(Pa[:, 3:, 3:])},
            np.where(rec.diverged, np.nan, ne),
        )

    def _converged_time(self, rec, t_out) -> np.ndarray:
        """First output time after which position and attitude errors stay inside the
        convergence thresholds to the end (NaN if they never settle)."""
        c = self.cfg
        ep = np.sqrt(sum(rec.series[f"pos_{a}_err"] ** 2 for a in "rtn")) * 1e3
        ea = np.sqrt(sum(rec.series[f"att_{a}_err"] ** 2 for a in "xyz")) * DEG
        bad = ~((ep <= c.converged_pos_m) & (ea <= c.converged_att))
        out = np.full(len(ep), np.nan)
        last_bad = bad.shape[1] - 1 - np.argmax(bad[:, ::-1], axis=1)  # index of the last True
        idx = np.where(bad.any(axis=1), last_bad + 1, 0)
        settled = ~bad[:, -1]
        out[settled] = t_out[idx[settled]]
        return np.where(rec.diverged, np.nan, out)
