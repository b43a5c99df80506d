# bag1_ekf.yaml plus the GPS (/fix, 2.5 Hz SBAS): fixes become east/north/up positions about
# the first fix, fused as a Pose3D position measurement, so the filter's world frame is the
# local ENU frame. The IMU's absolute yaw is not in ENU: its heading reference is turned by an
# unknown angle from east (navsat_transform's yaw_offset + magnetic_declination, here about
# 110°). The filter estimates that angle as a state (heading_offset, starting unknown: σ 180°)
# and fuses the IMU's yaw through it, so the GPS track fixes the offset once and the IMU holds
# the heading from then on. The robot's initial yaw is unknown too (variance π²).
extends: bag1_ekf.yaml
system: {name: husky-bag1-gps}
topology:
  sensors:
    gps:
      message: Pose3D
      producer: gnss
      consumers: {husky: measurement}
parameters:
  sensors:
    gps:
      rate_hz: 2.5
      driver: {kind: replay, options: {topic: /fix}}
      noise: {diagonal: [0.81, 0.81, 3.24]}      # the fixes' own variances (x, y, z)
      extrinsic: {translation: [0.0, 0.0, 0.0]}
      mahalanobis_threshold: null                # no gate: the heading is learned from the fixes
      producer_options: {datum: [42.375812, -71.14739467, 7.3]}   # the first fix
    imu:
      mask: [roll_rate, pitch_rate, yaw_rate, ax, ay, az]
    imu_orientation:
      mask: [roll, pitch, yaw]
      heading_offset: {estimate: true, yaw_deg: 0.0, sigma_deg: 180.0}
  filters:
    husky:
      frames: {world: enu, body: base_link}
      initial_covariance:
        diagonal: [1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 9.87, 1.0e-9, 1.0e-9, 1.0e-9,
                   1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9, 1.0e-9]
