# EuRoC V2_03_difficult: an imu3d error-state EKF driven by the IMU (imu0, input) and corrected
# by the Vicon pose of the marker body (vicon0, measurement), with the extrinsic and the clock
# offset that vind calibrate found (result.yaml, beside this file):
#
#   vind calibrate examples/euroc/calibration.yaml ../shared/data/euroc_v2_03 \
#       --output examples/euroc/result.yaml --report report/
#   vind replay examples/euroc/imu_vicon_ekf.yaml ../shared/data/euroc_v2_03 --output out/euroc
#
# result.yaml gives parameters.sensors.{imu0,vicon0}.extrinsic and time_offset_s; this file
# adds everything else. The body frame is the IMU frame, the world frame the Vicon frame.
version: 1
extends: result.yaml
system: {name: euroc-v2-03, description: IMU + calibrated Vicon marker body}

topology:
  sensors:
    imu0:
      message: imu
      consumers: {ekf: input}
    vicon0:
      message: Pose3D
      consumers: {ekf: measurement}
  filters:
    ekf: {}

parameters:
  sensors:
    imu0:
      rate_hz: 200
      driver: {kind: replay, options: {topic: imu0}}
      # imu0/sensor.yaml gives 1.6968e-4 rad/s/√Hz and 2.0e-3 m/s²/√Hz: static white noise.
      # In flight the rotors' vibration makes the readings ~20-30x noisier (the calibration's
      # whitened residual RMS of imu0 is 19 for the gyro, 30 for the accelerometer): the filter
      # uses densities raised to match; the random walks are sensor.yaml's.
      imu:
        gyro_noise_density: 4.0e-3
        accel_noise_density: 6.0e-2
        gyro_random_walk: 1.9393e-5
        accel_random_walk: 3.0e-3
    vicon0:
      rate_hz: 100
      driver: {kind: replay, options: {topic: vicon0, part: pose}}
      # the calibration's residuals: about 1 mm and 0.3° (rotation y: 0.0055 rad); no gate
      noise: {std: [0.002, 0.002, 0.002, 0.006, 0.006, 0.006]}
  filters:
    ekf:
      type: ekf
      motion_model: imu3d
      frames: {world: vicon, body: imu0}
      process_noise: {scalar_identity: 1.0}   # unused: imu3d takes Q from the densities
      # the first Vicon pose through the calibrated extrinsic (body = IMU), and the biases
      # vind calibrate estimated (result.yaml's comments)
      initial_state:
        px: -1.0571
        py: 0.4278
        pz: 1.3329
        theta_x: 0.0594
        theta_y: -1.8435
        theta_z: 0.0798
        b_ax: -0.0084
        b_ay: 0.1354
        b_az: 0.0556
        b_gx: -0.00167
        b_gy: 0.02488
        b_gz: 0.08027
      initial_covariance:
        diagonal: [1.0e-4, 1.0e-4, 1.0e-4, 0.01, 0.01, 0.01, 1.0e-3, 1.0e-3, 1.0e-3,
                   1.0e-3, 1.0e-3, 1.0e-3, 1.0e-6, 1.0e-6, 1.0e-6]
      output_rate_hz: 100
      lag_window_s: 0.5
