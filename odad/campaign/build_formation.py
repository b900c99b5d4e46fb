"""Scenario → world and estimator of the formation absolute-state filters (``formation-*``):
both satellites' own sensors (``formation.chief.sensors``, ``formation.deputy.sensors``), the
camera, and one parallel magnetometer + gyro filter configuration per satellite.

Kept beside :mod:`odad.campaign.build` (whose common parts it uses) so the formation family is
one module; its registry entries name :func:`build_formation`.
"""

from __future__ import annotations

import numpy as np

from odad.estimators.formation_abs import (
    ATTITUDE_GROUPS,
    POSITION_GROUPS,
    FormationCentralisedFilter,
    FormationConfig,
    FormationFederatedFilter,
    FormationStandaloneFilter,
    FormationTwoStepFilter,
)
from odad.estimators.loop import LoopSettings, TrialLoop
from odad.estimators.mag_gyro import AttitudeFilterConfig
from odad.estimators.mag_od import OrbitFilterConfig, OrbitSigmas
from odad.simulation.formation import (
    CameraSpec,
    FormationSensorsSpec,
    FormationWorld,
    MemberSensorsSpec,
)
from odad.simulation.orbit import MagnetometerSpec
from odad.simulation.spacecraft import GyroSpec, StarTrackerSpec, SunSensorSpec

from .build import ARCSEC, DEG, DEG_H, environment, fault_specs, formation_world, loop_settings

MEMBERS = ("chief", "deputy")


def member_sensors(s, member: str) -> MemberSensorsSpec:
    """The truth's sensors of one satellite (``formation.<member>.sensors``), SI, with the faults
    naming it (``sensor: <member>.magnetometer``)."""
    b = getattr(s.formation, member).sensors
    m, g = b.magnetometer, b.gyro
    mag = MagnetometerSpec(m.noise_nT * 1e-9, tuple(np.asarray(m.bias_nT, dtype=float) * 1e-9), m.rate_hz,
                           fault_specs(s, f"{member}.magnetometer", 1e-9))
    gyro = GyroSpec(g.arw_deg_per_sqrt_h * DEG / 60.0, g.rrw_deg_per_h_per_sqrt_h * DEG_H / 60.0,
                    g.initial_bias_deg_h * DEG_H, g.rate_hz)
    sun = star = None
    if b.sun_sensor is not None:
        sn = b.sun_sensor
        fov = None if sn.fov_half_angle_deg is None else sn.fov_half_angle_deg * DEG
        sun = SunSensorSpec(sn.noise_deg * DEG, sn.rate_hz, fov)
    if b.star_tracker is not None:
        st = b.star_tracker
        star = StarTrackerSpec(st.noise_arcsec * ARCSEC, st.rate_hz,
                               fault_specs(s, f"{member}.star_tracker", ARCSEC, "bias_arcsec"))
    return MemberSensorsSpec(mag, gyro, sun, star)


def formation_sensors_world(s) -> FormationWorld:
    """The formation world of the relative-navigation filters with both satellites' sensors."""
    base = formation_world(s)
    sensors = FormationSensorsSpec(s.epoch_datetime, environment(s.truth, with_drag=False),
                                   member_sensors(s, "chief"), member_sensors(s, "deputy"))
    return FormationWorld(base.spec, base.camera_spec, s.step_s, sensors)


def member_filter_config(s, spec: MemberSensorsSpec, orbit_every: int) -> AttitudeFilterConfig:
    """One satellite's parallel magnetometer + gyro filter: the scenario's filter model,
    ``initial_error`` and ``filter.initial_sigma``, the satellite's own sensors."""
    f, ie = s.filter, s.initial_error
    sig = f.initial_sigma
    p0, v0 = s.filter_initial_sigma()
    orbit = OrbitFilterConfig(
        kind="ekf",
        epoch=s.epoch_datetime,
        step_s=s.step_s,
        environment=environment(s.filter_model, with_drag=False),
        mag_noise_T=spec.magnetometer.noise_T,
        accel_noise_m_s2_per_rthz=f.process_noise.accel_m_s2_per_rthz,
        initial_error=OrbitSigmas(ie.position_km * 1e3, ie.velocity_m_s),
        initial_sigma=OrbitSigmas(max(p0, 1e-6) * 1e3, max(v0, 1e-9)),
    )
    bias0 = (sig.gyro_bias_deg_h * DEG_H if sig.gyro_bias_deg_h is not None
             else max(spec.gyro.bias_sigma, 1e-12))
    c = s.campaign.convergence
    return AttitudeFilterConfig(
        mode="parallel",
        orbit=orbit,
        orbit_every=orbit_every,
        gyro=spec.gyro,
        initial_attitude_error=ie.attitude_deg * DEG,
        initial_attitude_sigma=(sig.attitude_deg if sig.attitude_deg is not None
                                else max(ie.attitude_deg, 1e-6)) * DEG,
        initial_bias_sigma=bias0,
        sun_noise_rad=None if spec.sun is None else spec.sun.noise_rad,
        star_noise_rad=None if spec.star is None else spec.star.noise_rad,
        convergence=(c.position_km * 1e3, c.attitude_deg * DEG),
    )


