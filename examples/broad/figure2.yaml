# The design's Figure 2 system on real data: a BROAD trial's IMU (gyro + accelerometer), whose
# attitude Vind's attitude filter produces in the IMU's own sensor node (producer: attitude), fused
# by a 3D EKF together with the gyro's rates. Scored against the trial's optical reference in
# docs/results.md ("Attitude (BROAD)"):
#
#   vind replay examples/broad/figure2.yaml ../shared/data/broad/10_undisturbed_slow_translation_A.hdf5 -o out
#
# The recording's streams (vind.interop.broad): imu#gyro, imu#accel, optitrack#pose. The
# magnetometer has no Vind message kind, so the producer is 6D: it gives roll and pitch (its
# default components); the heading is the EKF's integral of the gyro.
version: 1
system: {name: broad-figure2}

topology:
  sensors:
    imu_attitude: {message: Pose3D, producer: attitude, consumers: {ekf: measurement}}
    imu_gyro: {message: Twist3D, consumers: {ekf: measurement}}
  filters:
    ekf: {}

parameters:
  sensors:
    imu_attitude:
      rate_hz: 100
      driver: {kind: replay, options: {topic: imu}}
      use_message_covariance: true
      timeout_s: 0.5
      producer_options:
        gyro_noise_density: 4.0e-4   # BROAD's IMU at rest: ~0.007 rad/s per sample at 285.7 Hz
    imu_gyro:
      rate_hz: 285.714
      driver: {kind: replay, options: {topic: imu, part: gyro}}
      mask: [roll_rate, pitch_rate, yaw_rate]
      noise: {std: [0.01, 0.01, 0.01]}
      timeout_s: 0.5
  filters:
    ekf:
      type: ekf
      motion_model: omni3d
      two_d: false
      frames: {world: enu, body: imu}
      process_noise:
        diagonal: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 10.0, 10.0, 10.0,
                   0.01, 0.01, 0.01]
      initial_covariance: {diagonal: [1.0e-4, 1.0e-4, 1.0e-4, 0.1, 0.1, 1.0e-4, 1.0e-4, 1.0e-4,
                                      1.0e-4, 1.0, 1.0, 1.0, 1.0e-4, 1.0e-4, 1.0e-4]}
      output_rate_hz: 100
      lag_window_s: 0.2
