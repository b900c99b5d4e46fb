# a Gauss-Markov time constant must be positive
# expect: 17 | filter.mag_bias.time_constant_s: must be > 0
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
  kind: parallel
  mag_bias: {sigma_nT: 300, time_constant_s: 0}
campaign:
  steady_state: {from_s: 300}
