# the relative-position sensor on a filter that does not use it
# expect: 14 | formation.relative_position: only formation-relative-only uses the relative-position sensor
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  seconds: 600
step_s: 10.0
orbit:
  kind: keplerian
  altitude_km: 500
  inc_deg: 97.4
formation:
  range_m: 20
  relative_position: {noise_m: 0.01, rate_hz: 0.1}
vision:
  beacons: {count: 4}
  camera: {noise_urad: 100, rate_hz: 0.1}
filter:
  kind: relnav-ekf
campaign:
  steady_state: {from_s: 300}
