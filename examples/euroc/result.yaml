# Calibration by vind calibrate.
#   configuration: examples/euroc/calibration.yaml
#   recording:     ../shared/data/euroc_v2_03 (data used: 0.00 … 116.85 s from the reference's first sample, 116.8 s)
#   reference:     imu0 (the body frame is its frame, the reference clock its clock)
#   knot spacing:  0.05 s, chosen by cross-validation among 0.2, 0.1, 0.05, 0.025 s
#   objective:     7151.21 -> 3929.23 (17 iterations, 140.1 s)
#   gravity:       [-0.0713, -0.0718, -9.8061] m/s² in the world frame (tilt std [0.00059, 0.00059] rad)
# Extend this file from a filter configuration (extends: [...]) or merge it: the values
# are parameters.sensors.<name>.extrinsic and time_offset_s. Standard deviations (1σ, from
# the residuals: the sandwich covariance with each sensor's noise scaled by its
# whitened residuals and their autocorrelation; the Fisher σ are in the .json file),
# biases and residuals are comments: the filter configuration has no fields for them.
# Everything is also in the .json file beside this one.
# warnings: none
parameters:
  sensors:
    imu0:
      # the reference: extrinsic and clock fixed (they define the body frame)
      # gyro bias [rad/s]: [-0.0016667, 0.024876, 0.080274] ± [0.00033, 0.00057, 0.00056]
      # residuals (gyro, before -> after):
      #   whitened RMS 34.2, RMS [0.0432, 0.103, 0.0881] (rad/s)
      #   whitened RMS 19.3, RMS [0.0325, 0.058, 0.0446] (rad/s), 23326 samples
      # accel bias [m/s²]: [-0.0083877, 0.13536, 0.055579] ± [0.0087, 0.014, 0.013]
      # residuals (accel, before -> after):
      #   whitened RMS 34.8, RMS [1.32, 0.653, 0.853] (m/s²)
      #   whitened RMS 30.5, RMS [1.15, 0.591, 0.754] (m/s²), 23326 samples
      extrinsic:
        translation: [0.0, 0.0, 0.0]  # ± [0, 0, 0] m (fixed)
        rotation_wxyz: [1.0, 0.0, 0.0, 0.0]  # ± [0, 0, 0] deg about the sensor's x, y, z (fixed)
      time_offset_s: 0.0  # ± 0 s (fixed)
    vicon0:
      # residuals (pose3d, before -> after):
      #   whitened RMS 1.62, RMS [0.000368, 0.000383, 0.000669, 0.00389, 0.00517, 0.00197] (m, rad)
      #   whitened RMS 1.66, RMS [0.000679, 0.000793, 0.000862, 0.00283, 0.0055, 0.00257] (m, rad), 11664 samples
      extrinsic:
        translation: [0.0789079995, -0.0224151286, -0.117067546]  # ± [0.0016, 0.0043, 0.0023] m
        rotation_wxyz: [0.00212280697, 0.806586647, 0.011436484, 0.591001422]  # ± [0.075, 0.076, 0.15] deg about the sensor's x, y, z
      time_offset_s: 0.199892098  # ± 0.00039 s
