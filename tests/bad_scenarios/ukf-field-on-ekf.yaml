# a UKF parameter given to an EKF
# expect: 16 | filter.alpha: unknown field for kind 'ekf'; only kind 'ukf' or kind 'parallel-ukf' or kind 'relnav-ukf' or kind 'formation-chief-first' has it
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  orbits: 3
orbit:
  kind: keplerian
  altitude_km: 700
  inc_deg: 98.19
sensors:
  magnetometer:
    noise_nT: 100
filter:
  kind: ekf
  alpha: 0.5
