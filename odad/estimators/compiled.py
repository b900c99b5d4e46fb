"""Compiled runs of the trial loop: which configurations have a kernel, and how it is driven.

:func:`compiled_runner` looks at a :class:`~odad.estimators.loop.TrialLoop`'s world and estimator
and returns a runner when a compiled kernel (:mod:`odad.kernels`) implements that exact
configuration, else None (the loop then runs its numpy reference path).  A runner does what the
loop does, with the per-step work in compiled code:

1. the world's and the estimator's own ``start`` (numpy) draw the initial truth and estimate,
   so both paths start from the same bits;
2. the steps run in segments of at most :data:`SEGMENT` steps: for each, the time-only inputs
   (Earth rotation, which sensors are due) are computed for the segment, the sensor noise of the
   segment is drawn from each trial's own stream generators — the same sequence the numpy
   path's :class:`~odad.rng.NormalStream` draws — and one kernel call advances every trial;
3. the final state is written back into the world and the estimator, and the loop's own
   finalisation builds the outputs.

With a ``step_hook`` (``odad rerun``) the segments are one step long and the hook sees the
world and the estimator between the step and its evaluation, as on the numpy path.
"""

from __future__ import annotations

import time

import numpy as np

from odad.dynamics.constants import OMEGA_EARTH
from odad.filters import GaussianState, Innovation
from odad.rng import TrialStreams

from .base import ErrorRecorder

SEGMENT = 1024  # steps per kernel call (the random streams' block size)


def compiled_runner(loop):
    """A compiled runner for ``loop``'s configuration, or None."""
    from odad import kernels

    if not kernels.enabled():
        return None
    for cls in (CompiledOrbit, CompiledAttitude, CompiledRelNav):
        runner = cls.plan(loop)
        if runner is not None:
            return runner
    return None


def _ideal_magnetometer_world(ow) -> bool:
    """No calibration errors and no field beyond the IGRF model in this orbit world's truth
    (the kernels simulate the magnetometer themselves: bias and white noise only)."""
    return ow.mag_spec.calibration is None and ow.orbit.field_errors is None


def _ideal_gyro(world) -> bool:
    """No scale factor or misalignment on the spacecraft world's gyro (the kernels' gyro is ideal)."""
    return getattr(world.gyro_spec, "scale_factor", None) is None


def _stream_generators(stream) -> list:
    """The per-trial generators of a :class:`~odad.rng.NormalStream` that has not drawn yet."""
    if stream._buf.shape[1]:
        raise RuntimeError("a compiled run needs streams that have not drawn yet")
    return stream._gens


def _draw(gens, count: int, dim: int) -> np.ndarray:
    """The next ``count`` standard-normal ``dim``-vectors of every trial, (B, count, dim)."""
    if count == 0:
        return np.zeros((len(gens), 0, dim))
    return np.stack([g.standard_normal((count, dim)) for g in gens])


