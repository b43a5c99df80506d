"""Writing a recording as an ASL / EuRoC folder (the layout :mod:`vind.interop.asl` reads).

- An IMU (streams ``<sensor>#gyro`` and ``<sensor>#accel`` with the same stamps) becomes
  ``<sensor>/data.csv`` with ``w_RS_S_*`` and ``a_RS_S_*`` columns, and ``<sensor>/sensor.yaml``
  with ``rate_hz`` and the white-noise densities implied by the messages' variances
  (density = σ / √rate) when they are known.
- A pose stream ``<sensor>#pose`` becomes ``<sensor>/data.csv`` with ``p_RS_R_*`` and
  ``q_RS_*`` columns (the orientation columns left out when the stream masks it out).

ASL files carry no covariance for poses: whoever reads them back configures that noise.
Numbers are written with 17 significant digits (a round trip is exact).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vind.errors import InteropError
from vind.interop.recording import Recording
from vind.msg import MessageBatch, MessageKind

__all__ = ["write_asl"]

_IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)
_POSE_HEADER = (
    "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"
)
_POSITION_HEADER = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m]"


def _rows(stamps: np.ndarray, values: np.ndarray) -> str:
    lines = [
        ",".join([str(int(t)), *(f"{v:.17g}" for v in row)])
        for t, row in zip(stamps.tolist(), values.tolist(), strict=True)
    ]
    return "\n".join(lines) + "\n"


def _rate_hz(stamps: np.ndarray) -> float:
    dt = np.diff(stamps.astype(np.float64)) * 1e-9
    return float(1.0 / np.median(dt)) if dt.size else 1.0


def _write_imu(folder: Path, gyro: MessageBatch, accel: MessageBatch) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    values = np.hstack([gyro.values[:, 3:6], accel.values[:, 0:3]])
    (folder / "data.csv").write_text(
        _IMU_HEADER + "\n" + _rows(gyro.stamps_ns, values), encoding="utf-8"
    )
    rate = _rate_hz(gyro.stamps_ns)
    g_var = float(np.mean(np.diagonal(gyro.covariance[:, 3:6, 3:6], axis1=1, axis2=2)))
    a_var = float(np.mean(np.diagonal(accel.covariance[:, 0:3, 0:3], axis1=1, axis2=2)))
    lines = ["sensor_type: imu", f"rate_hz: {rate:.17g}"]
    if g_var > 0 and a_var > 0:
        lines += [
            f"gyroscope_noise_density: {np.sqrt(g_var / rate):.17g}",
            f"accelerometer_noise_density: {np.sqrt(a_var / rate):.17g}",
        ]
    (folder / "sensor.yaml").write_text("\n".join(lines) + "\n", encoding="utf-8")


def _write_pose(folder: Path, pose: MessageBatch) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    has_q = bool(np.all((pose.mask >> 3) & 0b111))
    header, values = (_POSE_HEADER, pose.values[:, :7]) if has_q else (
        _POSITION_HEADER, pose.values[:, :3]
    )  # fmt: skip
    (folder / "data.csv").write_text(
        header + "\n" + _rows(pose.stamps_ns, values), encoding="utf-8"
    )


def write_asl(recording: Recording, folder: str | Path) -> list[Path]:
    """Write every IMU and pose stream of ``recording`` under ``folder``.

    Returns:
        The sensor folders written.

    Raises:
        InteropError: an IMU whose gyro and accel streams have different stamps, or a stream
            of another kind (twists, 2D messages have no ASL layout here).
    """
    root = Path(folder)
    sources = sorted({name.split("#", 1)[0] for name in recording.streams})
    written: list[Path] = []
    for src in sources:
        parts = {
            n.split("#", 1)[1]: b for n, b in recording.streams.items() if n.split("#", 1)[0] == src
        }
        if {"gyro", "accel"} <= parts.keys():
            g, a = parts["gyro"], parts["accel"]
            if g.stamps_ns.shape != a.stamps_ns.shape or np.any(g.stamps_ns != a.stamps_ns):
                raise InteropError(
                    f"{src}: expected gyro and accel samples with the same stamps for an ASL "
                    f"IMU file, got {len(g)} and {len(a)} samples with different stamps"
                )
            _write_imu(root / src, g, a)
            written.append(root / src)
            parts = {k: v for k, v in parts.items() if k not in ("gyro", "accel")}
        if "pose" in parts and parts["pose"].kind is MessageKind.POSE3D:
            _write_pose(root / src, parts.pop("pose"))
            written.append(root / src)
        if parts:
            raise InteropError(
                f"{src}: streams {', '.join(f'{src}#{k}' for k in sorted(parts))} have no ASL "
                "layout (IMUs and 3D poses only)"
            )
    return written
