# A robot_localization-style 3D set-up (Clearpath Husky outdoors): two 15-state EKFs with the
# omnidirectional model, as in robot_localization's dual-EKF example.
#   ekf_odom  continuous odometry: wheel odometry + IMU + visual odometry (differential)
#   ekf_map   global: the same plus GNSS converted to the local frame
# Covariance order is ROS order: x y z roll pitch yaw (and vx ... for twists).
version: 1
system: {name: husky, description: dual EKF as in robot_localization}

topology:
  sensors:
    wheel_odom:
      message: Twist3D
      consumers: {ekf_odom: measurement, ekf_map: measurement}
    imu:
      message: imu
      consumers: {ekf_odom: measurement, ekf_map: measurement}
    vo:
      message: Pose3D
      consumers: {ekf_odom: measurement}
    gps:
      message: Pose3D
      producer: gnss
      consumers: {ekf_map: measurement}
  filters:
    ekf_odom: {}
    ekf_map: {}

parameters:
  sensors:
    wheel_odom:
      rate_hz: 50
      driver: {kind: replay, options: {file: husky.bag, topic: /husky_velocity_controller/odom}}
      mask: [vx, vy, vz, yaw_rate]          # odom0_config: vx vy vz vyaw
      noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-6, 1.0e-3]}
    imu:
      rate_hz: 200
      driver: {kind: replay, options: {file: husky.bag, topic: /imu/data}}
      noise: {diagonal: [4.0e-8, 4.0e-8, 4.0e-8, 1.0e-4, 1.0e-4, 1.0e-4]}   # gyro, then accel
      extrinsic:
        translation: [0.19, 0.0, 0.149]
        rotation_wxyz: [0.0, 1.0, 0.0, 0.0]  # mounted upside down
      remove_gravity: true                   # imu0_remove_gravitational_acceleration
      mahalanobis_threshold: 16.81           # chi-square, 6 dof, 99 %
    vo:
      rate_hz: 30
      driver: {kind: replay, options: {file: husky.bag, topic: /stereo/odometry}}
      differential: true
      noise:
        covariance:
          - [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
          - [0.0, 0.01, 0.0, 0.0, 0.0, 0.0]
          - [0.0, 0.0, 0.04, 0.0, 0.0, 0.0]
          - [0.0, 0.0, 0.0, 0.002, 0.0, 0.0]
          - [0.0, 0.0, 0.0, 0.0, 0.002, 0.0]
          - [0.0, 0.0, 0.0, 0.0, 0.0, 0.005]
    gps:
      rate_hz: 5
      driver: {kind: replay, options: {file: husky.bag, topic: /navsat/fix}}
      noise: {std: [1.5, 1.5, 3.0]}          # x y z: the mask defaults to the position
      extrinsic: {translation: [0.0, 0.0, 0.8]}
      time_offset_s: -0.05
      producer_options: {datum: [49.8728, 8.6512, 144.0]}
  filters:
    ekf_odom:
      type: ekf
      motion_model: omni3d
      frames: {world: odom, body: base_link}
      process_noise:
        diagonal: [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
                   0.01, 0.01, 0.015]
      initial_covariance: {scalar_identity: 1.0e-9}
      output_rate_hz: 30
      predict_to_now: true
      lag_window_s: 0.5
    ekf_map:
      type: ekf
      motion_model: omni3d
      frames: {world: map, body: base_link}
      process_noise:
        diagonal: [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
                   0.01, 0.01, 0.015]
      initial_covariance: {scalar_identity: 1.0e-9}
      output_rate_hz: 30
      predict_to_now: true