def _coupling(s) -> dict:
    """The centralised and federated filters' coupling (and fusion) settings (SI), none for the
    standalone filter."""
    f = s.filter
    if f.kind == "formation-standalone":
        return {}
    out = {"couple_after_s": f.couple_after_s, "couple_attitude_sigma": f.couple_attitude_sigma_deg * DEG,
           "relative_velocity_sigma": f.relative_velocity_sigma_m_s}
    if f.kind == "formation-two-step":
        out["pseudo_every"] = int(round(f.pseudo_period_s / s.step_s))
    if f.kind == "formation-federated":
        b, iso = f.information_sharing, f.isolation
        out.update(beta=(b.chief, b.deputy, b.relative), reset=f.reset,
                   fusion_every=int(round(f.fusion_period_s / s.step_s)),
                   isolation=None if iso is None else (iso.window, iso.probability))
    return out


def build_formation(s) -> TrialLoop:
    """``formation-standalone`` / ``formation-centralised`` on a :class:`FormationWorld` with
    both satellites' sensors; the divergence bounds act on both satellites."""
    world = formation_sensors_world(s)
    base = loop_settings(s, world.evaluate_every, s.campaign.divergence.position_km * 1e3)
    settings = LoopSettings(base.seed, base.step_s, base.n_steps, base.output_every, base.ss_start_s,
                            base.position_bound_m, base.attitude_bound_rad, POSITION_GROUPS, ATTITUDE_GROUPS)
    cam = world.camera_spec
    offset = cam.offset_m if getattr(s.filter, "model_offset", True) else (0.0, 0.0, 0.0)
    sens = world.sensors_spec
    cfg = FormationConfig(
        kind=s.filter.kind,
        chief=member_filter_config(s, sens.chief, world.evaluate_every),
        deputy=member_filter_config(s, sens.deputy, world.evaluate_every),
        output_every=settings.output_every,
        camera=CameraSpec(cam.beacons, offset, cam.boresight, cam.fov_half_angle, cam.noise_rad),
        nominal_pose=world.nominal_pose(),
        **_coupling(s),
    )
    if s.filter.kind == "formation-chief-first":
        from odad.estimators.formation_chief_first import FormationChiefFirstFilter
        from odad.filters.sigma_points import UnscentedParams

        f = s.filter
        unscented = UnscentedParams(f.alpha, f.beta, f.kappa, f.sigma_points, f.w0)
        return TrialLoop(world, FormationChiefFirstFilter(cfg, unscented), settings)
    if s.filter.kind == "formation-two-step":
        return TrialLoop(world, FormationTwoStepFilter(cfg, _relative_config(s, world, settings)), settings)
    cls = {"formation-centralised": FormationCentralisedFilter,
           "formation-federated": FormationFederatedFilter,
           "formation-standalone": FormationStandaloneFilter}[s.filter.kind]
    return TrialLoop(world, cls(cfg), settings)


def _relative_config(s, world, settings):
    """The two-step filter's step 1: a ``relnav-ekf`` relative filter with the scenario's
    ``filter.relative_process_noise`` and ``relative_initial_sigma``."""
    from odad.estimators.relnav import RelNavFilterConfig

    f, cam = s.filter, world.camera_spec
    offset = cam.offset_m if f.model_offset else (0.0, 0.0, 0.0)
    pn, sig = f.relative_process_noise, f.relative_initial_sigma
    return RelNavFilterConfig(
        kind="relnav-ekf", step_s=s.step_s,
        camera=CameraSpec(cam.beacons, offset, cam.boresight, cam.fov_half_angle, cam.noise_rad),
        truth_camera_offset_m=cam.offset_m, accel_psd=pn.accel_m_s2_per_rthz**2,
        angular_accel_psd=pn.angular_accel_rad_s2_per_rthz**2,
        chief_angular_accel_psd=pn.chief_angular_accel_rad_s2_per_rthz**2,
        initial_sigma_velocity=sig.velocity_m_s, initial_sigma_rate=sig.rate_deg_s * DEG,
        range_m=world.spec.range_m, nominal_pose=world.nominal_pose(), output_every=settings.output_every)
