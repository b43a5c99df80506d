"""The continuous bias term: the spline and its random-walk prior, and the calibration of a
simulated IMU whose gyro and accelerometer biases drift."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vind.calibration import (
    BiasSpline,
    CalibrationOptions,
    CalibrationProblem,
    Modality,
    SensorSpec,
    calibrate,
)
from vind.calibration.io import series_from_messages
from vind.errors import CalibrationError
from vind.sim.recording import simulate
from vind.sim.scenarios import calibration_imu_two_pose
from vind.sim.sensors import ImuSamples, ImuSensor

pytestmark = pytest.mark.xdist_group("calibration")


def test_prior_is_the_inverse_duration_weighted_integral_of_the_drift_rate() -> None:
    spl = BiasSpline.covering(0.3, 20.3, 2.5, (0.01, 0.02, 0.04), 3)
    rng = np.random.default_rng(0)
    c = rng.normal(size=(spl.n_control, 3))
    t = np.linspace(0.3, 20.3, 200_001)
    h = 1e-5
    bdot = (spl.values(c, t + h) - spl.values(c, t - h)) / (2 * h)
    integrand = np.sum(np.square(bdot / spl.walk), axis=1)
    integral = float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(t)))
    L = spl.prior_sqrt()
    assert float(np.sum((L @ c.ravel()) ** 2)) == pytest.approx(integral / 20.0, rel=1e-6)
    # a constant bias costs nothing; the basis is a partition of unity
    const = np.tile([0.1, -0.2, 0.3], (spl.n_control, 1))
    assert float(np.sum((L @ const.ravel()) ** 2)) == pytest.approx(0.0, abs=1e-18)
    np.testing.assert_allclose(spl.basis(t[::1000]).sum(axis=1), 1.0, atol=1e-12)
    assert float(spl.mean_weights() @ const[:, 0]) == pytest.approx(0.1)


def test_bias_random_walk_errors_name_the_sensor() -> None:
    with pytest.raises(CalibrationError, match=r"sensor 'pose': bias_random_walk: .*no estimated"):
        CalibrationProblem(
            "gyro",
            {
                "gyro": SensorSpec(Modality.GYRO),
                "pose": SensorSpec(Modality.POSE3D, bias_random_walk=(1e-3,)),
            },
        ).validate()
    with pytest.raises(CalibrationError, match=r"sensor 'gyro': bias_random_walk: expected 1 or 3"):
        CalibrationProblem(
            "gyro", {"gyro": SensorSpec(Modality.GYRO, bias_random_walk=(1e-3, 1e-3))}
        ).validate()
    with pytest.raises(CalibrationError, match="bias knot spacing: expected a positive time"):
        BiasSpline.covering(0.0, 1.0, 0.0, (1.0,), 3)


def test_drifting_gyro_and_accel_biases_are_tracked() -> None:
    """vind.sim's IMU + one pose sensor (15 s) with bias random walks of 2·10⁻³ rad/s/√s and
    2·10⁻² m/s²/√s (hundreds of times an industrial IMU's): the constant-bias model leaves the
    drift in the residuals, the bias splines (3 s knots, the simulator's own densities as the
    prior) follow it and bring the whitened residuals back to about 1."""
    walk_g, walk_a = 2e-3, 2e-2
    scenario = calibration_imu_two_pose(15.0)
    base = scenario.sensors[0]
    assert isinstance(base, ImuSensor)
    imu = replace(base, gyro_bias_walk=walk_g, accel_bias_walk=walk_a)
    scenario = replace(scenario, sensors=(imu, *scenario.sensors[1:]))
    rec = simulate(scenario, 1)
    series = {
        "gyro": series_from_messages(rec.streams["imu"], "gyro"),
        "accel": series_from_messages(rec.streams["imu"], "accel"),
        "pose_a": series_from_messages(rec.streams["pose_a"], "pose3d"),
    }
    truth = rec.samples["imu"]
    assert isinstance(truth, ImuSamples)
    errors = {}
    for mode in ("constant", "spline"):
        walks = (walk_g, walk_a) if mode == "spline" else (None, None)
        problem = CalibrationProblem(
            "gyro",
            {
                "gyro": SensorSpec(
                    Modality.GYRO,
                    bias_random_walk=None if walks[0] is None else (walks[0],),
                    bias_knot_spacing_s=3.0,
                ),
                "accel": SensorSpec(
                    Modality.ACCEL,
                    rigid_with="gyro",
                    bias_random_walk=None if walks[1] is None else (walks[1],),
                    bias_knot_spacing_s=3.0,
                ),
                "pose_a": SensorSpec(Modality.POSE3D),
            },
            CalibrationOptions(knot_spacings_s=(0.05,)),
        )
        result = calibrate(series, problem)
        t_s = (series["gyro"].stamps_ns - result.t0_ns).astype(np.float64) * 1e-9
        out = []
        for name, true in (("gyro", truth.gyro_bias_rad_s), ("accel", truth.accel_bias_m_s2)):
            s = result.sensors[name]
            if mode == "spline":
                assert s.bias_curve is not None
                est = s.bias_curve.at(t_s)
                np.testing.assert_allclose(est.mean(axis=0), s.bias, atol=0.2 * float(np.std(est)))
            else:
                assert s.bias_curve is None
                est = np.array(s.bias)[None, :]
            out.append(float(np.sqrt(np.mean((est - true) ** 2))))
            out.append(s.residuals_after.whitened_rms)
        errors[mode] = out
    g_const, wg_const, a_const, wa_const = errors["constant"]
    g_spl, wg_spl, a_spl, wa_spl = errors["spline"]
    assert g_spl < 0.5 * g_const and a_spl < 0.6 * a_const, errors
    assert wg_const > 1.5 and wa_const > 1.5, errors
    assert wg_spl < 1.2 and wa_spl < 1.3, errors
