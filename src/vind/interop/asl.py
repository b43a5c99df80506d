"""ASL / EuRoC CSV folders: ``<sensor>/data.csv`` with nanosecond stamps.

Recognised column sets (by header names, as in the EuRoC MAV data sets):

- IMU: ``w_RS_S_[xyz]`` [rad/s] and ``a_RS_S_[xyz]`` [m/s²] → ``<sensor>#gyro`` (Twist3D,
  angular part) and ``<sensor>#accel`` (Accel3D, linear part: specific force). The variances come
  from ``sensor.yaml`` beside it when present (σ² = noise_density² · rate_hz), else zero.
- Pose: ``p_RS_R_[xyz]`` [m] and ``q_RS_[wxyz]`` → ``<sensor>#pose`` (Pose3D).
- Position: ``p_RS_R_[xyz]`` only (e.g. a laser tracker) → ``<sensor>#pose`` with the
  orientation masked out.

Covariances that the files do not give are zero: the sensor's configured noise applies.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from ruamel.yaml import YAML

from vind.errors import InteropError
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import Recording
from vind.msg import MessageBatch, MessageKind

__all__ = ["READERS", "accepts", "read_asl"]


def accepts(path: Path) -> bool:
    """A folder holding ``<sensor>/data.csv`` files."""
    return path.is_dir() and any(path.glob("*/data.csv"))


def _columns(csv: Path) -> list[str]:
    with csv.open(encoding="utf-8") as f:
        first = f.readline().strip()
    if not first.startswith("#"):
        raise InteropError(f"{csv}:1: expected a '#timestamp [ns],...' header line, got {first!r}")
    return [re.sub(r"\s*\[.*\]\s*$", "", c).strip() for c in first.lstrip("#").split(",")]


def _noise(sensor_dir: Path) -> tuple[float, float]:
    """(gyro variance [rad²/s²], accel variance [m²/s⁴]) from sensor.yaml, or zeros."""
    yaml_path = sensor_dir / "sensor.yaml"
    if not yaml_path.exists():
        return 0.0, 0.0
    data = YAML(typ="safe").load(yaml_path.read_text(encoding="utf-8"))
    try:
        rate = float(data["rate_hz"])
        g = float(data["gyroscope_noise_density"])
        a = float(data["accelerometer_noise_density"])
    except (KeyError, TypeError, ValueError) as err:
        raise InteropError(f"{yaml_path}: expected rate_hz and noise densities: {err}") from err
    return g * g * rate, a * a * rate


def _load(csv: Path, ncols: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    try:
        stamps = np.loadtxt(csv, delimiter=",", comments="#", usecols=0, dtype=np.int64, ndmin=1)
        data = np.loadtxt(
            csv, delimiter=",", comments="#", usecols=range(1, ncols), dtype=np.float64, ndmin=2
        )
    except ValueError as err:
        raise InteropError(f"{csv}: malformed CSV: {err}") from err
    return stamps, data


def read_asl(path: Path) -> Recording:
    """Read every recognised ``<sensor>/data.csv`` of an ASL folder."""
    rec = Recording(str(path))
    for csv in sorted(path.glob("*/data.csv")):
        sensor = csv.parent.name
        cols = _columns(csv)
        idx = {c: i - 1 for i, c in enumerate(cols)}  # index into the data columns
        gyro = [f"w_RS_S_{a}" for a in "xyz"]
        acc = [f"a_RS_S_{a}" for a in "xyz"]
        pos = [f"p_RS_R_{a}" for a in "xyz"]
        quat = [f"q_RS_{a}" for a in "wxyz"]
        is_imu = all(c in idx for c in gyro + acc)
        if not is_imu and not all(c in idx for c in pos):
            raise InteropError(
                f"{csv}: columns {', '.join(cols[1:])} are neither an IMU (w_RS_S_*, a_RS_S_*) "
                "nor a pose (p_RS_R_*, q_RS_*)"
            )
        stamps, data = _load(csv, len(cols))
        n = stamps.shape[0]
        zeros = np.zeros((n, 3))
        if is_imu:
            g_var, a_var = _noise(csv.parent)
            cov_g = np.zeros((6, 6))
            cov_g[3:, 3:] = np.eye(3) * g_var
            cov_a = np.zeros((6, 6))
            cov_a[:3, :3] = np.eye(3) * a_var
            rec.streams[f"{sensor}#gyro"] = MessageBatch.build(
                MessageKind.TWIST3D,
                stamps,
                np.hstack([zeros, data[:, [idx[c] for c in gyro]]]),
                cov_g,
                0b111000,
                frame_id=sensor,
                source_id=sensor,
            )
            rec.streams[f"{sensor}#accel"] = MessageBatch.build(
                MessageKind.ACCEL3D,
                stamps,
                np.hstack([data[:, [idx[c] for c in acc]], zeros]),
                cov_a,
                0b000111,
                frame_id=sensor,
                source_id=sensor,
            )
        else:
            has_q = all(c in idx for c in quat)
            q = data[:, [idx[c] for c in quat]] if has_q else np.tile([1.0, 0, 0, 0], (n, 1))
            rec.streams[f"{sensor}#pose"] = MessageBatch.build(
                MessageKind.POSE3D,
                stamps,
                np.hstack([data[:, [idx[c] for c in pos]], q]),
                np.zeros((6, 6)),
                0b111111 if has_q else 0b000111,
                frame_id="world",
                source_id=sensor,
            )
    return rec


#: The reader of this module, for the registry (:mod:`vind.interop.readers`).
READERS = (ReaderSpec("asl", "an ASL/EuRoC folder of <sensor>/data.csv", accepts, read_asl),)
