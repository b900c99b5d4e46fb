# Formation absolute orbit and attitude, Carlson's federated filter (M12): the geometry, sensors
# and seed of formation-centralised.yaml (paired trials).  Three local filters -- the chief's own
# sensors, the deputy's, the camera -- each over both absolute states, fused every step by a
# master with equal information-sharing factors and reset to their shares (fusion-reset); a
# local whose windowed NIS leaves its chi-square bound is isolated from the fusion.

name: formation-federated
description: >-
  500 km SSO, deputy 20 m behind the chief, both facing each other in LVLH; each satellite a
  100 nT magnetometer and a 0.15 deg/sqrt(h) gyro at 1 Hz; 4 beacons on a 1 m tetrahedron seen by
  a VISNAV-class camera (noise 1/2000 of a 90 deg FOV) at 1 Hz with a 0.5 m offset.
epoch: "2025-06-01T00:00:00Z"
duration:
  orbits: 2
step_s: 1.0                          # = the camera frame period (and the gyro and magnetometer period)

orbit:                               # the chief's orbit
  kind: keplerian
  altitude_km: 500.0
  inc_deg: 97.4
  raan_deg: 30.0

truth:
  gravity: {zonals: 4}
  magnetic: {model: igrf, degree: 13}
filter_model:
  gravity: {zonals: 2}
  magnetic: {model: igrf, degree: 10}

formation:
  range_m: 20.0                      # deputy trails the chief along-track
  chief:
    inertia_kg_m2: [0.20, 0.22, 0.18]
    attitude: {dispersion_deg: 2.0, control: facing}   # held facing the other satellite
    sensors:
      magnetometer: {noise_nT: 100.0, rate_hz: 1.0}
      gyro: {arw_deg_per_sqrt_h: 0.15, rrw_deg_per_h_per_sqrt_h: 1.0, initial_bias_deg_h: 5.0, rate_hz: 1.0}
  deputy:
    inertia_kg_m2: [0.05, 0.055, 0.02]
    attitude: {dispersion_deg: 2.0, control: facing}   # held facing the other satellite
    sensors:
      magnetometer: {noise_nT: 100.0, rate_hz: 1.0}
      gyro: {arw_deg_per_sqrt_h: 0.15, rrw_deg_per_h_per_sqrt_h: 1.0, initial_bias_deg_h: 5.0, rate_hz: 1.0}

vision:
  beacons: {count: 4, layout: tetrahedron, size_m: 1.0}
  camera:
    offset_m: [0.0, 0.3, 0.4]        # 0.5 m from the deputy's centre of mass
    boresight: [0.0, 0.0, 1.0]
    fov_deg: 90.0
    noise_fov_fraction: 5.0e-4       # 1/2000 of the field of view (~785 urad)
    rate_hz: 1.0

initial_error:                       # each satellite, 1 sigma per axis
  position_km: 10.0
  velocity_m_s: 10.0
  attitude_deg: 10.0

filter:
  kind: formation-federated          # formation-standalone | formation-centralised | formation-federated
  information_sharing: {chief: 0.3333333333333333, deputy: 0.3333333333333333, relative: 0.3333333333333334}
  reset: fusion-reset                # or none
  fusion_period_s: 1.0
  isolation: {window: 30, probability: 0.99999}   # per window: ~0.1 false alarms per local in 2 orbits
  process_noise:
    accel_m_s2_per_rthz: 1.0e-6

campaign:
  runs: 100
  seed: 13
  output_step_s: 20.0
  steady_state:
    last_orbits: 1.0
