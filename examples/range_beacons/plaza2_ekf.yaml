# CMU Plaza 2 (outdoor, 1933 s, 1.86 km): wheel odometry + ranges from the robot's radio to 4
# surveyed beacons, fused directly (one range at a time, the beacon picked by its id).
#
#   vind replay examples/range_beacons/plaza2_ekf.yaml \
#       ../shared/data/range_beacons/plaza_cmu/Plaza2_.mat --output out/plaza2
#
# The radio's ranges are long by ~7 %: range_model corrects r to (r − bias_m) / scale with the
# least-squares fit of calibrate_ranges.py against the ground truth; the Mahalanobis gate drops
# the outliers. Start pose: the ground truth's first sample.
version: 1
system: {name: plaza2, description: "CMU Plaza 2: odometry and ranges to 4 beacons"}

topology:
  sensors:
    odometry:
      message: Twist2D
      consumers: {ekf: measurement}
    radio:
      message: Range
      consumers: {ekf: measurement}
  filters:
    ekf: {}

parameters:
  sensors:
    odometry:
      rate_hz: 10
      driver: {kind: replay, options: {topic: Plaza2, part: twist}}
      noise: {std: [0.05, 0.05, 0.02]}          # vx, vy (= 0: no side slip), yaw rate
      timeout_s: 2.0
    radio:
      rate_hz: 4.4
      driver: {kind: replay, options: {topic: Plaza2}}   # the recording's ranges and beacons
      noise: {std: [0.55]}                      # one range (m)
      range_model: {scale: 1.0693, bias_m: 0.032}
      mahalanobis_threshold: 9.0                # 3 sigma
      timeout_s: 10.0
  filters:
    ekf:
      type: ekf
      motion_model: unicycle2d
      frames: {world: map, body: base_link}
      process_noise: {diagonal: [0.001, 0.001, 0.001, 0.1, 0.05]}
      initial_state: {x: -34.2086, y: 45.3008, yaw: 1.1205}
      initial_covariance: {diagonal: [0.01, 0.01, 0.01, 0.01, 0.01]}
      output_rate_hz: 10
      lag_window_s: 1.0
