"""Mahony observer on real data: BROAD trial 21 (undisturbed, fast combined motion).

BROAD — Berlin Robust Orientation Estimation Assessment Dataset (D. Laidig, M. Caruso,
A. Cereatti, T. Seel, Data 6(7), 2021), CC BY 4.0. Read from ``../shared/data/broad`` beside the
project (never copied into the repository); skipped when that folder is absent.

The score is the inclination error: the angle between the estimated and the optical
reference's gravity direction in the IMU frame, over the samples the dataset marks as movement.
This trial is hard for any gyro + accelerometer observer: the accelerometer carries linear
accelerations of several m/s² (|a| has a standard deviation of 5.5 m/s²) and, at rates up to
12 rad/s, the gyro's scale and axis errors (about 0.5 % against the reference) make pure
integration drift ~13° on average. With the ahrs defaults (k_P = 1, k_I = 0.3) the mean error
is ~29°; gains suited to fast motion (k_P = 0.1, k_I = 0.001) give ~4.6°, which is what the
bound checks (a regression guard, not a claim about Mahony on slower trials).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from vind.geometry import matrix_from_quat
from vind.geometry.checks import FloatArray
from vind.observers import MahonyConfig, mahony_batch

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
TRIAL = DATA / "broad" / "21_undisturbed_fast_combined.mat"

pytestmark = pytest.mark.skipif(
    not TRIAL.is_file(), reason=f"BROAD data not found at {TRIAL} (shared data folder absent)"
)


def inclination_error_deg(q_est: FloatArray, q_ref: FloatArray, mask: FloatArray) -> FloatArray:
    """Angle between the gravity directions ``Rᵀ e_z`` (IMU frame) of estimate and reference."""
    up_est = matrix_from_quat(q_est[mask])[:, 2, :]
    up_ref = matrix_from_quat(q_ref[mask])[:, 2, :]
    cos = np.clip(np.sum(up_est * up_ref, axis=1), -1.0, 1.0)
    out: FloatArray = np.degrees(np.arccos(cos))
    return out


@pytest.fixture(scope="module")
def trial() -> dict[str, FloatArray]:
    data = scipy.io.loadmat(TRIAL)
    return {k: np.asarray(v) for k, v in data.items() if not k.startswith("__")}


def test_inclination_error_over_movement(trial: dict[str, FloatArray]) -> None:
    gyr, acc, q_ref = trial["imu_gyr"], trial["imu_acc"], trial["opt_quat"]
    rate_hz = float(trial["sampling_rate"].reshape(-1)[0])
    assert rate_hz == pytest.approx(285.714, abs=1e-3)
    mask = trial["movement"].reshape(-1).astype(bool) & np.all(np.isfinite(q_ref), axis=1)
    assert mask.sum() > 30_000

    cfg = MahonyConfig(kp=0.1, ki=0.001)
    err = inclination_error_deg(mahony_batch(gyr, acc, 1.0 / rate_hz, config=cfg), q_ref, mask)
    print(
        f"BROAD 21 inclination error: mean {err.mean():.2f}°, RMS "
        f"{np.sqrt(np.mean(err**2)):.2f}°, max {err.max():.2f}°"
    )
    assert float(err.mean()) < 5.5
    assert float(np.sqrt(np.mean(err**2))) < 6.5

    # the ahrs-equal mode gives the same result to well below the error itself
    ahrs_cfg = MahonyConfig(kp=0.1, ki=0.001, mode="ahrs")
    err_ahrs = inclination_error_deg(
        mahony_batch(gyr, acc, 1.0 / rate_hz, config=ahrs_cfg), q_ref, mask
    )
    assert abs(float(err_ahrs.mean()) - float(err.mean())) < 0.1


def test_magnetometer_does_not_hurt_inclination(trial: dict[str, FloatArray]) -> None:
    gyr, acc, mag, q_ref = trial["imu_gyr"], trial["imu_acc"], trial["imu_mag"], trial["opt_quat"]
    rate_hz = float(trial["sampling_rate"].reshape(-1)[0])
    mask = trial["movement"].reshape(-1).astype(bool) & np.all(np.isfinite(q_ref), axis=1)
    cfg = MahonyConfig(kp=0.1, ki=0.001)
    err = inclination_error_deg(
        mahony_batch(gyr, acc, 1.0 / rate_hz, mag=mag, config=cfg), q_ref, mask
    )
    assert float(err.mean()) < 6.0
