# robot_localization's regression test 1 (Clearpath Husky outdoors, 395 s), fused as its own
# test fuses it: odometry vx, vy, vz; IMU roll, pitch, yaw, roll rate, pitch rate and
# ax, ay, az with gravity removed; 3D (not two_d); 30 Hz output.
#
#   vind replay examples/robot_localization/bag1_ekf.yaml \
#       ../shared/data/robot_localization/test1_husky_gps_imu_odom.bag --output out/bag1_ekf
#
# The IMU is mounted rotated: base_link -> imu_link is translation (0, -0.3, 0.52) m, then
# yaw -90°, pitch 0, roll +90° (the robot's static transform, x y z yaw pitch roll).
# Noise: each message's own covariance, as robot_localization uses it.
version: 1
system: {name: husky-bag1, description: robot_localization test1 with its own fusion set}

topology:
  sensors:
    odom:
      message: Twist3D
      consumers: {husky: measurement}
    imu:
      message: imu
      consumers: {husky: measurement}
    imu_orientation:
      message: Pose3D
      consumers: {husky: measurement}
  filters:
    husky: {}

parameters:
  sensors:
    odom:
      rate_hz: 10
      driver: {kind: replay, options: {topic: /husky_velocity_controller/odom, part: twist}}
      mask: [vx, vy, vz]
      use_message_covariance: true
    imu:
      rate_hz: 30
      driver: {kind: replay, options: {topic: /imu/data}}
      mask: [roll_rate, pitch_rate, ax, ay, az]
      use_message_covariance: true
      extrinsic: &imu_mount
        translation: [0.0, -0.3, 0.52]
        rotation_euler_zyx_deg: [-90.0, 0.0, 90.0]
      remove_gravity: true
    imu_orientation:
      rate_hz: 30
      driver: {kind: replay, options: {topic: /imu/data, part: orientation}}
      mask: [roll, pitch, yaw]
      use_message_covariance: true
      extrinsic: *imu_mount
  filters:
    husky:
      type: ekf
      motion_model: omni3d
      two_d: false
      frames: {world: odom, body: base_link}
      process_noise:
        diagonal: [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
                   0.01, 0.01, 0.015]
      initial_covariance: {scalar_identity: 1.0e-9}
      output_rate_hz: 30
      predict_to_now: true
      lag_window_s: 0.5
