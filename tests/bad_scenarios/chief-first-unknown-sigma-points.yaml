# an unknown sigma-point set for the chief-first deputy filter
# expect: 26 | filter.sigma_points: must be one of 'symmetric' or 'spherical-simplex' (got 'simplex')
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
  sigma_points: simplex
campaign:
  steady_state: {from_s: 300}
