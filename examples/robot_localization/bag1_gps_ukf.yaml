# bag1_gps_ekf.yaml with an unscented Kalman filter instead of the EKF (same model, sensors and
# tuning, the IMU's heading offset estimated the same way; sigma points alpha = 1e-3, beta = 2,
# kappa = 0, as robot_localization's UKF).
extends: bag1_gps_ekf.yaml
system: {name: husky-bag1-gps-ukf}
parameters:
  filters:
    husky:
      type: ukf
      ukf: {alpha: 1.0e-3, beta: 2.0, kappa: 0.0}
