# a separation geometry beside an explicit deputy.hill state
# expect: 13 | formation.separation: applies to range_m only; deputy.hill gives the state itself (got 'radial')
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
  separation: radial
  deputy:
    hill: {position_m: [0, -20, 0]}

vision:
  beacons: {count: 4}
  camera: {noise_urad: 100, rate_hz: 0.1}
filter:
  kind: relnav-ekf
campaign:
  steady_state: {from_s: 300}
