# The calibration of calibration.yaml on the first half of the recording only (window_s, s from
# the IMU's first sample): comparing the two halves shows how repeatable the result is.
#
#   vind calibrate examples/euroc/calibration_first_half.yaml ../shared/data/euroc_v2_03 \
#       --output result_first_half.yaml
extends: calibration.yaml
window_s: [0.0, 58.4]
