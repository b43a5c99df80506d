# Xsens driving the EKF, fused with: optitrack_noisy.
# Q = diag(1, …, 1)·10⁻² for this IMU (the paper's Table 1).
extends: base.yaml
system: {name: pioneer-xsens-optitrack}
topology:
  sensors:
    xsens: {consumers: {ekf: input}}
    optitrack_noisy: {consumers: {ekf: measurement}}
parameters:
  filters:
    ekf:
      process_noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2, 1.0e-2]}
