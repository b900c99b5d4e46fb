# an unknown beacon layout
# expect: 14 | vision.beacons.layout: must be one of 'ring', 'cross', 'tetrahedron' or 'random' (got 'hexagon')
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
vision:
  beacons: {count: 4, layout: hexagon}
  camera: {noise_urad: 100}
filter:
  kind: relnav-ekf
campaign:
  steady_state: {from_s: 300}
