# Your own sensor program written with the Node API (node_sensor.py) feeding a filter: the
# sensor's driver is `external`, so vind run starts only the filter (and the directory); the
# program joins the same directory.
#
#   vind run node.yaml &
#   python node_sensor.py tcp://127.0.0.1:5550
version: 1
system: {name: node-api-example}
directory: {endpoint: "tcp://127.0.0.1:5550"}
topology:
  sensors:
    beacon: {message: Pose2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    beacon:
      rate_hz: 10
      driver: {kind: external}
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
