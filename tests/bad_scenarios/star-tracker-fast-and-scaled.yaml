# a star tracker sampled faster than the simulation, with a scale-factor fault (no signal to scale)
# expect: 18 | sensors.star_tracker.rate_hz: sample rate above the simulation rate 1/step_s = 10 Hz (got 20.0)
# expect: 22 | faults.0.kind: a scale_factor fault does not apply to the star_tracker
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  orbits: 3
step_s: 0.1
orbit:
  kind: keplerian
  altitude_km: 700
  inc_deg: 98.19
sensors:
  magnetometer: {noise_nT: 100}
  gyro: {rate_hz: 10}
  star_tracker:
    noise_arcsec: 10
    rate_hz: 20
filter:
  kind: parallel
faults:
  - kind: scale_factor
    sensor: star_tracker
    factor: 1.1
