# Xsens driving the EKF, fused with the Hexamite's raw ranges: each range to a ceiling receiver
# is one measurement update (no trilateration in the sensor node). Live under `vind run` the
# Hexamite's node publishes `Range` messages; `vind replay` fuses the same ranges.
# Beacon ids are the receivers' indices in the simulated set-up (vind.sim.LAB_RECEIVERS_M).
extends: base.yaml
system: {name: pioneer-xsens-ranges}
topology:
  sensors:
    xsens: {consumers: {ekf: input}}
    hexamite_ranges:
      message: Range
      consumers: {ekf: measurement}
parameters:
  sensors:
    hexamite_ranges:
      rate_hz: 10
      driver: {kind: sim, options: {preset: hexamite_hx19r, sensor: hexamite}}
      noise: {std: [0.015]}                     # one range (m)
      extrinsic: {translation: [-0.05, 0.0, 0.45]}  # the emitter
      time_offset_s: -0.030
      timeout_s: 1.0
      mahalanobis_threshold: 16.0
      producer_options:
        beacons:
          0: [-4.0, -3.0, 2.8]
          1: [4.0, -3.0, 2.8]
          2: [4.0, 3.0, 2.8]
          3: [-4.0, 3.0, 2.8]
  filters:
    ekf:
      # Not the paper's Table 1 (1e-2 on every state): ranges constrain position alone, so with
      # that much noise on heading and gyro bias the bias state wanders once the robot turns and
      # heading goes with it (1.8 rad RMS over the 90 s run) while the ranges hold the position.
      # Here heading and the biases get noise near the Xsens's own and the velocities a little
      # room above its accelerometer's (tuned on seed 0; seeds 1-3 give the same figures).
      process_noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-6, 1.0e-5, 1.0e-5, 1.0e-8]}
