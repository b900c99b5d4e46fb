# a formation given both as range_m and as an explicit Hill state
# expect: 11 | formation: give exactly one of 'range_m' or 'deputy.hill' (got both)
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
  deputy:
    hill: {position_m: [0, -20, 0]}
vision:
  beacons: {count: 4}
  camera: {noise_urad: 100}
filter:
  kind: relnav-ukf
campaign:
  steady_state: {from_s: 300}