class CompiledOrbit:
    """``ekf`` (Taylor-2 STM) or ``ukf`` (scaled symmetric sigma points) on an
    :class:`~odad.simulation.OrbitWorld`: no consider states, no faults, no robust update, no
    drag nor manoeuvre in the truth, IGRF (or dipole) field models, zonal gravity.
    ``cpu_estimator_s`` as :class:`CompiledAttitude`'s (timed inside the kernel)."""

    @classmethod
    def plan(cls, loop):
        from odad.filters.sigma_points import MerweScaledSigmaPoints
        from odad.kernels.core import field_tables, gravity_params
        from odad.simulation.orbit import OrbitWorld

        from .mag_od import MagOrbitFilter

        world, est = loop.world, loop.estimator
        if type(world) is not OrbitWorld or type(est) is not MagOrbitFilter:
            return None
        if est.cfg.kind not in ("ekf", "ukf") or est.cfg.consider or est.robust is not None or est.bias \
                or est.augmented:
            return None
        if world.mag_spec.faults or not _ideal_magnetometer_world(world):
            return None
        if (world.dynamics.drag is not None or getattr(world.dynamics, "perturbations", ())
                or est.process.dynamics.drag is not None or world.orbit.maneuvers):
            return None
        if est.cfg.kind == "ekf" and est.process.stm != "taylor2":
            return None
        if est.cfg.kind == "ukf" and type(est.filter.sigma_points) is not MerweScaledSigmaPoints:
            return None
        if loop.settings.attitude_bound_rad is not None:
            return None
        tables = [field_tables(world.field), field_tables(est.field)]
        grav = [gravity_params(world.dynamics.gravity), gravity_params(est.process.dynamics.gravity)]
        if any(t is None for t in tables) or any(g is None for g in grav):
            return None
        return cls(loop, tables, grav)

    def __init__(self, loop, tables, grav):
        from odad.kernels.attitude import thread_clock
        from odad.kernels.orbit import segment

        self.loop, self.tables, self.grav = loop, tables, grav
        self.kernel = segment
        self.clock = thread_clock()
        self.earth = np.array([loop.world.earth.gmst0, OMEGA_EARTH])

    def run(self, trials, progress=None, step_hook=None):
        loop = self.loop
        s, world, est = loop.settings, loop.world, loop.estimator
        cpu0 = time.thread_time()
        trials = np.asarray(trials, dtype=np.int64)
        B = len(trials)
        streams = TrialStreams(s.seed, trials)
        data = world.start(streams)
        c = time.thread_time()
        est.start(world.truth, data, streams)
        t_out = loop.output_times()
        rec = ErrorRecorder(B, t_out, loop.groups, s.ss_start_s)
        loop._record(rec, 0, 0.0)
        cpu_est = np.array([time.thread_time() - c])  # the kernel adds its estimator part
        clock_buf = np.zeros(2, dtype=np.int64)
        if step_hook is not None:
            step_hook(0, 0.0, world.truth, est)
        names = list(rec.series)
        stack = np.stack([rec.series[n] for n in names])
        for i, n in enumerate(names):
            rec.series[n] = stack[i]  # the kernel writes the recorder's own arrays
        ss = np.stack([rec.ss_sumsq[g.name] for g in loop.groups])
        for i, g in enumerate(loop.groups):
            rec.ss_sumsq[g.name] = ss[i]
        reason = rec.diverged_reason
        xt, x, P = world.truth.x, est.state.x, est.state.P
        gens = _stream_generators(world._noise)
        innov = np.full((B, 3), np.nan)
        Q = est.process.process_noise(x, 0.0, s.step_s)
        R_mag = np.asarray(est.meas.R, dtype=float).reshape(1, 1)
        bias = np.asarray(world.mag_spec.bias_T, dtype=float)
        bound2 = s.position_bound_m**2
        ukf = est.cfg.kind == "ukf"
        if ukf:
            sp = est.filter.sigma_points
            Wm, Wc, c_ukf = np.asarray(sp.Wm, float), np.asarray(sp.Wc, float), float(sp.n + sp.lam)
        else:
            Wm, Wc, c_ukf = np.zeros(1), np.zeros(1), 0.0
        draw_bad = np.zeros(B, dtype=np.bool_)
        seg = 1 if step_hook is not None else SEGMENT
        every_progress = max(1, s.n_steps // 50)
        reported, j = 0, 1
        for k0 in range(1, s.n_steps + 1, seg):
            k1 = min(k0 + seg, s.n_steps + 1)
            ks = np.arange(k0, k1)
            due = np.array([world.clock.due(int(k)) for k in ks], dtype=np.bool_)
            noise = _draw(gens, int(due.sum()), 3)
            args = (s.step_s, xt, x, P, est.P0, Q, *self.grav, *self.tables, self.earth, due, noise,
                    world.mag_spec.noise_T, bias, R_mag, ukf, Wm, Wc, c_ukf, draw_bad,
                    s.output_every, s.ss_start_s, bound2,
                    ss, rec.nees_sum, rec.nees_count, rec.diverged, rec.diverged_t, reason, stack, j, innov,
                    self.clock, clock_buf, cpu_est)
            if step_hook is None:
                n_ss, j = self.kernel(k0, k1, True, True, *args)
            else:
                self.kernel(k0, k1, True, False, *args)
                est.innovations = {}
                if np.isfinite(innov[:, 2]).any():
                    y, S, nis = innov[:, :1].copy(), innov[:, 1:2, None].copy(), innov[:, 2].copy()
                    est.innovations = {"mag_magnitude": Innovation(y, S, nis)}
                step_hook(k0, k0 * s.step_s, world.truth, est)
                n_ss, j = self.kernel(k0, k1, False, True, *args)
            rec.ss_count += n_ss
            if progress is not None and k1 - 1 - reported >= every_progress:
                progress(k1 - 1 - reported)
                reported = k1 - 1
        if progress is not None and s.n_steps > reported:
            progress(s.n_steps - reported)
        est.state = GaussianState(x, P)
        return loop._finish(rec, trials, cpu0, float(cpu_est[0]))


class CompiledAttitude:
    """``serial`` / ``parallel`` / ``hybrid`` (with or without the batch start) and ``multirate``
    (:class:`~odad.estimators.mag_gyro.MultiRateFilter`: the parallel kernel with its long period,
    Schmidt short steps) on a :class:`~odad.simulation.SpacecraftWorld` with a gyro, optionally a
    Sun sensor, faults on the magnetometer and χ² rejection (``filter.adaptive.method: reject``;
    not with ``multirate``): no ``filter.consider`` states, no error budget, no star tracker, no
    drag nor manoeuvre in the truth, IGRF (or dipole) field models.

    ``cpu_estimator_s``: the estimator's ``start`` and the kernel's estimator part of every step
    (propagation, updates, evaluation), timed inside the kernel on the thread's CPU clock
    (:func:`odad.kernels.attitude.segment`); the world's truth and samples, the noise draws and
    the per-segment set-up in Python are not in it."""

    MODES = {"serial": 0, "parallel": 1, "hybrid": 2, "mag-attitude": 1, "multirate": 1}
    STREAMS = ("mag_magnitude", "mag_vector_serial", "mag_vector", "sun")

    @classmethod
    def plan(cls, loop):
        from odad.kernels.core import field_tables, gravity_params
        from odad.simulation.spacecraft import SpacecraftWorld

        from .mag_gyro import JointMEKF, MagGyroFilter, MultiRateFilter

        world, est = loop.world, loop.estimator
        if type(world) is not SpacecraftWorld or type(est) not in (MagGyroFilter, MultiRateFilter):
            return None
        if type(est) is MultiRateFilter and est.robust is not None:  # its χ² rejection: numpy path
            return None
        if est.cfg.mode not in cls.MODES or type(est.joint) is not JointMEKF:
            return None
        if est.cfg.consider or est.cfg.error_budget or est.switch.test != "per_sample" or est.mag_bias:
            return None
        if est.robust is not None and (est.robust.method != "reject"
                                       or est.robust.max_rejections is not None):
            return None
        if (world.gyro is None) != est.dynamic or world.star is not None or est.star:
            return None
        if (world.sun is None) != (not est.sun):
            return None
        ow = world.orbit_world
        if not (_ideal_magnetometer_world(ow) and _ideal_gyro(world)):
            return None
        if world.has_dipole or world.aero is not None:  # torques the kernel does not model
            return None
        if (ow.dynamics.drag is not None or getattr(ow.dynamics, "perturbations", ())
                or est.od.process.dynamics.drag is not None or ow.orbit.maneuvers):
            return None
        if est.od.process.stm != "taylor2" or loop.settings.attitude_bound_rad is not None:
            return None
        tables = [field_tables(ow.field), field_tables(est.od.field)]
        grav = [gravity_params(ow.dynamics.gravity), gravity_params(est.od.process.dynamics.gravity)]
        if any(t is None for t in tables) or any(g is None for g in grav):
            return None
        return cls(loop, tables, grav)

    def __init__(self, loop, tables, grav):
        from odad.kernels.attitude import segment, thread_clock

        self.loop, self.tables, self.grav = loop, tables, grav
        self.kernel = segment
        self.clock = thread_clock()
        self.earth = np.array([loop.world.orbit_world.earth.gmst0, OMEGA_EARTH])

    def _consts(self) -> np.ndarray:
        from odad.dynamics.constants import MU_EARTH, R_EARTH

        world, est = self.loop.world, self.loop.estimator
        body, g, sw = world.body, world.gyro, est.switch
        sv, su = (g.rate_noise_sigma_rad_s, g.bias_step_sigma_rad_s) if g is not None else (0.0, 0.0)
        Jf = est.cfg.dynamics.inertia if est.dynamic else body.inertia
        aux_scale = est.groups[3].scale  # deg/h (gyro bias) or deg/s (rate)
        robust = est.robust
        reject = robust is not None
        thr1 = robust.threshold(1) if reject else np.inf
        thr3 = robust.threshold(3) if reject else np.inf
        sun = world.sun
        sun_sigma = sun.noise_rad if sun is not None else 0.0
        fov = sun.fov_half_angle_rad if sun is not None else None
        cos_fov = -2.0 if fov is None else np.cos(fov)
        bs = sun.boresight_body if sun is not None else np.zeros(3)
        return np.array([*body.inertia, *body._k, *world.constant_torque, MU_EARTH, sv, su,
                         world.orbit_world.mag_spec.noise_T,
                         *world.orbit_world.mag_spec.bias_T, sw.position_sigma_m, est.nis_bound,
                         sw.consecutive, est.batch_steps, float(reject), thr1, thr3, sun_sigma, cos_fov, *bs,
                         R_EARTH, float(est.dynamic), *Jf, aux_scale, float(getattr(est, "long_every", 1))],
                        dtype=float)

    def _magnetometer_faults(self, ks, m_due, B):
        """Per magnetometer sample of the segment: scale, noise factor, extra bias (3,),
        availability, and the outliers (B, n, 3) — from the world's own fault schedule."""
        world = self.loop.world
        faults = world.orbit_world.magnetometer.faults
        times = [k * world.step_s for k, d in zip(ks, m_due, strict=True) if d]
        n = len(times)
        scale, nfac, extra = np.ones(n), np.ones(n), np.zeros((n, 3))
        avail = np.ones(n, dtype=np.bool_)
        outl = np.zeros((B, n, 3))
        if faults:
            for i, t in enumerate(times):
                sc, nf, ex, av, outs = faults.terms(t, B)
                scale[i], nfac[i], avail[i] = sc, nf, av
                extra[i] = ex
                for o in outs:
                    outl[:, i] += o
        return scale, nfac, extra, avail, outl

    def run(self, trials, progress=None, step_hook=None):
        from odad.dynamics.sun import sun_direction_eci

        from .orbit_batch import MagnitudeWindow, batch_orbit_fit

        loop = self.loop
        s, world, est = loop.settings, loop.world, loop.estimator
        cpu0 = time.thread_time()
        trials = np.asarray(trials, dtype=np.int64)
        B = len(trials)
        streams = TrialStreams(s.seed, trials)
        data = world.start(streams)
        c = time.thread_time()
        est.start(world.truth, data, streams)
        t_out = loop.output_times()
        rec = ErrorRecorder(B, t_out, loop.groups, s.ss_start_s)
        loop._record(rec, 0, 0.0)
        cpu_est = np.array([time.thread_time() - c])  # the kernel adds its estimator part
        clock_buf = np.zeros(2, dtype=np.int64)
        if step_hook is not None:
            step_hook(0, 0.0, world.truth, est)
        names = list(rec.series)
        stack = np.stack([rec.series[n] for n in names])
        for i, n in enumerate(names):
            rec.series[n] = stack[i]
        ss = np.stack([rec.ss_sumsq[g.name] for g in loop.groups])
        for i, g in enumerate(loop.groups):
            rec.ss_sumsq[g.name] = ss[i]
        tr, st = world.truth, est.st
        xt, qt, wt, bt = (np.ascontiguousarray(a) for a in (tr.x, tr.q, tr.w, tr.bias))
        omega = np.ascontiguousarray(data["gyro"].z, dtype=float).copy()
        gen_v, gen_u = _stream_generators(world._gyro_v), _stream_generators(world._gyro_u)
        gen_m = _stream_generators(world.orbit_world._noise)
        gen_s = _stream_generators(world._sun_noise)
        oe = world.evaluate_every
        nb = est.batch_steps
        win_z = np.zeros((B, nb + 1))
        win_act = np.zeros((B, nb + 1), dtype=np.bool_)
        innov = np.full((B, 4, 8), np.nan)
        consts = self._consts()
        mode = self.MODES[est.cfg.mode]
        Qa = np.ascontiguousarray(est.propagation.Q)
        k_batch = nb * oe if nb else -1
        seg = 1 if step_hook is not None else SEGMENT
        bounds = list(range(1, s.n_steps + 1, seg)) + [s.n_steps + 1]
        if k_batch > 0 and k_batch not in bounds:  # the batch start ends a segment
            bounds = sorted(set(bounds) | {k_batch, k_batch + 1})
        every_progress = max(1, s.n_steps // 50)
        reported, j = 0, 1
        for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
            ks = range(k0, k1)
            g_due = np.array([world.gyro_clock is not None and world.gyro_clock.due(k) for k in ks],
                             dtype=np.bool_)
            m_due = np.array([k % oe == 0 and world.mag_clock.due(k) for k in ks], dtype=np.bool_)
            s_due = np.array([world.sun is not None and world.sun_clock.due(k) for k in ks], dtype=np.bool_)
            n_g = int(g_due.sum())
            g_noise = np.concatenate([_draw(gen_v, n_g, 3), _draw(gen_u, n_g, 3)], axis=2)
            m_noise = _draw(gen_m, int(m_due.sum()), 3)
            m_faults = self._magnetometer_faults(ks, m_due, B)
            sun_t = [k * s.step_s for k, d in zip(ks, s_due, strict=True) if d]
            sun_dir = np.array([sun_direction_eci(world.epoch, t) for t in sun_t]).reshape(-1, 3)
            s_noise = _draw(gen_s, len(sun_t), 3)
            args = (s.step_s, oe, mode, consts, xt, qt, wt, bt, omega, st.xo, st.q, st.beta, st.Po, st.Pa,
                    st.Poa, est.P0o, est.P0a, Qa, est.Qo, *self.grav, *self.tables, self.earth,
                    g_due, g_noise, m_due, m_noise, *m_faults, s_due, sun_dir, s_noise,
                    est.parallel, est.switch_t, est.streak, est.frozen, est.detections, win_z, win_act,
                    s.output_every, s.ss_start_s, s.position_bound_m**2,
                    ss, rec.nees_sum, rec.nees_count, rec.diverged, rec.diverged_t, rec.diverged_reason,
                    stack, j, innov, self.clock, clock_buf, cpu_est)
            batch_now = k1 - 1 == k_batch
            if step_hook is None and not batch_now:
                n_ss, j = self.kernel(k0, k1, True, True, *args)
            else:
                self.kernel(k0, k1, True, False, *args)
                if batch_now:
                    c = time.thread_time()
                    self._batch_start(est, world, win_z, win_act, MagnitudeWindow, batch_orbit_fit)
                    cpu_est[0] += time.thread_time() - c
                if step_hook is not None and (k1 - 1) % oe == 0:  # the hook sees evaluated steps
                    self._write_back(world, est, xt, qt, wt, bt, innov)
                    step_hook(k1 - 1, (k1 - 1) * s.step_s, world.truth, est)
                n_ss, j = self.kernel(k0, k1, False, True, *args)
            rec.ss_count += n_ss
            if progress is not None and k1 - 1 - reported >= every_progress:
                progress(k1 - 1 - reported)
                reported = k1 - 1
        if progress is not None and s.n_steps > reported:
            progress(s.n_steps - reported)
        self._write_back(world, est, xt, qt, wt, bt, innov)
        return loop._finish(rec, trials, cpu0, float(cpu_est[0]))

    def _batch_start(self, est, world, win_z, win_act, MagnitudeWindow, batch_orbit_fit):
        """The batch start at the end of its window: the compiled fit (:func:`odad.kernels.orbit.
        batch_fit`) for the Taylor-2 STM, else the estimator's own numpy code."""
        from odad.kernels.orbit import batch_fit

        oe = world.evaluate_every
        nb = est.batch_steps
        st = est.st
        cfg = est.cfg.batch_init
        if est.od.process.stm == "taylor2":
            due = np.array([False] + [bool(world.mag_clock.due(m * oe)) for m in range(1, nb + 1)])
            t_of = np.arange(nb + 1) * oe * est.step_s
            P0 = np.ascontiguousarray(np.broadcast_to(est.P0o, (6, 6)), dtype=float)
            info0, L0 = np.linalg.inv(P0), np.linalg.cholesky(P0)
            R = float(np.asarray(est.od.meas.R).reshape(-1)[0])
            B = len(est.xo_prior)
            xb, Pb = np.empty((B, 6)), np.empty((B, 6, 6))
            batch_fit(np.ascontiguousarray(est.xo_prior, dtype=float), info0, L0,
                      np.ascontiguousarray(est.Qo, dtype=float), est.dt_orbit, nb, due, t_of, win_z,
                      win_act, R, int(cfg.iterations), float(cfg.max_step_sigma), self.grav[1],
                      self.tables[1], self.earth, xb, Pb)
        else:
            window = MagnitudeWindow()
            for m in range(1, nb + 1):
                if world.mag_clock.due(m * oe):
                    window.add(m, m * oe * est.step_s, win_z[:, m], win_act[:, m])
            xb, Pb = batch_orbit_fit(est.od.process, est.od.meas, est.Qo, est.dt_orbit, nb,
                                     est.xo_prior, est.P0o, window, cfg)
        use = ~est.parallel & ~est.frozen
        st.xo[use], st.Po[use], st.Poa[use] = xb[use], Pb[use], 0.0
        est.start_joint_from_batch(use, est.batch_steps * oe * est.step_s)
        est.window = None

    def _write_back(self, world, est, xt, qt, wt, bt, innov):
        from odad.simulation.spacecraft import SpacecraftTruth

        world._truth = SpacecraftTruth(xt, qt, wt, bt)
        est.innovations = {}
        for stream, name in enumerate(self.STREAMS):
            idx = np.flatnonzero(innov[:, stream, 7] == 1.0)
            if not len(idx):
                continue
            m = 1 if stream == 0 else 3
            S = np.zeros((len(idx), m, m))
            for c in range(m):
                S[:, c, c] = innov[idx, stream, 4 + c]
            est.innovations[name] = (idx, Innovation(innov[idx, stream, 1:1 + m].copy(), S,
                                                     innov[idx, stream, 0].copy()))


def _fresh_generators(seed: int, trials, name: str, skip: int, dim: int) -> list:
    """The per-trial generators of the stream ``name`` past its first ``skip`` draws of ``dim``
    numbers (what a :class:`~odad.rng.NormalStream` has handed out so far; a generator's numbers
    do not depend on how the draws are split into calls)."""
    from odad.rng import trial_generator

    gens = [trial_generator(seed, int(k), name) for k in trials]
    for g in gens:
        g.standard_normal((skip, dim))
    return gens


class CompiledRelNav:
    """``relnav-ukf`` (the USQUE, scaled symmetric sigma points, GRP chart) on a
    :class:`~odad.simulation.FormationWorld` of two free rigid bodies with the beacon camera
    (any beacons, camera offset, modelled offset or not, FOV): no satellite sensors, no
    relative-position sensor, no controlled attitudes, no camera mounting rotation, zonal gravity;
    no attitude bound.  The snapshot solver of the output frames runs after each segment
    (:meth:`RelNavFilter.snapshot_frame` / ``score_snapshot``, its LM and frame CRLB compiled).
    ``cpu_estimator_s``: the estimator's ``start`` and the kernel's filter and evaluation parts
    of every step (:func:`odad.kernels.relnav.segment`), not the posterior CRLB nor the snapshot
    solver."""

    @classmethod
    def plan(cls, loop):
        from odad.filters.manifolds import QuaternionErrorState
        from odad.filters.sigma_points import MerweScaledSigmaPoints
        from odad.kernels.core import gravity_params
        from odad.simulation.formation import FormationWorld

        from .relnav import RelNavFilter

        world, est = loop.world, loop.estimator
        if type(world) is not FormationWorld or type(est) is not RelNavFilter or est.cfg.kind != "relnav-ukf":
            return None
        if type(est.filter.sigma_points) is not MerweScaledSigmaPoints or len(est.filter.consider):
            return None
        hook = getattr(est.filter.state_add, "__self__", None)
        if type(hook) is not QuaternionErrorState or hook.chart != "grp" or hook.k != 6:
            return None
        if world.sensors_spec is not None or world.relative_position_spec is not None:
            return None
        f = world.spec
        if f.chief.control != "free" or f.deputy.control != "free":
            return None
        if world.camera.mounting_quat is not None or est.camera.mounting_quat is not None:
            return None
        if world.orbit.drag is not None or loop.settings.attitude_bound_rad is not None:
            return None
        if est.beacons.ndim != 2 or world.beacons.shape != est.beacons.shape:
            return None
        grav = gravity_params(world.orbit.gravity)
        if grav is None:
            return None
        return cls(loop, grav)

    def __init__(self, loop, grav):
        from odad.kernels.attitude import thread_clock
        from odad.kernels.relnav import segment

        self.loop, self.grav, self.kernel = loop, grav, segment
        self.clock = thread_clock()

    def _frame_bound(self, rho_t, q_t, seen):
        """The compiled :meth:`RelNavFilter.frame_bound` (:func:`odad.kernels.relnav.frame_bounds`)."""
        from odad.analysis.fisher import DEFAULT_RCOND
        from odad.kernels.relnav import frame_bounds

        est = self.loop.estimator
        B = len(rho_t)
        obs, tp, ta, cov = np.zeros(B, dtype=np.bool_), np.empty(B), np.empty(B), np.empty((B, 3, 3))
        c = np.asarray(est.cfg.truth_camera_offset_m, float)
        bea = np.ascontiguousarray(est.beacons, dtype=float)
        frame_bounds(np.ascontiguousarray(rho_t, dtype=float), np.ascontiguousarray(q_t, dtype=float),
                     np.ascontiguousarray(seen, dtype=np.bool_), bea, c, float(est.cfg.camera.noise_rad),
                     DEFAULT_RCOND, obs, tp, ta, cov)
        return obs, tp, ta, cov

    def _solve_poses(self, y, mask, rho0, q0):
        """The compiled single-frame solver (:func:`odad.kernels.relnav.solve_poses`, the
        estimator's ``solve_pose`` settings): ``(rho, q_DC, good)``."""
        from odad.analysis.fisher import DEFAULT_RCOND
        from odad.kernels.relnav import solve_poses

        from .relnav import SNAPSHOT_TOL

        est = self.loop.estimator
        B = len(y)
        rho, q, good = np.empty((B, 3)), np.empty((B, 4)), np.zeros(B, dtype=np.bool_)
        solve_poses(np.ascontiguousarray(y, dtype=float), np.ascontiguousarray(mask, dtype=np.bool_),
                    np.ascontiguousarray(rho0, dtype=float), np.ascontiguousarray(q0, dtype=float),
                    np.ascontiguousarray(est.beacons, dtype=float), np.asarray(est.camera.offset_m, float),
                    float(est.camera.noise_rad), SNAPSHOT_TOL, 30, DEFAULT_RCOND, rho, q, good)
        return rho, q, good

    def _consts(self) -> np.ndarray:
        from odad.dynamics.constants import MU_EARTH
        from odad.dynamics.quaternion import _grp_f

        world, est = self.loop.world, self.loop.estimator
        cfg, sp = est.cfg, est.filter.sigma_points
        hook = est.filter.state_add.__self__
        a, f = _grp_f(hook.a, hook.f)
        cam = world.camera
        cos_fov = -2.0 if cam.fov_half_angle_rad is None else float(np.cos(cam.fov_half_angle_rad))
        proc = est.process
        bodies = []
        for body in (world.chief_body, world.deputy_body):
            bodies += [*body.inertia, *body._k, *body._jinv]
        return np.array([sp.n + sp.lam, a, f, proc.accel_psd, proc.chief_angular_accel_psd, cam.noise_rad,
                         cos_fov, MU_EARTH, *bodies, *np.asarray(cfg.truth_camera_offset_m, float),
                         *est.camera.offset_m, *cam.boresight], dtype=float)

    def run(self, trials, progress=None, step_hook=None):
        from odad.simulation.formation import FormationTruth

        from .relnav import GROUPS

        loop = self.loop
        s, world, est = loop.settings, loop.world, loop.estimator
        cpu0 = time.thread_time()
        trials = np.asarray(trials, dtype=np.int64)
        B = len(trials)
        streams = TrialStreams(s.seed, trials)
        data = world.start(streams)
        c = time.thread_time()
        est.start(world.truth, data, streams)
        t_out = loop.output_times()
        rec = ErrorRecorder(B, t_out, loop.groups, s.ss_start_s)
        loop._record(rec, 0, 0.0)
        cpu_est = np.array([time.thread_time() - c])  # the kernel adds its filter and evaluation parts
        clock_buf = np.zeros(2, dtype=np.int64)
        if step_hook is not None:
            step_hook(0, 0.0, world.truth, est)
        names = list(rec.series)
        stack = np.stack([rec.series[n] for n in names])
        for i, n in enumerate(names):
            rec.series[n] = stack[i]
        ss = np.stack([rec.ss_sumsq[g.name] for g in GROUPS])
        for i, g in enumerate(GROUPS):
            rec.ss_sumsq[g.name] = ss[i]
        tr = world.truth
        xc, xd, qC, wC, qD, wD = (np.ascontiguousarray(a, dtype=float).copy()
                                  for a in (tr.xc, tr.xd, tr.qC, tr.wC, tr.qD, tr.wD))
        rel = np.ascontiguousarray(np.concatenate([tr.rho, tr.v, tr.q_DC, tr.w], axis=1))
        x = np.ascontiguousarray(est.state.x, dtype=float).copy()
        P = np.ascontiguousarray(est.state.P, dtype=float).copy()
        P0 = np.ascontiguousarray(est.P0_fallback)
        N = len(world.beacons)
        beacons = np.ascontiguousarray(world.beacons, dtype=float)
        normals = np.ascontiguousarray(world.normals, dtype=float)
        unit, rot = (np.ascontiguousarray(a) for a in est.process._noise_blocks(s.step_s))
        sp = est.filter.sigma_points
        Wm, Wc = np.asarray(sp.Wm, float), np.asarray(sp.Wc, float)
        consts = self._consts()
        frame_y = np.ascontiguousarray(data["camera"].z, dtype=float).copy()
        frame_seen = np.ascontiguousarray(data["camera"].available, dtype=np.bool_).copy()
        draw_bad = np.zeros(B, dtype=np.bool_)
        pcrb_C = np.ascontiguousarray(est.pcrb_C).copy()
        pcrb_prev = np.zeros((B, 13))
        pcrb_on = np.zeros(B, dtype=np.bool_)
        nis = np.full(B, np.nan)
        innov = np.full((B, 1 + 4 * N), np.nan)
        sums = [est.axes_sumsq["pos"], est.axes_sumsq["att"], est.nis_sum, est.nis_n, est.pcrb_sum["pos"],
                est.pcrb_sum["att"], est.pcrb_n]
        # the camera's unit normals: frame 0 (world.start) took the stream's first draw
        gens = _fresh_generators(s.seed, trials, world.CAMERA_STREAM, 1, 3 * N)
        oe = s.output_every
        seg = 1 if step_hook is not None else SEGMENT
        every_progress = max(1, s.n_steps // 50)
        reported, j = 0, 1
        for k0 in range(1, s.n_steps + 1, seg):
            k1 = min(k0 + seg, s.n_steps + 1)
            ks_out = [k for k in range(k0, k1) if k % oe == 0]
            n_out = len(ks_out)
            noise = _draw(gens, k1 - k0, 3 * N)
            out_y, out_seen = np.empty((B, n_out, N, 3)), np.zeros((B, n_out, N), dtype=np.bool_)
            out_rel = np.empty((B, n_out, 13))
            args = (s.step_s, consts, Wm, Wc, unit, rot, beacons, normals, self.grav,
                    xc, xd, qC, wC, qD, wD, rel, x, P, P0, draw_bad, noise, frame_y, frame_seen,
                    out_y, out_seen, out_rel, pcrb_C, pcrb_prev, pcrb_on, nis,
                    oe, s.ss_start_s, s.position_bound_m**2,
                    ss, rec.nees_sum, rec.nees_count, rec.diverged, rec.diverged_t, rec.diverged_reason,
                    stack, j, *sums, innov, self.clock, clock_buf, cpu_est)
            if step_hook is None:
                n_ss, j = self.kernel(k0, k1, True, True, *args)
            else:
                self.kernel(k0, k1, True, False, *args)
                self._write_back(world, est, xc, xd, qC, wC, qD, wD, rel, x, P, innov, nis, N, FormationTruth)
                step_hook(k0, k0 * s.step_s, world.truth, est)
                n_ss, j = self.kernel(k0, k1, False, True, *args)
            rec.ss_count += n_ss
            for m, k in enumerate(ks_out):  # the snapshot solver on the output frames
                est.snapshot_frame(out_y[:, m], out_seen[:, m], self._solve_poses)
                if rec.in_window(k * s.step_s):
                    rho_t, q_t = out_rel[:, m, :3].copy(), out_rel[:, m, 6:10].copy()
                    est.score_snapshot(rho_t, q_t, self._frame_bound)
            if progress is not None and k1 - 1 - reported >= every_progress:
                progress(k1 - 1 - reported)
                reported = k1 - 1
        if progress is not None and s.n_steps > reported:
            progress(s.n_steps - reported)
        self._write_back(world, est, xc, xd, qC, wC, qD, wD, rel, x, P, innov, nis, N, FormationTruth)
        est.pcrb_C, est.pcrb_prev = pcrb_C, pcrb_prev
        est.last_seen = frame_seen
        return loop._finish(rec, trials, cpu0, float(cpu_est[0]))

    @staticmethod
    def _write_back(world, est, xc, xd, qC, wC, qD, wD, rel, x, P, innov, nis, N, FormationTruth):
        world._truth = FormationTruth(xc.copy(), xd.copy(), qC.copy(), wC.copy(), qD.copy(), wD.copy(),
                                      rel[:, :3].copy(), rel[:, 3:6].copy(), rel[:, 6:10].copy(),
                                      rel[:, 10:].copy())
        est.state = GaussianState(x, P)
        est.nis = nis.copy()
        m = 2 * N
        S = np.zeros((len(x), m, m))
        for c in range(m):
            S[:, c, c] = innov[:, 1 + m + c]
        est.innovations = {"los": Innovation(innov[:, 1:1 + m].copy(), S, innov[:, 0].copy())}
