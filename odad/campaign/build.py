"""Scenario → estimator: the one place that turns the validated scenario into physics objects.

Everything downstream of here takes plain numbers in SI units.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from odad.dynamics.elements import keplerian_to_cartesian, tle_state_at
from odad.estimators.mag_gyro import MagGyroConfig, MagGyroOrbitAttitude
from odad.estimators.mag_od import Environment, MagODConfig, MagOrbitDetermination
from odad.estimators.orbit_batch import BatchInitConfig
from odad.estimators.relnav import RelativeNavigation, RelNavConfig, crlb_columns
from odad.estimators.usque import UsqueOrbitAttitude
from odad.sensors.beacon_camera import beacon_layout
from odad.sensors.faults import FaultSpec

R_EARTH_KM = 6378.137


def initial_state(s) -> np.ndarray:
    """Nominal initial ECI state [m, m/s] of the scenario's orbit at its epoch."""
    o = s.orbit
    if o.kind == "keplerian":
        sma_km = o.sma_km if o.sma_km is not None else R_EARTH_KM + o.altitude_km
        return np.asarray(
            keplerian_to_cartesian(
                sma_km * 1e3,
                o.ecc,
                np.radians(o.inc_deg),
                np.radians(o.raan_deg),
                np.radians(o.argp_deg),
                np.radians(o.ta_deg),
            ),
            dtype=float,
        )
    if o.kind == "cartesian":
        return np.concatenate([np.asarray(o.r_km) * 1e3, np.asarray(o.v_km_s) * 1e3])
    if o.kind == "tle":
        return np.asarray(tle_state_at(o.line1, o.line2, s.epoch_datetime), dtype=float)
    raise ValueError(f"unknown orbit kind {o.kind!r}")


def environment(env, with_drag: bool) -> Environment:
    mag = env.magnetic
    degree = getattr(mag, "degree", 1)
    drag = None
    if with_drag and getattr(env, "drag", None) is not None:
        drag = (env.drag.cd, env.drag.area_m2, env.drag.mass_kg)
    return Environment(env.gravity.zonals, mag.model, degree, drag)


def fault_specs(s, sensor: str, unit_to_si: float, bias_field: str = "bias_nT") -> tuple[FaultSpec, ...]:
    """The scenario's faults acting on ``sensor``, in SI; each keeps its own stream name."""
    out = []
    for i, f in enumerate(s.faults):
        if f.sensor != sensor:
            continue
        bias = getattr(f, bias_field, None)
        out.append(
            FaultSpec(
                kind=f.kind,
                start_s=f.start_s,
                end_s=getattr(f, "end_s", None),
                probability=getattr(f, "probability", 0.0),
                magnitude_sigma=getattr(f, "magnitude_sigma", 0.0),
                bias=None if bias is None else tuple(np.asarray(bias) * unit_to_si),
                factor=getattr(f, "factor", 1.0),
                stream=f"faults.{i}",
            )
        )
    return tuple(out)


def mag_od_config(s) -> MagODConfig:
    f = s.filter
    m = s.sensors.magnetometer
    ie = s.initial_error
    p0 = f.initial_sigma.position_km if f.initial_sigma.position_km is not None else ie.position_km
    v0 = f.initial_sigma.velocity_m_s if f.initial_sigma.velocity_m_s is not None else ie.velocity_m_s
    return MagODConfig(
        epoch=s.epoch_datetime,
        duration_s=s.duration_s(),
        step_s=s.step_s,
        x0=tuple(initial_state(s)),
        truth=environment(s.truth, with_drag=True),
        filter_env=environment(s.filter_model, with_drag=False),
        mag_noise_T=m.noise_nT * 1e-9,
        mag_bias_T=tuple(np.asarray(m.bias_nT, dtype=float) * 1e-9),
        mag_rate_hz=m.rate_hz,
        init_pos_sigma_m=ie.position_km * 1e3,
        init_vel_sigma_m_s=ie.velocity_m_s,
        P0_pos_sigma_m=max(p0, 1e-6) * 1e3,
        P0_vel_sigma_m_s=max(v0, 1e-9),
        filter_kind=f.kind,
        accel_noise_m_s2_per_rthz=f.process_noise.accel_m_s2_per_rthz,
        ukf_alpha=getattr(f, "alpha", 1.0),
        ukf_beta=getattr(f, "beta", 2.0),
        ukf_kappa=getattr(f, "kappa", 0.0),
        output_step_s=s.campaign.output_step_s,
        ss_start_s=s.steady_state_start_s(),
        divergence_pos_m=s.campaign.divergence.position_km * 1e3,
        seed=s.campaign.seed,
        mag_faults=fault_specs(s, "magnetometer", 1e-9),
        adaptive=None if f.adaptive is None else f.adaptive.model_dump(),
    )


