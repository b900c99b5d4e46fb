# two ways of giving the camera noise
# expect: 15 | vision.camera: give exactly one of 'noise_urad', 'noise_arcsec' or 'noise_fov_fraction' (got 'noise_urad', 'noise_arcsec')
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
  beacons: {count: 4, layout: ring}
  camera:
    noise_urad: 100
    noise_arcsec: 20
filter:
  kind: relnav-ekf
campaign:
  steady_state: {from_s: 300}
