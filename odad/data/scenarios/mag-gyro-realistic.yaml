# Orbit and attitude from a magnetometer and a gyro in a world that is not ideal: a calibrated
# magnetometer's and gyro's residual errors, a moderately disturbed magnetosphere, a crust, drag.
#
# The bundled mag-gyro-parallel.yaml from the steady figure's small initial errors, with what a
# real magnetometer, gyro and field add (none of it known to the filter, which estimates only a
# magnetometer bias beside orbit, attitude and gyro bias): the same calibration residuals and
# field as mag-od-realistic.yaml, a gyro with scale-factor and misalignment errors, NRLMSIS
# drag on the truth orbit and a residual magnetic dipole torquing the truth attitude.  See the README section "A world that is not ideal".  The bias states
# run on the numpy path, so this file steps at 1 s with the gyro at 1 Hz (as mag-coupling-dv.yaml).

name: mag-gyro-realistic
description: >-
  700 km sun-synchronous orbit, nadir-pointing 3U-class spacecraft; parallel magnetometer + gyro
  MEKF with magnetometer-bias states against calibration residuals of the magnetometer and gyro,
  the ring current at Dst = -50 nT, a random crust and NRLMSIS drag.
epoch: "2025-06-01T00:00:00Z"
duration:
  orbits: 6
step_s: 1.0                          # the gyro rate: 1 s steps keep the numpy path affordable

orbit:
  kind: keplerian
  altitude_km: 700.0
  ecc: 0.001
  inc_deg: 98.19
  raan_deg: 30.0
  argp_deg: 0.0
  ta_deg: 0.0

truth:
  gravity: {zonals: 4}
  magnetic: {model: igrf, degree: 13}
  external_field:
    dst_nT: -50                      # ring current (Langel & Estes 1985): ~52 nT RMS at 700 km
  crustal_field: {}                  # random crust per trial from degree 14: ~2.1 nT RMS at 700 km
  drag: {kind: msis, cd: 2.2, area_m2: 0.03, mass_kg: 4.0, f107_sfu: 150, f107a_sfu: 150, ap: 15}
filter_model:
  gravity: {zonals: 2}
  magnetic: {model: igrf, degree: 10}

spacecraft:
  inertia_kg_m2: [0.055, 0.060, 0.020]
  initial_attitude:
    kind: nadir
    dispersion_deg: 5.0
    rate_dispersion_deg_s: 0.05
  residual_dipole_A_m2: [0.02, -0.01, 0.05]   # truth only: the torque m x B (the gyro sees its effect)

sensors:
  magnetometer:
    noise_nT: 100.0
    bias_nT: [100.0, -100.0, 100.0]  # constant electronic bias [nT], body axes
    rate_hz: 1.0
    calibration:                     # truth only: z = Q[(I + S) M (B + b_res) + bias + drift + noise]
      scale_factor_ppm: [1000.0, -800.0, 500.0]
      misalignment_mrad: [1.0, -1.0, 0.5]
      non_orthogonality_mrad: [0.5, 0.3, -0.4]
      residual_field_nT: [50.0, 30.0, -40.0]
      drift: {sigma_nT: 30.0, time_constant_s: 3000.0}
      resolution_nT: 10.0
  gyro:
    arw_deg_per_sqrt_h: 0.15
    rrw_deg_per_h_per_sqrt_h: 1.0
    initial_bias_deg_h: 5.0
    rate_hz: 1.0                     # 1 Hz (the bundled family: 10 Hz at 0.1 s steps)
    calibration:                     # truth only: w = (I + S) M w_true + bias + noise
      scale_factor_ppm: [1000.0, -500.0, 300.0]
      misalignment_mrad: [1.0, -0.5, 0.5]

initial_error:                       # the steady figure's small errors
  position_km: 20.0
  velocity_m_s: 20.0
  attitude_deg: 10.0

filter:
  kind: parallel
  mag_bias: {sigma_nT: 300.0, random_walk_nT_per_rts: 0.5}   # three bias states, body axes
  process_noise:
    accel_m_s2_per_rthz: 1.0e-6

campaign:
  runs: 16
  seed: 7
  output_step_s: 30.0
  steady_state:
    last_orbits: 2.0
