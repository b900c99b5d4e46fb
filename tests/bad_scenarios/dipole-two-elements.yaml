# a body-axes residual dipole with two components
# expect: 17 | spacecraft.residual_dipole_A_m2: must be a list of 3 numbers (got [0.1, 0.2])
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
spacecraft:
  inertia_kg_m2: [0.055, 0.060, 0.020]
  residual_dipole_A_m2: [0.1, 0.2]
filter:
  kind: parallel
campaign:
  steady_state: {from_s: 300}
