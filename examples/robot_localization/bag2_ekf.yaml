# robot_localization's regression test 2 (Clearpath Jackal, simulated, 61 s), fused as its own
# test fuses it: odometry vx, vy, vz and yaw rate; IMU roll, pitch, yaw, all three rates and
# ax, ay, az; 50 Hz output; the IMU is in base_link (no mounting transform).
#
#   vind replay examples/robot_localization/bag2_ekf.yaml \
#       ../shared/data/robot_localization/test2_jackal_imu_odom.bag --output out/bag2_ekf
#
# Noise: each message's own covariance, as robot_localization uses it. Some are exactly 0
# (the IMU's roll and pitch: a simulated sensor) and are raised to 1e-9.
version: 1
system: {name: jackal-bag2, description: robot_localization test2 with its own fusion set}

topology:
  sensors:
    odom:
      message: Twist3D
      consumers: {jackal: measurement}
    imu:
      message: imu
      consumers: {jackal: measurement}
    imu_orientation:
      message: Pose3D
      consumers: {jackal: measurement}
  filters:
    jackal: {}

parameters:
  sensors:
    odom:
      rate_hz: 50
      driver: {kind: replay, options: {topic: /jackal_velocity_controller/odom, part: twist}}
      mask: [vx, vy, vz, yaw_rate]
      use_message_covariance: true
    imu:
      rate_hz: 50
      driver: {kind: replay, options: {topic: /imu/data}}
      mask: [roll_rate, pitch_rate, yaw_rate, ax, ay, az]
      use_message_covariance: true
      remove_gravity: true
    imu_orientation:
      rate_hz: 50
      driver: {kind: replay, options: {topic: /imu/data, part: orientation}}
      mask: [roll, pitch, yaw]
      use_message_covariance: true
  filters:
    jackal:
      type: ekf
      motion_model: omni3d
      two_d: false
      frames: {world: odom, body: base_link}
      process_noise:
        diagonal: [0.03, 0.03, 0.4, 0.03, 0.03, 0.06, 0.025, 0.025, 0.05, 0.002, 0.002, 0.004,
                   0.01, 0.01, 0.01]
      initial_covariance: {scalar_identity: 1.0e-9}
      output_rate_hz: 50
      predict_to_now: true
      lag_window_s: 0.5
