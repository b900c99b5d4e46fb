# a relative-navigation filter without the vision block
# expect: 3 | vision: filter kind 'relnav-ekf' needs a vision block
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
filter:
  kind: relnav-ekf
campaign:
  steady_state: {from_s: 300}
