# The design's Figure 2 system: the ArduIMU drives the EKF's time update and, in its own
# sensor node, a Mahony observer turns the same IMU's gyro and accelerometer into an attitude
# that the EKF fuses like any orientation sensor (here its heading: the planar filter's only
# orientation state), beside the Hexamite's trilaterated positions.
#
#   vind run examples/pioneer/figure2.yaml                  # live, simulated sensors
#   vind replay examples/pioneer/figure2.yaml REC -o out    # the same system over a recording
#
# Measured (vind replay's library path over the simulated 60 s run, seed 0, against the
# un-noised OptiTrack): position RMSE 0.048 m, heading RMSE 10.3°; arduimu_hexamite.yaml, the
# same system without the observer, 0.049 m and 8.4°. The Mahony heading is the gyro's
# integral (6D), so here it does not help: its variance grows with the run. On real data, a
# BROAD trial, the producer and the same idea in 3D give an inclination RMSE of 0.55° (trial
# 10; docs/results.md, "The Figure 2 system on BROAD", examples/broad/figure2.yaml).
#
# The observer's covariance comes from its gains and the accelerometer's disturbance (roll,
# pitch) and from the gyro's noise and unobserved bias about the vertical (the heading's
# variance grows from the start: gyro + accelerometer cannot observe it), so the EKF weights
# the heading less the longer the run. `producer: attitude` runs Vind's attitude filter instead
# (docs/results.md, "Attitude (BROAD)").
extends: base.yaml
system: {name: pioneer-figure2}
topology:
  sensors:
    arduimu: {consumers: {ekf: input}}
    arduimu_attitude: {message: Pose2D, producer: mahony, consumers: {ekf: measurement}}
    hexamite: {consumers: {ekf: measurement}}
parameters:
  sensors:
    arduimu_attitude:
      rate_hz: 20
      # the scenario's ArduIMU: the producer reads its samples in this sensor's node
      driver: {kind: sim, options: {sensor: arduimu, preset: arduimu_v3}}
      use_message_covariance: true
      timeout_s: 0.5
      producer_options:
        kp: 1.0
        ki: 0.05
        gyro_noise_density: 8.7e-4
        gyro_bias_sigma_rad_s: 2.0e-3
        # the heading at the first sample, in the map frame (the filter's initial yaw)
        initial_yaw_rad: 0.05
  filters:
    ekf:
      process_noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
