# the USQUE has no magnetometer-bias states (the parallel MEKF does)
# expect: 17 | filter.mag_bias: unknown field for kind 'parallel-ukf'
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  seconds: 600
step_s: 0.1
orbit:
  kind: keplerian
  altitude_km: 700
  inc_deg: 98.19
sensors:
  magnetometer: {rate_hz: 1.0}
  gyro: {rate_hz: 10.0}
filter:
  kind: parallel-ukf
  mag_bias: {sigma_nT: 300}
campaign:
  steady_state: {from_s: 300}
