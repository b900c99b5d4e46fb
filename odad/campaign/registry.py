"""The estimator registry: one entry per ``filter.kind``, the only list of kinds.

An entry says how to build the kind's campaign estimator from a validated scenario, which
scenario filter model it validates against (that model declares the family and the sensors the
kind needs: ``family``, ``requires``), its bundled example scenario, and what a sweep cell of
that kind adds beside the Monte-Carlo statistics: extra columns computed from the cell's
scenario (e.g. a Cramér–Rao bound) and the bounds its figures draw beside a metric.  The
engine, sweeps, ``odad rerun``, the figures and the conformance tests read it; the scenario's
filter union is checked against it by a test.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from odad.scenario import models

from . import build, build_formation, build_relonly


@dataclass(frozen=True)
class Bound:
    """A sweep column drawn as a bound beside a metric: ``metric`` (a runs column, e.g.
    ``pos_rms_m``), ``column`` (a sweep.parquet column) and its legend ``label``."""

    metric: str
    column: str
    label: str


@dataclass(frozen=True)
class EstimatorEntry:
    """One ``filter.kind``: its scenario model, builder, example scenario, sweep additions."""

    kind: str
    model: type
    build: Callable
    example: str
    sweep_columns: Callable[[object], Mapping[str, float]] | None = None
    bounds: tuple[Bound, ...] = ()

    @property
    def family(self) -> str:
        return self.model.family

    @property
    def requires(self) -> tuple[str, ...]:
        return self.model.requires


_RELNAV_BOUNDS = (
    Bound("pos_rms_m", "crlb_pos_m", "single-frame CRLB, initial geometry"),
    Bound("att_rms_deg", "crlb_att_deg", "single-frame CRLB, initial geometry"),
    Bound("snapshot_pos_rms_m", "snapshot_crlb_pos_m_median", "CRLB of the same frames"),
    Bound("snapshot_att_rms_deg", "snapshot_crlb_att_deg_median", "CRLB of the same frames"),
)

ENTRIES: dict[str, EstimatorEntry] = {
    e.kind: e
    for e in (
        EstimatorEntry("ekf", models.FilterEkf, build.build_orbit, "mag-od-ekf.yaml"),
        EstimatorEntry("ukf", models.FilterUkf, build.build_orbit, "mag-od-ukf.yaml"),
        EstimatorEntry("serial", models.FilterSerial, build.build_attitude, "mag-gyro-serial.yaml"),
        EstimatorEntry("parallel", models.FilterParallel, build.build_attitude, "mag-gyro-parallel.yaml"),
        EstimatorEntry("multirate", models.FilterMultirate, build.build_attitude, "mag-gyro-multirate.yaml"),
        EstimatorEntry("parallel-ukf", models.FilterParallelUkf, build.build_attitude,
                       "mag-gyro-parallel-ukf.yaml"),
        EstimatorEntry("hybrid", models.FilterHybrid, build.build_attitude, "mag-gyro-hybrid.yaml"),
        EstimatorEntry("mag-attitude", models.FilterMagAttitude, build.build_attitude,
                       "mag-only-attitude.yaml"),
        EstimatorEntry("relnav-ekf", models.FilterRelNavEkf, build.build_relnav, "relnav-ekf.yaml",
                       build.relnav_crlb, _RELNAV_BOUNDS),
        EstimatorEntry("relnav-gsof", models.FilterRelNavGsof, build.build_relnav, "relnav-gsof.yaml",
                       build.relnav_crlb, _RELNAV_BOUNDS),
        EstimatorEntry("relnav-ukf", models.FilterRelNavUkf, build.build_relnav, "relnav-ukf.yaml",
                       build.relnav_crlb, _RELNAV_BOUNDS),
        EstimatorEntry("formation-standalone", models.FilterFormationStandalone,
                       build_formation.build_formation, "formation-standalone.yaml"),
        EstimatorEntry("formation-centralised", models.FilterFormationCentralised,
                       build_formation.build_formation, "formation-centralised.yaml"),
        EstimatorEntry("formation-federated", models.FilterFormationFederated,
                       build_formation.build_formation, "formation-federated.yaml"),
        EstimatorEntry("formation-two-step", models.FilterFormationTwoStep,
                       build_formation.build_formation, "formation-two-step.yaml"),
        EstimatorEntry("formation-chief-first", models.FilterFormationChiefFirst,
                       build_formation.build_formation, "formation-chief-first.yaml"),
        EstimatorEntry("formation-relative-only", models.FilterFormationRelativeOnly,
                       build_relonly.build_relative_only, "formation-relative-only.yaml"),
    )
}


def entry(kind: str) -> EstimatorEntry:
    """The registry entry of ``kind`` (a KeyError names the known kinds)."""
    try:
        return ENTRIES[kind]
    except KeyError:
        known = ", ".join(ENTRIES)
        raise KeyError(f"no estimator registered for filter.kind {kind!r}; known: {known}") from None


def build_estimator(s):
    """The campaign estimator of the scenario's ``filter.kind``."""
    return entry(s.filter.kind).build(s)


def bounds() -> dict[str, tuple[str, str]]:
    """metric → (sweep column, label) over every entry (for the sweep figures)."""
    return {b.metric: (b.column, b.label) for e in ENTRIES.values() for b in e.bounds}
