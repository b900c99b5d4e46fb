# the spherical simplex's central weight must lie in [0, 1)
# expect: 27 | filter.w0: must be < 1 (got 1.0)
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  seconds: 600
orbit:
  kind: keplerian
  altitude_km: 500
  inc_deg: 97.4
formation:
  range_m: 20
  chief:
    sensors:
      magnetometer: {noise_nT: 100}
      gyro: {rate_hz: 1}
  deputy:
    sensors:
      magnetometer: {noise_nT: 100}
      gyro: {rate_hz: 1}
vision:
  beacons: {count: 4}
  camera: {noise_urad: 100}
filter:
  kind: formation-chief-first
  sigma_points: spherical-simplex
  w0: 1.0
campaign:
  steady_state: {from_s: 300}