def sun_sensor_config(sun) -> dict:
    if sun is None:
        return {}
    deg = np.pi / 180.0
    fov = None if sun.fov_half_angle_deg is None else sun.fov_half_angle_deg * deg
    return {"sun_noise_rad": sun.noise_deg * deg, "sun_rate_hz": sun.rate_hz, "sun_fov_half_angle_rad": fov}


ARCSEC = np.pi / 180.0 / 3600.0


def star_tracker_config(s) -> dict:
    st = s.sensors.star_tracker
    if st is None:
        return {}
    return {"star_noise_rad": st.noise_arcsec * ARCSEC, "star_rate_hz": st.rate_hz,
            "star_faults": fault_specs(s, "star_tracker", ARCSEC, "bias_arcsec")}


def mag_gyro_config(s) -> MagGyroConfig:
    sc, g, f, ie = s.spacecraft, s.sensors.gyro, s.filter, s.initial_error
    att = sc.initial_attitude
    sig = f.initial_sigma
    deg, deg_h = np.pi / 180.0, np.pi / 180.0 / 3600.0
    extra = {}
    if g is not None:
        extra.update(
            gyro_arw=g.arw_deg_per_sqrt_h * deg / 60.0,
            gyro_rrw=g.rrw_deg_per_h_per_sqrt_h * deg_h / 60.0,
            gyro_bias_sigma=g.initial_bias_deg_h * deg_h,
            gyro_rate_hz=g.rate_hz,
            P0_bias_sigma=(
                sig.gyro_bias_deg_h if sig.gyro_bias_deg_h is not None else max(g.initial_bias_deg_h, 1e-6)
            )
            * deg_h,
        )
    if f.kind == "mag-attitude":
        rate0 = sig.rate_deg_s if sig.rate_deg_s is not None else max(ie.rate_deg_s, 1e-6)
        extra.update(
            init_rate_sigma=ie.rate_deg_s * deg,
            P0_rate_sigma=rate0 * deg,
            torque_noise=f.process_noise.torque_N_m_per_rthz,
        )
    batch = getattr(f, "batch_init", None)
    if batch is not None:
        extra["batch_init"] = BatchInitConfig(
            window_s=batch.window_orbits * s.orbital_period_s(),
            iterations=batch.iterations,
            max_step_sigma=batch.max_step_sigma,
        )
    if f.kind == "parallel-ukf":
        extra.update(grp_a=f.a, grp_f=f.f)
    if f.kind == "hybrid":
        extra.update(
            switch_pos_sigma_m=f.switch.position_sigma_km * 1e3,
            switch_nis_probability=f.switch.nis_probability,
            switch_consecutive=f.switch.consecutive,
        )
    return MagGyroConfig(
        orbit=replace(mag_od_config(s), filter_kind="ekf"),
        mode=f.kind,
        inertia=tuple(sc.inertia_kg_m2),
        attitude_kind=att.kind,
        attitude_q0=tuple(getattr(att, "quaternion", (0.0, 0.0, 0.0, 1.0))),
        rate0=tuple(np.asarray(getattr(att, "rate_deg_s", (0.0, 0.0, 0.0))) * deg),
        attitude_dispersion=att.dispersion_deg * deg,
        rate_dispersion=att.rate_dispersion_deg_s * deg,
        constant_torque=tuple(sc.constant_torque_N_m),
        init_att_sigma=ie.attitude_deg * deg,
        P0_att_sigma=(sig.attitude_deg if sig.attitude_deg is not None else max(ie.attitude_deg, 1e-6)) * deg,
        converged_pos_m=s.campaign.convergence.position_km * 1e3,
        converged_att=s.campaign.convergence.attitude_deg * deg,
        **extra,
        **sun_sensor_config(s.sensors.sun_sensor),
        **star_tracker_config(s),
    )


def beacon_positions(beacons) -> np.ndarray:
    """The scenario's beacons, chief axes [m] ``(N, 3)``."""
    if hasattr(beacons, "positions_m"):
        return np.asarray(beacons.positions_m, dtype=float)
    return beacon_layout(beacons.layout, beacons.count, beacons.size_m, seed=beacons.seed)


