"""The Bayes filter bank: KF, EKF and UKF behind one predict/update contract (pure math).

from vind.filters import ExtendedKalmanFilter, belief_from
from vind.models import PlanarImu, Pose2DMeasurement

motion = PlanarImu()
gnss = Pose2DMeasurement(motion, mask=[True, True, False], t_body_sensor=[0.3, 0.0, 0.0])
ekf = ExtendedKalmanFilter()
belief = belief_from(motion, x0, P0)
belief = ekf.predict(belief, motion, u=[a_x, a_y, omega_z], dt_s=0.01)
result = ekf.update(belief, gnss, z, R, mask=msg.mask, nis_gate=13.8)
belief = result.belief
"""

from __future__ import annotations

from vind.filters.base import BayesFilter, Belief, UpdateResult, belief_from
from vind.filters.ekf import ExtendedKalmanFilter
from vind.filters.kalman import KalmanFilter, kf_compatible
from vind.filters.ukf import UnscentedKalmanFilter

__all__ = [
    "BayesFilter",
    "Belief",
    "ExtendedKalmanFilter",
    "KalmanFilter",
    "UnscentedKalmanFilter",
    "UpdateResult",
    "belief_from",
    "kf_compatible",
]
