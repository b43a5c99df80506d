# robot_localization's regression test 2 (Clearpath Jackal, simulated, 61 s), fused as its own
# test fuses it: odometry vx, vy, vz and yaw rate; IMU roll, pitch, yaw, all three rates and
# ax, ay, az; 50 Hz output; the IMU is in base_link (no mounting transform).
#
#   vind replay examples/robot_localization/bag2_ekf.yaml \
#       ../shared/data/robot_localization/test2_jackal_imu_odom.bag --output out/bag2_ekf
#
# Noise: the variances the bag's messages carry, except the IMU's roll and pitch, whose
# variances in the bag are exactly 0 (a simulated sensor): 1e-6 rad² is used for them.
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
      noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 3.0e-2]}
    imu:
      rate_hz: 50
      driver: {kind: replay, options: {topic: /imu/data}}
      mask: [roll_rate, pitch_rate, yaw_rate, ax, ay, az]
      noise: {diagonal: [2.5e-5, 2.5e-5, 2.5e-5, 2.5e-5, 2.5e-5, 2.5e-5]}
      remove_gravity: true
    imu_orientation:
      rate_hz: 50
      driver: {kind: replay, options: {topic: /imu/data, part: orientation}}
      mask: [roll, pitch, yaw]
      noise: {diagonal: [1.0e-6, 1.0e-6, 2.5e-5]}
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
