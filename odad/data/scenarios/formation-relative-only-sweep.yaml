# Both magnetometers failed (M15, issue 11): the relative-only filter's absolute-position accuracy
# after 6 orbits vs separation, along-track, on the radial 2:1 ellipse and cross-track, beside the
# observability analysis (odad figures --only relonly; README "Both magnetometers failed").
# The scenario is formation-relative-only.yaml's (matched zonal gravity, 1 cm relative position
# in ECI every 10 s, 10 km / 10 m/s per axis per satellite), 10 trials per cell.
#   odad sweep scenarios/formation-relative-only-sweep.yaml --out results/relonly-sweep
name: formation-relative-only-sweep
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
  runs: 10
  seed: 13
  output_step_s: 100.0
  steady_state:
    last_orbits: 1.0

sweep:
  params:
    formation.range_m: [20, 100, 300, 1000, 3000, 10000, 30000]
    formation.separation: [along-track, radial, cross-track]
