# Pioneer 3-DX, the base description of the robot (no deployment details: everything on
# localhost). Three sensors, two filters:
#   xsens   an IMU (two streams: xsens/gyro and xsens/accel) driving the prediction of ekf_imu
#   wheels  wheel odometry (body velocities), a measurement for both filters
#   uwb     UWB ranges to four anchors, trilaterated into a 2D position in the sensor node
# The drivers simulate the Pioneer of vind.sim's calibration_imu_odom_beacon scenario.
# deployment_lab.yaml extends this file, places the nodes on the lab's machines and replaces
# the simulated drivers by the real devices'.
version: 1
system:
  name: pioneer
  description: Pioneer 3-DX with wheel odometry, an Xsens MTi IMU and UWB ranging

# ---- part one: topology --------------------------------------------------------------------
topology:
  sensors:
    xsens:
      message: imu
      consumers: {ekf_imu: input}
    wheels:
      message: Twist2D
      node: base_driver              # the motor controller's process publishes the odometry
      consumers: {ekf_imu: measurement, ukf_odom: measurement}
    uwb:
      message: Pose2D
      producer: trilateration
      consumers: {ekf_imu: measurement, ukf_odom: measurement}
  filters:
    ekf_imu: {}
    ukf_odom: {topic: odom_estimate}

# ---- part two: parameters ------------------------------------------------------------------
parameters:
  sensors:
    xsens:
      rate_hz: 100
      driver: {kind: sim, options: {scenario: calibration_imu_odom_beacon, sensor: imu}}
      mask: [yaw_rate, ax, ay]       # a planar model uses the yaw rate and the planar accels
      imu:                           # MTi-3 datasheet values
        gyro_noise_density: 1.7e-4   # rad/s/√Hz
        accel_noise_density: 2.0e-3  # m/s²/√Hz
        gyro_random_walk: 1.0e-5
        accel_random_walk: 1.0e-4
      extrinsic:
        translation: [0.10, 0.0, 0.25]
        rotation_euler_zyx_deg: [90.0, 0.0, 0.0]   # mounted turned by 90° about z
    wheels:
      rate_hz: 50
      driver: {kind: sim, options: {scenario: calibration_imu_odom_beacon, sensor: odom}}
      mask: [vx, yaw_rate]           # no lateral slip measured
      noise: {std: [0.02, 0.05]}     # m/s, rad/s
      time_offset_s: -0.005
      timeout_s: 0.5
    uwb:
      rate_hz: 10
      driver: {kind: sim, options: {scenario: calibration_imu_odom_beacon, sensor: hexamite}}
      noise: {std: [0.10, 0.10]}     # x, y (m): the mask defaults to the position
      mahalanobis_threshold: 9.21    # chi-square, 2 dof, 99 %
      extrinsic: {translation: [0.0, 0.0, 0.45]}
      producer_options:
        beacons:
          a0: [0.0, 0.0, 2.5]
          a1: [8.0, 0.0, 2.5]
          a2: [8.0, 6.0, 2.5]
          a3: [0.0, 6.0, 2.5]
  filters:
    ekf_imu:
      type: ekf
      motion_model: planar_imu       # x y vx vy yaw b_accx b_accy b_r
      process_noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-4, 1.0e-5, 1.0e-5, 1.0e-6]}
      initial_covariance: {diagonal: [1.0, 1.0, 0.1, 0.1, 0.5, 0.01, 0.01, 0.001]}
      output_rate_hz: 50
      frames: {world: odom, body: base_link}
    ukf_odom:
      type: ukf
      motion_model: unicycle2d       # x y yaw v yaw_rate
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 0.1, 0.1]}
      initial_state: {x: 1.0, y: 2.0}
      initial_covariance: {scalar_identity: 0.5}
      ukf: {alpha: 1.0e-3, beta: 2.0, kappa: 0.0}
