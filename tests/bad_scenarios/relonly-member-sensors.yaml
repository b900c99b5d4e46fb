# formation-relative-only uses no satellite sensor (both magnetometers failed)
# expect: 16 | formation.chief.sensors: filter kind 'formation-relative-only' uses no satellite sensor
name: bad-case
epoch: "2025-06-01T00:00:00Z"
duration:
  seconds: 600
step_s: 10.0
orbit:
  kind: keplerian
  altitude_km: 500
  inc_deg: 97.4
formation:
  range_m: 20
  relative_position: {noise_m: 0.01, rate_hz: 0.1}
  chief:
    sensors:
      gyro: {rate_hz: 0.1}
vision:
  beacons: {count: 4}
  camera: {noise_urad: 100, rate_hz: 0.1}
filter:
  kind: formation-relative-only
campaign:
  steady_state: {from_s: 300}
