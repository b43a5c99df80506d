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
      # that much noise on heading and gyro bias the heading wanders off once the robot turns
      # (the bias state runs to -0.1 rad/s) and only the ranges hold the position. Heading and
      # the biases get noise near the Xsens's own; the velocities keep room for the tilt that
      # the planar model leaves in the accelerometer's x, y.
      process_noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-4, 1.0e-5, 1.0e-5, 1.0e-7]}
