"""The BROAD orientation benchmark's trial files as a recording.

BROAD (D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust Inertial
Orientation Estimation", Data 6(7), 2021; CC BY 4.0) stores each trial as an HDF5 file (read
with ``h5py``, the ``broad`` extra) or a MATLAB ``.mat`` file (scipy) holding ``imu_gyr``
[rad/s], ``imu_acc`` [m/s²], ``imu_mag`` [µT], ``opt_quat`` (w, x, y, z, IMU → ENU), ``opt_pos``
[m] and ``movement``, all at ``sampling_rate`` (285.714 Hz). Stamps are ``k / sampling_rate``
from 0.

Streams: ``imu#gyro`` (Twist3D, angular part), ``imu#accel`` (Accel3D, linear part: specific
force) and ``optitrack#pose`` (Pose3D; optical dropouts, NaN in the file, clear the message's
mask bits). The magnetometer has no Vind message kind and is not part of the recording.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import Recording
from vind.msg import MessageBatch, MessageKind

__all__ = ["READERS", "accepts_broad", "read_broad"]

FloatArray = NDArray[np.float64]

_KEYS = {"imu_gyr", "imu_acc", "opt_quat"}


def _mat_names(path: Path) -> set[str]:
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        return {entry[0] for entry in scipy.io.whosmat(str(path))}
    except (MatReadError, ValueError, OSError, TypeError):
        return set()


def _hdf5_signature(path: Path) -> bool:
    with path.open("rb") as f:
        return f.read(8) == b"\x89HDF\r\n\x1a\n"


def accepts_broad(path: Path) -> bool:
    """A BROAD trial: a ``.hdf5``/``.h5`` file, or a ``.mat`` file with its IMU arrays."""
    if not path.is_file():
        return False
    suffix = path.suffix.lower()
    if suffix in {".hdf5", ".h5"}:
        return _hdf5_signature(path) and (_hdf5_names(path) >= _KEYS)
    if suffix == ".mat":
        return _mat_names(path) >= _KEYS
    return False


def _hdf5_names(path: Path) -> set[str]:
    try:
        import h5py
    except ImportError:  # the probe cannot look inside; read_broad names the missing package
        return set(_KEYS)
    try:
        with h5py.File(path, "r") as f:
            return set(f.keys())
    except OSError:
        return set()


def _load(path: Path) -> tuple[dict[str, FloatArray], float]:
    if path.suffix.lower() == ".mat":
        import scipy.io

        raw = {k: np.asarray(v) for k, v in scipy.io.loadmat(str(path)).items() if k[0] != "_"}
        if "sampling_rate" not in raw:
            raise InteropError(f"{path}: expected a 'sampling_rate' entry")
        return raw, float(np.asarray(raw["sampling_rate"]).reshape(-1)[0])
    try:
        import h5py
    except ImportError as err:
        raise InteropError(
            f"{path}: reading BROAD's HDF5 files needs h5py (pip install 'vind[broad]'), or "
            "use the trial's .mat file"
        ) from err
    with h5py.File(path, "r") as f:
        if "sampling_rate" not in f.attrs:
            raise InteropError(f"{path}: expected a 'sampling_rate' attribute")
        return {k: np.asarray(f[k]) for k in f}, float(f.attrs["sampling_rate"])


def _rows(raw: dict[str, FloatArray], key: str, cols: int, n: int | None, path: Path) -> FloatArray:
    if key not in raw:
        raise InteropError(f"{path}: expected an array {key!r}")
    a = np.ascontiguousarray(raw[key], dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != cols or (n is not None and a.shape[0] != n):
        want = f"{n if n is not None else 'N'}×{cols}"
        raise InteropError(f"{path}: {key}: expected a {want} array, got shape {a.shape}")
    return a


def read_broad(path: Path) -> Recording:
    """Reads one BROAD trial (see the module text).

    Raises:
        InteropError: A missing array or attribute, wrong shapes, or h5py missing for HDF5.
    """
    raw, rate_hz = _load(path)
    if not rate_hz > 0:
        raise InteropError(f"{path}: sampling_rate: expected a positive rate, got {rate_hz}")
    gyr = _rows(raw, "imu_gyr", 3, None, path)
    n = gyr.shape[0]
    acc = _rows(raw, "imu_acc", 3, n, path)
    quat = _rows(raw, "opt_quat", 4, n, path)
    pos = _rows(raw, "opt_pos", 3, n, path) if "opt_pos" in raw else np.full((n, 3), np.nan)
    stamps = np.round(np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    nan3 = np.full((n, 3), np.nan)
    rec = Recording(str(path))
    rec.streams["imu#gyro"] = MessageBatch.build(
        MessageKind.TWIST3D,
        stamps,
        np.hstack([nan3, gyr]),
        np.zeros((6, 6)),
        0b111000,
        frame_id="imu",
        source_id="imu",
        sort=False,
    )
    rec.streams["imu#accel"] = MessageBatch.build(
        MessageKind.ACCEL3D,
        stamps,
        np.hstack([acc, nan3]),
        np.zeros((6, 6)),
        0b000111,
        frame_id="imu",
        source_id="imu",
        sort=False,
    )
    # the optical system's pose of the IMU; σ ≈ 1 mm and 0.1° (BROAD's own accuracy estimate is
    # of that order), for a configuration that fuses it
    cov = np.diag([1e-6, 1e-6, 1e-6, 3e-6, 3e-6, 3e-6])
    rec.streams["optitrack#pose"] = MessageBatch.build(
        MessageKind.POSE3D,
        stamps,
        np.hstack([pos, quat]),
        cov,
        0b111111,
        frame_id="enu",
        source_id="optitrack",
        sort=False,
    )
    return rec


READERS = (
    ReaderSpec(
        "broad",
        "a BROAD orientation-benchmark trial (.hdf5 with h5py, or .mat)",
        accepts_broad,
        read_broad,
    ),
)
