# EuRoC MAV V2_03_difficult: the Vicon marker body (vicon0) against the IMU (imu0).
#
#   vind calibrate examples/euroc/calibration.yaml ../shared/data/euroc_v2_03 \
#       --output result.yaml --report report/
#
# The IMU is the reference: the body frame is the IMU frame and the reference clock is the
# IMU's. Estimated: the marker body's pose in the IMU frame (rotation and lever arm), the
# offset between the Vicon and IMU clocks, the gyro and accelerometer biases and gravity's
# direction in the Vicon frame. The whole 117 s is used (about 10-20 s of computation).
version: 1
reference: imu0

sensors:
  imu0:
    modality: imu                       # streams imu0#gyro and imu0#accel
    noise: {sensor_yaml: imu0/sensor.yaml}   # white-noise densities, beside the data
    estimate: [bias]                    # the reference's frame and clock are fixed

  vicon0:
    modality: pose3d                    # stream vicon0#pose
    # The files give no covariance: 1 mm per axis, 0.1° (0.00175 rad) per rotation axis.
    noise: {std: [0.001, 0.001, 0.001, 0.00175, 0.00175, 0.00175]}
    estimate: [rotation, translation, time_offset]
    initial:
      # The clocks may differ by far more than a sample period: search the offset by
      # cross-correlating angular-rate magnitudes within 0 ± 2 s (the rotation then comes
      # from the rates, the lever arm starts at zero).
      time_offset_s: 0.0
      time_offset_search_s: 2.0

options:
  knot_spacings_s: [0.2, 0.1, 0.05, 0.025]   # cross-validation picks one, coarse to fine
  spline_order: 4

report:
  window_s: [40.0, 44.0]                # raw_vs_calibrated.png: 4 s of fast motion
