# the camera must run at the simulation rate (one filter step per frame)
# expect: 17 | vision.camera.rate_hz: must equal the simulation rate 1/step_s = 1 Hz (the relative filter steps once per frame) (got 2.0)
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
  beacons: {count: 4}
  camera:
    noise_urad: 100
    rate_hz: 2
filter:
  kind: relnav-gsof
campaign:
  steady_state: {from_s: 300}
