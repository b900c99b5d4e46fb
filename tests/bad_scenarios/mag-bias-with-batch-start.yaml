# the batch start fits |B| without the magnetometer bias: not with bias states
# expect: 17 | filter.mag_bias: magnetometer-bias states cannot be combined with the batch start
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
  kind: serial
  mag_bias: {sigma_nT: 300}
  batch_init: {window_orbits: 0.5}
campaign:
  steady_state: {from_s: 300}
