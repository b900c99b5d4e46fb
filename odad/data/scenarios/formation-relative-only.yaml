# Both magnetometers failed (M15, issue 11): the two satellites' absolute orbits from the
# relative position alone.  The bundled formation's orbit and 20 m along-track separation; the
# relative position in ECI (attitude taken as known, Psiaki 1998) from a relative-position
# sensor of 1 cm per axis every 10 s (the camera's single-frame accuracy at 20 m; the camera
# itself is not used: its range accuracy falls as range^2 / beacon baseline).  No attitude is
# estimated: the gyros alone do not observe it.  What the observability analysis says
# (odad/report/figures/relonly.py): along-track, the data of one orbit improve on the 10 km /
# 10 m/s prior in every direction only beyond ~400 m; so at 20 m the absolute orbits stay near
# their prior, at 10 km they converge.
#   odad run scenarios/formation-relative-only.yaml --runs 20 --out results/relonly-20m
#   odad run scenarios/formation-relative-only.yaml --set formation.range_m=10000 --out results/relonly-10km
#   odad observability scenarios/formation-relative-only.yaml --window-s 5677
#   odad sweep scenarios/formation-relative-only-sweep.yaml --out results/relonly-sweep

name: formation-relative-only
description: >-
  500 km SSO, deputy 20 m behind the chief, both magnetometers failed: an EKF over both absolute
  orbits (12 states) from the ECI relative position (1 cm, 0.1 Hz) alone, from 10 km / 10 m/s
  per axis per satellite.
epoch: "2025-06-01T00:00:00Z"
duration:
  orbits: 6
step_s: 10.0                         # = the relative-position period (and the camera frame period)

orbit:                               # the chief's orbit
  kind: keplerian
  altitude_km: 500.0
  inc_deg: 97.4
  raan_deg: 30.0

truth:
  gravity: {zonals: 4}
  magnetic: {model: igrf, degree: 13}
filter_model:
  gravity: {zonals: 4}                # the truth's zonal gravity: what remains is the sensor noise and the initial error
  magnetic: {model: igrf, degree: 10}

formation:
  range_m: 20.0
  separation: along-track            # along-track | radial | cross-track
  relative_position: {noise_m: 0.01, rate_hz: 0.1}
  chief:
    inertia_kg_m2: [0.20, 0.22, 0.18]
    attitude: {dispersion_deg: 2.0, control: facing}
  deputy:
    inertia_kg_m2: [0.05, 0.055, 0.02]
    attitude: {dispersion_deg: 2.0, control: facing}

vision:                              # simulated with the truth, not used by this filter
  beacons: {count: 4, layout: tetrahedron, size_m: 1.0}
  camera:
    offset_m: [0.0, 0.3, 0.4]
    boresight: [0.0, 0.0, 1.0]
    fov_deg: 90.0
    noise_fov_fraction: 5.0e-4
    rate_hz: 0.1

initial_error:                       # each satellite, 1 sigma per axis
  position_km: 10.0
  velocity_m_s: 10.0

filter:
  kind: formation-relative-only
  process_noise:
    accel_m_s2_per_rthz: 1.0e-6      # common to both satellites (the absolute model error)
  differential_accel_m_s2_per_rthz: 1.0e-9

campaign:
  runs: 20
  seed: 13
  output_step_s: 100.0
  steady_state:
    last_orbits: 1.0
