# A sensor program of your own (json_sensor.py, any language would do) feeding a filter through
# the process driver: the node starts the program and publishes each JSON line it prints.
#
#   cd examples/drivers && vind run process.yaml
version: 1
system: {name: process-driver-example}
directory: {endpoint: "tcp://127.0.0.1:5550"}
topology:
  sensors:
    circle: {message: Pose2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    circle:
      rate_hz: 10
      driver:
        kind: process
        options:
          command: ["{python}", json_sensor.py, --rate-hz, "10"]   # {python}: vind's Python
          restart_s: 1.0
      mask: [x, y]
      noise: {std: [0.05, 0.05]}
      timeout_s: 0.5
  filters:
    ekf:
      type: ekf
      motion_model: cv2d
      process_noise: {scalar_identity: 0.05}
      initial_state: {x: 2.0}
      output_rate_hz: 10
