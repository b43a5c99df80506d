# CMU Plaza 1 as plaza1_ekf.yaml, but the radio's range scale and bias are estimated online as
# filter states (radio.range_scale, radio.range_bias_m) instead of taken from the offline fit
# against the ground truth (calibrate_ranges.py): they start at 1 and 0 m, uncalibrated.
#
#   vind replay examples/range_beacons/plaza1_ekf_selfcal.yaml \
#       ../shared/data/range_beacons/plaza_cmu/Plaza1_.mat --output out/plaza1_selfcal
#
# The filter fuses the raw ranges with h = scale · d + bias; robust: huber down-weights the
# ranges beyond the Mahalanobis threshold instead of dropping them (while the scale is still
# uncertain a hard gate would drop good ranges). Start pose: the ground truth's first sample.
version: 1
system: {name: plaza1, description: "CMU Plaza 1: odometry and ranges, range model estimated"}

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
      rate_hz: 5
      driver: {kind: replay, options: {topic: Plaza1, part: twist}}
      noise: {std: [0.05, 0.05, 0.02]}          # vx, vy (= 0: no side slip), yaw rate
      timeout_s: 2.0
    radio:
      rate_hz: 1.8
      driver: {kind: replay, options: {topic: Plaza1}}   # the recording's ranges and beacons
      noise: {std: [0.55]}                      # one range (m)
      range_model:                              # scale and bias estimated online
        estimate_scale: true
        estimate_bias: true
        scale: 1.0                              # initial values: no prior calibration
        bias_m: 0.0
        scale_sigma: 0.1
        bias_sigma_m: 0.5
        robust: huber
      mahalanobis_threshold: 9.0                # 3 sigma
      timeout_s: 10.0
  filters:
    ekf:
      type: ekf
      motion_model: unicycle2d
      frames: {world: map, body: base_link}
      process_noise: {diagonal: [0.001, 0.001, 0.001, 0.1, 0.05]}
      initial_state: {x: 0.0, y: 0.0, yaw: -2.0608}
      initial_covariance: {diagonal: [0.01, 0.01, 0.01, 0.01, 0.01]}
      output_rate_hz: 5
      lag_window_s: 1.0
