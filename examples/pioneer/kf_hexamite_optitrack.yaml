# A plain (linear) Kalman filter: the Pioneer tracked as a point mass with constant
# acceleration from its position fixes alone (Hexamite and the noisy OptiTrack), no IMU.
# The model, point_ca2d, is truly linear (x' = Φ(dt) x, Q exact for any step), so `type: kf`
# runs it; it has no heading, so only the x, y components of the pose sensors are fused.
# State [x, y, vx, vy, ax, ay] in the world frame; Q_c: white jerk of 1 m²/s⁵ per axis.
# Beside it, the base file's IMU-driven EKF fuses the same two sensors with the XSens as input,
# so one run compares the two.
extends: base.yaml
system: {name: pioneer-kf-point-mass}
topology:
  sensors:
    xsens: {consumers: {ekf: input}}
    hexamite: {consumers: {kf: measurement, ekf: measurement}}
    optitrack_noisy: {consumers: {kf: measurement, ekf: measurement}}
  filters:
    kf: {}
parameters:
  sensors:
    optitrack_noisy:
      mask: [x, y]
      noise: {diagonal: [1.0, 1.0]}
  filters:
    kf:
      type: kf
      motion_model: point_ca2d
      frames: {world: map, body: base_link}
      process_noise: {diagonal: [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]}
      initial_state: {x: 0.06, y: -1.90}
      initial_covariance: {diagonal: [0.25, 0.25, 0.1, 0.1, 0.1, 0.1]}
      output_rate_hz: 50
      lag_window_s: 0.5
