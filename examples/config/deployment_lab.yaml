# The Pioneer of robot_base.yaml deployed in the lab: drivers on the robot's computer, filters
# on the lab PC, connections authenticated, the simulated drivers replaced by real devices
# (docs/drivers.md). Only what differs from the base is written here; mappings merge key by
# key, lists and values replace.
#
# `vind config check deployment_lab.yaml` on the robot checks that its devices are there;
# elsewhere, `vind config check --offline deployment_lab.yaml` checks everything else.
extends: robot_base.yaml
system: {name: pioneer-lab}

hosts:
  robot: {address: 192.168.1.20, description: on-board computer}
  lab-pc: {address: 192.168.1.10}

directory: {endpoint: "tcp://192.168.1.10:5550", ttl_s: 5.0, refresh_s: 1.5}
transport: {kind: tcp, heartbeat_ivl_s: 0.25, heartbeat_timeout_s: 1.0}
security:
  enabled: true
  keys_dir: keys/lab
  allow:                              # who may publish on which topic
    xsens/gyro: [autopilot]
    xsens/accel: [autopilot]
    wheels: [base_driver]
    uwb: [uwb]
    gnss: [autopilot]

topology:
  sensors:
    xsens: {host: robot, node: autopilot}
    wheels: {host: robot}
    uwb: {host: robot}
    gnss:                             # for the yard: a receiver on the autopilot's GPS port
      message: Pose2D
      producer: gnss
      host: robot
      node: autopilot                 # one process reads the board's serial port
      consumers: {ekf_imu: measurement}
  filters:
    ekf_imu: {host: lab-pc}
    ukf_odom: {host: lab-pc}

parameters:
  sensors:
    xsens:                            # !replace: the simulator's options do not carry over
      # the IMU is read through the robot's ArduPilot board (MAVLink HIGHRES_IMU / RAW_IMU over
      # USB); the base's sensor name is kept so that the filters' wiring does not change
      driver: !replace {kind: mavlink, options: {device: /dev/ttyACM0, baud: 115200}}
    wheels:
      # the motor controller's own program publishes the odometry with the Node API
      # (examples/drivers/node_sensor.py shows how); vind run starts nothing for it
      driver: !replace {kind: external}
    uwb:
      # the UWB radio's bridge program writes one JSON position per line (the process driver)
      driver: !replace {kind: process, options: {command: [uwb-bridge, --port, /dev/ttyUSB1]}}
      noise: {std: [0.15, 0.15]}      # the lab's walls reflect more than the simulation
    gnss:
      rate_hz: 5
      driver: {kind: mavlink, options: {device: /dev/ttyACM0, baud: 115200}}
      noise: {std: [2.0, 2.0]}        # used only when the board sends no accuracy
      timeout_s: 1.0
      producer_options: {datum: [47.3977, 8.5456, 488.0]}   # the yard's corner