def relnav_config(s) -> RelNavConfig:
    fm, cam, f = s.formation, s.vision.camera, s.filter
    deg = np.pi / 180.0
    p_H, v_H = fm.hill_state()
    return RelNavConfig(
        duration_s=s.duration_s(),
        step_s=s.step_s,
        chief_x0=tuple(initial_state(s)),
        hill_position_m=p_H,
        hill_velocity_m_s=v_H,
        zonals=s.truth.gravity.zonals,
        chief_inertia=tuple(fm.chief.inertia_kg_m2),
        deputy_inertia=tuple(fm.deputy.inertia_kg_m2),
        chief_att_dispersion=fm.chief.attitude.dispersion_deg * deg,
        chief_rate_dispersion=fm.chief.attitude.rate_dispersion_deg_s * deg,
        deputy_att_dispersion=fm.deputy.attitude.dispersion_deg * deg,
        deputy_rate_dispersion=fm.deputy.attitude.rate_dispersion_deg_s * deg,
        beacons=tuple(map(tuple, beacon_positions(s.vision.beacons))),
        camera_offset_m=tuple(cam.offset_m),
        boresight=tuple(cam.boresight),
        fov_half_angle=min(0.5 * cam.fov_deg, 180.0) * deg,
        noise_rad=cam.noise_rad(),
        filter_kind=f.kind,
        model_offset=f.model_offset,
        accel_psd=f.process_noise.accel_m_s2_per_rthz**2,
        angular_accel_psd=f.process_noise.angular_accel_rad_s2_per_rthz**2,
        chief_angular_accel_psd=f.process_noise.chief_angular_accel_rad_s2_per_rthz**2,
        P0_vel_sigma=f.initial_sigma.velocity_m_s,
        P0_rate_sigma=f.initial_sigma.rate_deg_s * deg,
        ukf_alpha=getattr(f, "alpha", 1.0),
        ukf_beta=getattr(f, "beta", 2.0),
        ukf_kappa=getattr(f, "kappa", 0.0),
        grp_a=getattr(f, "a", 1.0),
        grp_f=getattr(f, "f", None),
        output_step_s=s.campaign.output_step_s,
        ss_start_s=s.steady_state_start_s(),
        seed=s.campaign.seed,
    )


ESTIMATORS = {
    "ekf": lambda s: MagOrbitDetermination(mag_od_config(s)),
    "ukf": lambda s: MagOrbitDetermination(mag_od_config(s)),
    "serial": lambda s: MagGyroOrbitAttitude(mag_gyro_config(s)),
    "parallel": lambda s: MagGyroOrbitAttitude(mag_gyro_config(s)),
    "parallel-ukf": lambda s: UsqueOrbitAttitude(mag_gyro_config(s)),
    "hybrid": lambda s: MagGyroOrbitAttitude(mag_gyro_config(s)),
    "mag-attitude": lambda s: MagGyroOrbitAttitude(mag_gyro_config(s)),
    "relnav-ekf": lambda s: RelativeNavigation(relnav_config(s)),
    "relnav-gsof": lambda s: RelativeNavigation(relnav_config(s)),
    "relnav-ukf": lambda s: RelativeNavigation(relnav_config(s)),
}


def _relnav_crlb(s, result) -> dict:
    """Sweep columns beside the Monte-Carlo RMS: the single-frame CRLB of the cell's nominal
    geometry (:func:`odad.estimators.relnav.crlb_columns`)."""
    return crlb_columns(relnav_config(s))


def _register_sweep_columns() -> None:
    from odad.sweep_plots import register_bound

    from .sweep import EXTRA_COLUMNS, register_extra_columns

    for metric, column, label in (
        ("pos_rms_m", "crlb_pos_m", "single-frame CRLB, initial geometry"),
        ("att_rms_deg", "crlb_att_deg", "single-frame CRLB, initial geometry"),
        ("snapshot_pos_rms_m", "snapshot_crlb_pos_m_median", "CRLB of the same frames"),
        ("snapshot_att_rms_deg", "snapshot_crlb_att_deg_median", "CRLB of the same frames"),
    ):
        register_bound(metric, column, label)

    for kind in ("relnav-ekf", "relnav-gsof", "relnav-ukf"):
        if _relnav_crlb not in EXTRA_COLUMNS.get(kind, []):
            register_extra_columns(kind, _relnav_crlb)


_register_sweep_columns()


def build_estimator(s):
    """The estimator for the scenario's ``filter.kind`` (the filter registry)."""
    return ESTIMATORS[s.filter.kind](s)
