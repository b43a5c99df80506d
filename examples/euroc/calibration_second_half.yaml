# The calibration of calibration.yaml on the second half of the recording only (window_s, s from
# the IMU's first sample): comparing the two halves shows how repeatable the result is.
#
#   vind calibrate examples/euroc/calibration_second_half.yaml ../shared/data/euroc_v2_03 \
#       --output result_second_half.yaml
extends: calibration.yaml
window_s: [58.4, 116.9]
