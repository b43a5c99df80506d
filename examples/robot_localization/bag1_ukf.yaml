# bag1_ekf.yaml with an unscented Kalman filter instead of the EKF (same model, same sensors,
# same tuning; sigma points alpha = 1e-3, beta = 2, kappa = 0, as robot_localization's UKF).
extends: bag1_ekf.yaml
system: {name: husky-bag1-ukf}
parameters:
  filters:
    husky:
      type: ukf
      ukf: {alpha: 1.0e-3, beta: 2.0, kappa: 0.0}
