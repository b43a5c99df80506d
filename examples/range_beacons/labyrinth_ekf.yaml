# TU Chemnitz "Labyrinth" (indoor, 30 s, 9 m in a 2.4 m square): differential-drive odometry +
# UWB ranges to 4 modules, fused directly (one range at a time, the module picked by its id).
#
#   vind replay examples/range_beacons/labyrinth_ekf.yaml \
#       ../shared/data/range_beacons/labyrinth_tuc --output out/labyrinth
#
# Both sensors bring their own covariances (use_message_covariance). The ranges are long by
# ~3 % + 5 cm: range_model holds the least-squares fit of calibrate_ranges.py against the
# ground truth; the Mahalanobis gate drops the outliers. Start pose: the ground truth's first
# sample, heading along its first 0.2 m of travel (the ground truth has no heading).
version: 1
system: {name: labyrinth, description: "TU Chemnitz Labyrinth: odometry and UWB ranges"}

topology:
  sensors:
    odometry:
      message: Twist2D
      consumers: {ekf: measurement}
    uwb:
      message: Range
      consumers: {ekf: measurement}
  filters:
    ekf: {}

parameters:
  sensors:
    odometry:
      rate_hz: 7.8
      driver: {kind: replay, options: {topic: Indoor_UWB, part: twist}}
      use_message_covariance: true
    uwb:
      rate_hz: 7.8
      driver: {kind: replay, options: {topic: Indoor_UWB}}   # the recording's ranges and modules
      use_message_covariance: true               # each range's variance (0.01 m²)
      range_model: {scale: 1.0322, bias_m: 0.049}
      mahalanobis_threshold: 9.0                 # 3 sigma
  filters:
    ekf:
      type: ekf
      motion_model: unicycle2d
      frames: {world: map, body: base_link}
      process_noise: {diagonal: [0.001, 0.001, 0.001, 0.5, 2.0]}
      initial_state: {x: 1.6521, y: 2.2192, yaw: -3.1224}
      initial_covariance: {diagonal: [0.01, 0.01, 0.01, 0.01, 0.01]}
      output_rate_hz: 10
      lag_window_s: 1.0
