# bag2_ekf.yaml with an unscented Kalman filter (alpha = 1e-3, beta = 2, kappa = 0).
extends: bag2_ekf.yaml
system: {name: jackal-bag2-ukf}
parameters:
  filters:
    jackal:
      type: ukf
      ukf: {alpha: 1.0e-3, beta: 2.0, kappa: 0.0}
