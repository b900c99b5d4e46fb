# The deputy's magnetometer fails (M14): the geometry, sensors and seed of
# formation-centralised.yaml (paired trials) with the deputy's magnetometer failed from t = 0.
# The chief first, from its own magnetometer and gyro (the standalone parallel filter); then the
# deputy's position, velocity, attitude and gyro bias from the chief's estimate with its
# covariance (the chief's errors as consider states) and the camera's lines of sight, in an
# unscented filter on the chosen sigma-point set.  Healthy reference: formation-centralised.yaml.
# Compare:  odad run scenarios/formation-chief-first.yaml --runs 20 --out results/fcf
#           odad run scenarios/formation-chief-first.yaml --runs 20 --out results/fcf-simplex \
#               --set filter.sigma_points=spherical-simplex
#           odad run scenarios/formation-centralised.yaml --runs 20 --out results/fc

name: formation-chief-first
description: >-
  500 km SSO, deputy 20 m behind the chief, both facing each other in LVLH; each satellite a
  100 nT magnetometer and a 0.15 deg/sqrt(h) gyro at 1 Hz; 4 beacons on a 1 m tetrahedron seen by
  a VISNAV-class camera (noise 1/2000 of a 90 deg FOV) at 1 Hz with a 0.5 m offset; the deputy's
  magnetometer failed from t = 0.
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

faults:
  - {kind: failure, sensor: deputy.magnetometer, start_s: 0.0}

filter:
  kind: formation-chief-first
  sigma_points: symmetric            # symmetric (2n+1 points) | spherical-simplex (n+2), n = 24
  process_noise:
    accel_m_s2_per_rthz: 1.0e-6

campaign:
  runs: 100
  seed: 13
  output_step_s: 20.0
  steady_state:
    last_orbits: 1.0
