# The Pioneer of robot_base.yaml deployed in the lab: drivers on the robot's computer, filters
# on the lab PC, connections authenticated. Only what differs from the base is written here;
# mappings merge key by key, lists and values replace.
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
    xsens/gyro: [xsens]
    xsens/accel: [xsens]
    wheels: [base_driver]
    uwb: [uwb]

topology:
  sensors:
    xsens: {host: robot}
    wheels: {host: robot}
    uwb: {host: robot}
  filters:
    ekf_imu: {host: lab-pc}
    ukf_odom: {host: lab-pc}

parameters:
  sensors:
    xsens:                            # !replace: the simulator's options do not carry over
      driver: !replace {kind: xsens_serial, options: {port: /dev/ttyUSB0, baud: 921600}}
    wheels:
      driver: !replace {kind: replay, options: {file: recordings/lab-2024-05-14.mcap}}
    uwb:
      driver: {kind: uwb_serial, options: {port: /dev/ttyACM0}}
      noise: {std: [0.15, 0.15]}      # the lab's walls reflect more than the simulation
