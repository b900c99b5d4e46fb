# chief-first without the camera: the deputy comes from the chief through the lines of sight
# expect: 3 | vision: filter kind 'formation-chief-first' needs a vision block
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
  chief:
    sensors:
      magnetometer: {noise_nT: 100}
      gyro: {rate_hz: 1}
  deputy:
    sensors:
      magnetometer: {noise_nT: 100}
      gyro: {rate_hz: 1}
filter:
  kind: formation-chief-first
faults:
  - {kind: failure, sensor: deputy.magnetometer, start_s: 0}
campaign:
  steady_state: {from_s: 300}
