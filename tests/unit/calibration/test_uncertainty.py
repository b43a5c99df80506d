"""Standard deviations that hold under a wrong noise model: the autocorrelation time, the
sandwich covariance against its dense formula, and repeated simulations in which the
configured noise is 3× too optimistic (the true error within 2σ in ≥ 90 % of the cases)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import lfilter

from vind.calibration import CalibrationOptions, CalibrationProblem, Modality, SensorSpec, calibrate
from vind.calibration.io import series_from_messages
from vind.calibration.normal import NormalEquations
from vind.calibration.uncertainty import integrated_autocorrelation, sandwich_from_normal_equations
from vind.sim.recording import simulate
from vind.sim.scenarios import calibration_imu_two_pose

pytestmark = pytest.mark.xdist_group("calibration")


def _ar1(rng: np.random.Generator, phi: float, n: int) -> np.ndarray:
    x: np.ndarray = lfilter([1.0], [1.0, -phi], rng.normal(size=n))
    return x


def test_integrated_autocorrelation_of_white_and_ar1_noise() -> None:
    rng = np.random.default_rng(0)
    assert integrated_autocorrelation(rng.normal(size=20000)) == pytest.approx(1.0, abs=0.1)
    # AR(1): τ = (1 + φ) / (1 - φ) = 9 for φ = 0.8
    assert integrated_autocorrelation(_ar1(rng, 0.8, 200_000)) == pytest.approx(9.0, rel=0.1)
    # anti-correlated noise would shrink a σ: floored at 1
    assert integrated_autocorrelation(_ar1(rng, -0.5, 20000)) == 1.0
    assert integrated_autocorrelation(np.ones(100)) == 1.0


def _pair(
    rng: np.random.Generator, n_cal: int, weights: list[float], kappas: list[float]
) -> tuple[NormalEquations, NormalEquations, np.ndarray, np.ndarray]:
    """H = Σ w_s J_sᵀJ_s and M = Σ w_s² κ_s J_sᵀJ_s, banded and dense."""
    order, n_ctrl = 4, 9
    n_s = 6 * n_ctrl
    neq_h = NormalEquations(n_ctrl, order, n_cal)
    neq_m = NormalEquations(n_ctrl, order, n_cal)
    H = np.zeros((n_s + n_cal, n_s + n_cal))
    M = np.zeros_like(H)
    for j, (w, k) in enumerate(zip(weights, kappas, strict=True)):
        N, d = 60, 3
        seg = np.sort(rng.integers(0, n_ctrl - order + 1, N))
        Js = rng.normal(size=(N, d, 6 * order))
        # every calibration parameter seen by some sensor, each sensor sees four
        idx = (np.arange(4) + 3 * j) % n_cal
        Jc = rng.normal(size=(N, d, 4))
        r = rng.normal(size=(N, d))
        sh, sm = np.sqrt(w), w * np.sqrt(k)
        idx = np.sort(idx)
        neq_h.add(seg, sh * Js, sh * Jc, idx, sh * r)
        neq_m.add(seg, sm * Js, sm * Jc, idx, sm * r)
        for i in range(N):
            row = np.zeros((d, n_s + n_cal))
            row[:, 6 * seg[i] : 6 * seg[i] + 6 * order] = Js[i]
            row[:, n_s + idx] = Jc[i]
            H += w * row.T @ row
            M += w * w * k * row.T @ row
    return neq_h, neq_m, H, M


def test_sandwich_equals_the_dense_formula_and_fisher_when_the_noise_is_right() -> None:
    rng = np.random.default_rng(3)
    n_cal = 7
    neq_h, neq_m, H, M = _pair(rng, n_cal, [1 / 60, 1 / 30, 1 / 90], [4.0, 1.0, 25.0])
    Hi = np.linalg.inv(H)
    dense = (Hi @ M @ Hi)[-n_cal:, -n_cal:]
    np.testing.assert_allclose(sandwich_from_normal_equations(neq_h, neq_m), dense, rtol=1e-7)
    # unit weights, κ = 1: M = H and the sandwich is the Fisher figure S⁻¹
    neq_1, _, H1, _ = _pair(np.random.default_rng(4), n_cal, [1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    fisher = np.linalg.inv(H1)[-n_cal:, -n_cal:]
    np.testing.assert_allclose(sandwich_from_normal_equations(neq_1, neq_1), fisher, rtol=1e-7)
    np.testing.assert_allclose(np.linalg.inv(neq_1.marginal_information()), fisher, rtol=1e-7)


def test_sigma_is_right_when_the_configured_noise_is_three_times_too_small() -> None:
    """vind.sim's IMU + two pose sensors (8 s, 6 seeds); every covariance handed to the
    calibration is 9× too small. The true errors of both pose sensors' delay and lever arm
    (48 figures) lie within 2 reported σ in ≥ 90 % of the cases; Fisher's σ, 3× too small,
    covers about half."""
    z_scaled: list[np.ndarray] = []
    z_fisher: list[np.ndarray] = []
    problem = CalibrationProblem(
        "gyro",
        {
            "gyro": SensorSpec(Modality.GYRO),
            "accel": SensorSpec(Modality.ACCEL, rigid_with="gyro"),
            "pose_a": SensorSpec(Modality.POSE3D),
            "pose_b": SensorSpec(Modality.POSE3D),
        },
        CalibrationOptions(knot_spacings_s=(0.05,)),
    )
    for seed in range(6):
        rec = simulate(calibration_imu_two_pose(8.0), seed)
        series = {
            "gyro": series_from_messages(rec.streams["imu"], "gyro"),
            "accel": series_from_messages(rec.streams["imu"], "accel"),
            "pose_a": series_from_messages(rec.streams["pose_a"], "pose3d"),
            "pose_b": series_from_messages(rec.streams["pose_b"], "pose3d"),
        }
        series = {k: replace(v, covariance=v.covariance / 9.0) for k, v in series.items()}
        result = calibrate(series, problem)
        for name in ("pose_a", "pose_b"):
            s, truth = result.sensors[name], rec.sensors[name]
            err = np.r_[
                s.time_offset_s - truth.time_offset_s,
                np.array(s.translation) - np.array(truth.mounting.translation_m),
            ]
            z_scaled.append(err / np.r_[s.time_offset_std_s, s.translation_std])
            z_fisher.append(err / np.r_[s.fisher_std["time_offset"], s.fisher_std["translation"]])
            # the residuals measured the 9× variance (less what the spline absorbs)
            assert min(s.noise_inflation) > 6.0 and max(s.noise_inflation) < 14.0
    within_scaled = float(np.mean(np.abs(np.array(z_scaled)) < 2.0))
    within_fisher = float(np.mean(np.abs(np.array(z_fisher)) < 2.0))
    assert within_scaled >= 0.9, within_scaled
    assert within_fisher < 0.75, within_fisher
