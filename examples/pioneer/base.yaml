# The design paper's filtering experiment: a Pioneer on a lab floor, two IMUs, an ultrasound
# beacon system and a motion-capture system. This base file describes every sensor and the
# filter's tuning (the paper's Table 1); each combination file extends it and only lists which
# sensors its filter consumes. `vind demo` simulates the run and fuses every combination.
#
# Sensors (all simulated by vind.sim, each an ordinary stream of ordinary messages, so a real
# sensor replaces one by changing its driver):
#   xsens            XSens MTi-30-like IMU, 100 Hz: drives the EKF's time update
#   arduimu          ArduIMU v3-like IMU, 100 Hz, much noisier, 10 ms late
#   hexamite         Hexamite Hx19r ultrasound: ranges to 4 ceiling receivers, trilaterated
#                    into x, y in the sensor node, 10 Hz, 30 ms late
#   optitrack_noisy  OptiTrack with added noise (σ = 0.5 m on x, y; 0.1 rad on heading), 120 Hz
#   optitrack        the un-noised OptiTrack: ground truth for the error table, fused by no one
#
# Filter: the planar IMU-driven model, state [x, y, ẋ, ẏ, ψ, b_accx, b_accy, b_r], IMU
# accelerometer x, y and gyro z as inputs. R(OptiTrack with noise) = diag(1, 1, 1) on x, y,
# heading; R(Hexamite) = diag(1, 1)·10⁻² on x, y; Q is set per IMU in the combination files.
version: 1
system: {name: pioneer-paper, description: the design paper's experiment (simulated)}

topology:
  sensors:
    xsens: {message: imu}
    arduimu: {message: imu}
    hexamite: {message: Pose2D, producer: trilateration}
    optitrack_noisy: {message: Pose2D}
    optitrack: {message: Pose3D}
  filters:
    ekf: {}

parameters:
  sensors:
    xsens:
      rate_hz: 100
      driver: {kind: sim, options: {preset: xsens_mti30}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
      extrinsic: {translation: [0.0, 0.0, 0.25]}
      timeout_s: 0.2
    arduimu:
      rate_hz: 100
      driver: {kind: sim, options: {preset: arduimu_v3}}
      imu: {gyro_noise_density: 8.7e-4, accel_noise_density: 3.9e-3}
      extrinsic: {translation: [-0.10, 0.05, 0.22]}
      time_offset_s: -0.010
      timeout_s: 0.2
    hexamite:
      rate_hz: 10
      driver: {kind: sim, options: {preset: hexamite_hx19r}}
      mask: [x, y]
      noise: {diagonal: [1.0e-2, 1.0e-2]}
      extrinsic: {translation: [-0.05, 0.0, 0.45]}
      time_offset_s: -0.030
      timeout_s: 1.0
      producer_options:
        beacons:
          r1: [4.0, 3.0, 2.8]
          r2: [-4.0, 3.0, 2.8]
          r3: [-4.0, -3.0, 2.8]
          r4: [4.0, -3.0, 2.8]
    optitrack_noisy:
      rate_hz: 120
      driver: {kind: sim, options: {preset: optitrack_degraded}}
      noise: {diagonal: [1.0, 1.0, 1.0]}
      timeout_s: 0.5
    optitrack:
      rate_hz: 120
      driver: {kind: sim, options: {preset: optitrack}}
      noise: {std: [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
  filters:
    ekf:
      type: ekf
      motion_model: planar_imu
      frames: {world: map, body: base_link}
      process_noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
      # the run starts at rest near (0.06, -1.90) heading ~0.05 rad (seed 0); known to ~0.5 m
      initial_state: {x: 0.06, y: -1.90, yaw: 0.05}
      initial_covariance: {diagonal: [0.25, 0.25, 0.01, 0.01, 0.1, 0.01, 0.01, 1.0e-4]}
      output_rate_hz: 50
      lag_window_s: 0.5
