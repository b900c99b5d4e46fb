"""Scenario → world and estimator of ``formation-relative-only`` (issue 11, both magnetometers
failed): the formation world of the relative-navigation filters (orbits, attitudes, the camera)
with the relative-position sensor (``formation.relative_position``), and the EKF over both
absolute orbits (:class:`odad.estimators.formation_relonly.FormationRelativeOnlyFilter`)."""

from __future__ import annotations

from odad.estimators.formation_relonly import (
    POSITION_GROUPS,
    FormationRelativeOnlyFilter,
    RelativeOnlyConfig,
)
from odad.estimators.loop import LoopSettings, TrialLoop
from odad.simulation.formation import FormationWorld, RelativePositionSpec

from .build import formation_world, loop_settings


def build_relative_only(s) -> TrialLoop:
    """``formation-relative-only``: the filter model's gravity, ``process_noise`` (common) and
    ``differential_accel_m_s2_per_rthz`` (independent), ``initial_error`` and
    ``filter.initial_sigma`` per satellite; divergence bounds on the chief's position and the
    baseline; no attitude group."""
    base = formation_world(s)
    rp = s.formation.relative_position
    world = FormationWorld(base.spec, base.camera_spec, s.step_s,
                           relative_position=RelativePositionSpec(rp.noise_m, rp.rate_hz))
    b = loop_settings(s, world.evaluate_every, s.campaign.divergence.position_km * 1e3)
    settings = LoopSettings(b.seed, b.step_s, b.n_steps, b.output_every, b.ss_start_s, b.position_bound_m,
                            None, POSITION_GROUPS, ())
    f, ie = s.filter, s.initial_error
    p0, v0 = s.filter_initial_sigma()
    cfg = RelativeOnlyConfig(
        step_s=s.step_s,
        zonals=s.filter_model.gravity.zonals,
        accel_psd=f.process_noise.accel_m_s2_per_rthz ** 2,
        differential_psd=f.differential_accel_m_s2_per_rthz ** 2,
        initial_error=(ie.position_km * 1e3, ie.velocity_m_s),
        initial_sigma=(max(p0, 1e-6) * 1e3, max(v0, 1e-9)),
        noise_m=rp.noise_m,
        output_every=settings.output_every,
    )
    return TrialLoop(world, FormationRelativeOnlyFilter(cfg), settings)
