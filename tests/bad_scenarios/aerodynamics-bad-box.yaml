# an aerodynamic box with a negative drag coefficient
# expect: 16 | spacecraft.aerodynamics.cd: must be > 0 (got -1)
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  seconds: 600
step_s: 0.1
orbit:
  kind: keplerian
  altitude_km: 400
  inc_deg: 51.6
sensors:
  magnetometer: {rate_hz: 1.0}
  gyro: {rate_hz: 10.0}
spacecraft:
  aerodynamics: {size_m: [0.1, 0.1, 0.3], cd: -1}
filter:
  kind: parallel
campaign:
  runs: 2
