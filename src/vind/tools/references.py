"""The references the data sets ship, as trajectories; the reference sensor's extrinsic and clock.

:func:`read_reference` reads, besides what :func:`~vind.tools.io.read_trajectory` reads (TUM,
ASL/EuRoC pose CSVs such as ``state_groundtruth_estimate0`` or a raw ``vicon0``):

- a recording whose reader gives a ground-truth stream ``<name>#truth`` (``Pose2D``): the CMU
  Plaza ``.mat`` files (``GT``: t, x, y, heading) and the TU Chemnitz Labyrinth folder;
- a Labyrinth ground-truth text (``<name>_GT.txt``: ``point2 t x y`` + a 2×2 covariance);
- a ROS bag's ``sensor_msgs/NavSatFix`` topic as ENU positions about a datum (the first valid
  fix unless one is given), fixes with status "no fix" left out.

The reference sensor is not always the body the filter tracks: a Vicon marker body sits 14 cm
from the IMU in EuRoC. :class:`ReferenceFrame` holds the sensor's extrinsic ``T_body_sensor``
(p_body = R p_sensor + t, as in a configuration's ``parameters.sensors.<name>.extrinsic``) and
its clock offset (``time_offset_s``, added to the sensor's stamps to put them on the body's
clock, as the configuration defines it); :func:`read_reference_frame` takes both from a
configuration or a ``vind calibrate`` result file. :func:`sensor_trajectory` maps an estimate
of the body onto the sensor: p_s = p + R_wb t, q_ws = q_wb ⊗ q_bs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vind.errors import ConfigError, InteropError
from vind.geometry import (
    FloatArray,
    matrix_from_quat,
    quat_from_euler_zyx,
    quat_multiply,
    quat_normalize,
)
from vind.tools.io import read_trajectory
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "ReferenceFrame",
    "body_positions",
    "parse_datum",
    "projected",
    "read_reference",
    "read_reference_frame",
    "sensor_trajectory",
]

_ROS_BAG_SUFFIXES = (".bag", ".db3", ".mcap")


@dataclass(frozen=True)
class ReferenceFrame:
    """Where the reference sensor sits on the body and how its clock relates to the body's.

    Attributes:
        translation_m: (3,) t_body_sensor (m).
        q_wxyz: (4,) q_body_sensor (w, x, y, z).
        time_offset_s: added to the reference's stamps to put them on the estimate's clock (s).
        source: where it came from, for reports.
    """

    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    time_offset_s: float = 0.0
    source: str = ""

    @property
    def is_identity(self) -> bool:
        """True if the extrinsic is the identity (the sensor is the body)."""
        return self.translation_m == (0.0, 0.0, 0.0) and self.q_wxyz == (1.0, 0.0, 0.0, 0.0)

    @property
    def rotation(self) -> FloatArray:
        """(3, 3) R_body_sensor."""
        return matrix_from_quat(np.array(self.q_wxyz))

    @classmethod
    def parse(cls, text: str, time_offset_s: float = 0.0) -> ReferenceFrame:
        """An extrinsic given as ``tx,ty,tz`` or ``tx,ty,tz,qw,qx,qy,qz`` (m; quaternion w, x,
        y, z, normalised).

        Raises:
            ConfigError: not 3 or 7 finite numbers, or a zero quaternion.
        """
        try:
            values = [float(v) for v in text.replace(" ", ",").split(",") if v]
        except ValueError as err:
            raise ConfigError(
                f"extrinsic {text!r}: expected tx,ty,tz[,qw,qx,qy,qz] numbers or FILE[:SENSOR]"
            ) from err
        if len(values) not in (3, 7) or not all(math.isfinite(v) for v in values):
            raise ConfigError(
                f"extrinsic {text!r}: expected 3 (tx,ty,tz) or 7 (tx,ty,tz,qw,qx,qy,qz) finite "
                f"numbers, got {len(values)}"
            )
        q = (1.0, 0.0, 0.0, 0.0)
        if len(values) == 7:
            norm = math.sqrt(sum(v * v for v in values[3:]))
            if norm < 1e-9:
                raise ConfigError(f"extrinsic {text!r}: the quaternion is zero")
            w, x, y, z = (v / norm for v in values[3:])
            q = (w, x, y, z)
        tx, ty, tz = values[:3]
        return cls((tx, ty, tz), q, time_offset_s, "command line")


def read_reference_frame(path: str | Path, sensor: str | None = None) -> ReferenceFrame:
    """The extrinsic and clock offset of ``sensor`` from a configuration or a ``vind
    calibrate`` result (``parameters.sensors.<sensor>.extrinsic`` and ``time_offset_s``;
    ``extends`` is followed).

    Args:
        path: the YAML file.
        sensor: the reference sensor's name; may be left out when the file's sensors with a
            non-identity extrinsic or a clock offset are exactly one.

    Raises:
        ConfigError: unreadable file, no such sensor (the sensors are listed), an invalid
            extrinsic (with file:line:col).
    """
    from vind.config.schema import Extrinsic
    from vind.config.source import config_error, load_document

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read the extrinsic's file: {err}") from err
    doc, problems = load_document(text, str(p), p.resolve().parent, path=p.resolve())
    if problems:
        raise config_error([str(pr) for pr in problems], "extrinsic's file")
    sensors = doc.get(("parameters", "sensors"))
    if not isinstance(sensors, dict) or not sensors:
        raise ConfigError(
            f"{p}: expected parameters.sensors.<name>.extrinsic (a configuration or a vind "
            "calibrate result), found no parameters.sensors"
        )
    if sensor is None:
        moved = [
            name
            for name, entry in sensors.items()
            if isinstance(entry, dict)
            and (entry.get("time_offset_s", 0.0) or _non_identity(entry.get("extrinsic")))
        ]
        if len(moved) != 1:
            raise ConfigError(
                f"{p}: name the reference sensor (FILE:SENSOR); sensors: {', '.join(sensors)}"
            )
        sensor = moved[0]
    if sensor not in sensors or not isinstance(sensors[sensor], dict):
        raise ConfigError(
            f"{p}: no parameters.sensors.{sensor}; sensors: {', '.join(map(str, sensors))}"
        )
    entry = sensors[sensor]
    key = ("parameters", "sensors", sensor)
    try:
        ext = Extrinsic.model_validate(entry.get("extrinsic") or {})
    except ValueError as err:
        m = doc.mark((*key, "extrinsic"))
        raise ConfigError(
            f"parameters.sensors.{sensor}.extrinsic ({m.file}:{m.line}:{m.column}): {err}"
        ) from err
    offset = entry.get("time_offset_s", 0.0)
    if not isinstance(offset, int | float) or isinstance(offset, bool) or not math.isfinite(offset):
        m = doc.mark((*key, "time_offset_s"))
        raise ConfigError(
            f"parameters.sensors.{sensor}.time_offset_s ({m.file}:{m.line}:{m.column}): "
            f"expected a number of seconds, got {offset!r}"
        )
    tx, ty, tz = (float(v) for v in ext.translation)
    return ReferenceFrame((tx, ty, tz), ext.q_wxyz, float(offset), f"{p}:{sensor}")


def _non_identity(extrinsic: object) -> bool:
    if not isinstance(extrinsic, dict):
        return False
    t = extrinsic.get("translation", [0, 0, 0])
    q = extrinsic.get("rotation_wxyz", [1, 0, 0, 0])
    e = extrinsic.get("rotation_euler_zyx_deg", [0, 0, 0])
    return bool(list(t) != [0, 0, 0] or list(q) != [1, 0, 0, 0] or list(e or [0, 0, 0]) != [0] * 3)


def sensor_trajectory(estimate: PoseTrajectory, frame: ReferenceFrame) -> PoseTrajectory:
    """The reference sensor's trajectory implied by an estimate of the body:
    p_s = p + R_wb t_bs, q_ws = q_wb ⊗ q_bs.

    Raises:
        InteropError: the extrinsic has a lever arm or a rotation but the estimate has no
            orientation to carry it.
    """
    if frame.is_identity:
        return estimate
    if estimate.q_wxyz is None:
        raise InteropError(
            f"{estimate.name}: the estimate has no orientation, so the reference sensor's "
            f"extrinsic ({frame.source}) cannot be applied"
        )
    R_wb = matrix_from_quat(estimate.q_wxyz)
    p = estimate.position_m + R_wb @ np.array(frame.translation_m)
    q = quat_normalize(quat_multiply(estimate.q_wxyz, np.array(frame.q_wxyz)))
    return PoseTrajectory(estimate.stamps_ns, p, q, estimate.name)


def body_positions(sensor: PoseTrajectory, frame: ReferenceFrame, q_ws: FloatArray) -> FloatArray:
    """(N, 3) the body positions behind sensor poses: p_b = p_s − R_ws R_bsᵀ t_bs, with the
    sensor orientations ``q_ws`` (N, 4) given (the sensor's own, or an estimate's)."""
    R_ws = matrix_from_quat(q_ws)
    lever = frame.rotation.T @ np.array(frame.translation_m)
    out: FloatArray = sensor.position_m - R_ws @ lever
    return out


def projected(
    trajectory: PoseTrajectory, *, horizontal: bool = False, orientation: bool = True
) -> PoseTrajectory:
    """The trajectory with z set to 0 (``horizontal``: scores in the x-y plane, as against a
    GNSS track whose height is noisy) and/or without its orientation (``orientation=False``:
    a reference whose heading is not the body's, as Plaza 2's)."""
    if not horizontal and (orientation or trajectory.q_wxyz is None):
        return trajectory
    p = np.array(trajectory.position_m)
    if horizontal:
        p[:, 2] = 0.0
    q = trajectory.q_wxyz if orientation else None
    return PoseTrajectory(trajectory.stamps_ns, p, q, trajectory.name)


def parse_datum(text: str) -> tuple[float, float, float]:
    """``LAT,LON[,ALT]`` (deg, deg, m above the ellipsoid).

    Raises:
        ConfigError: not 2 or 3 finite numbers.
    """
    try:
        v = [float(s) for s in text.split(",")]
    except ValueError as err:
        raise ConfigError(f"datum {text!r}: expected LAT,LON[,ALT] numbers") from err
    if len(v) not in (2, 3) or not all(math.isfinite(x) for x in v):
        raise ConfigError(f"datum {text!r}: expected LAT,LON[,ALT] (deg, deg, m)")
    if not (abs(v[0]) <= 90 and abs(v[1]) <= 180):
        raise ConfigError(
            f"datum {text!r}: expected a latitude in [-90, 90] deg and a longitude in "
            "[-180, 180] deg"
        )
    return (v[0], v[1], v[2] if len(v) == 3 else 0.0)


def _truth_trajectory(path: Path, name: str | None) -> PoseTrajectory | None:
    """The ``#truth`` stream of a recording a registered reader opens, or ``None``."""
    from vind.interop import open_recording, reader_specs

    if not any(spec.probe(path) for spec in reader_specs()):
        return None
    rec = open_recording(path)
    truths = sorted(k for k in rec.streams if k.endswith("#truth"))
    if not truths:
        return None
    if len(truths) > 1:
        raise InteropError(
            f"{path}: {len(truths)} ground-truth streams ({', '.join(truths)}); name one file"
        )
    b = rec.stream(truths[0])
    xyz = np.column_stack([b.values[:, 0], b.values[:, 1], np.zeros(len(b))])
    q = None
    if np.all(np.asarray(b.mask) & 0b100) and np.all(np.isfinite(b.values[:, 2])):
        q = quat_from_euler_zyx(b.values[:, 2], 0.0, 0.0)
    label = name if name is not None else truths[0].removesuffix("#truth")
    return PoseTrajectory.from_unsorted(b.stamps_ns, xyz, q, label)


def _labyrinth_gt(path: Path, name: str | None) -> PoseTrajectory:
    stamps: list[float] = []
    xy: list[tuple[float, float]] = []
    with path.open(encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            words = line.split()
            if not words:
                continue
            if words[0] != "point2" or len(words) < 4:
                raise InteropError(
                    f"{path}:{lineno}: expected 'point2 t x y ...', got {line.strip()[:60]!r}"
                )
            try:
                stamps.append(float(words[1]))
                xy.append((float(words[2]), float(words[3])))
            except ValueError as err:
                raise InteropError(f"{path}:{lineno}: {err}") from err
    if not stamps:
        raise InteropError(f"{path}: no point2 lines")
    t_ns = np.round(np.array(stamps) * 1e9).astype(np.int64)
    a = np.array(xy)
    xyz = np.column_stack([a, np.zeros(len(a))])
    return PoseTrajectory.from_unsorted(t_ns, xyz, None, name or path.stem)


def _navsatfix(
    path: Path, topic: str | None, datum: tuple[float, float, float] | None, name: str | None
) -> PoseTrajectory:
    from vind.interop import open_recording
    from vind.observers import EnuDatum, enu_from_geodetic

    rec = open_recording(path)
    if not rec.gnss:
        raise InteropError(f"{path}: no sensor_msgs/NavSatFix topic to use as the reference")
    if topic is None:
        if len(rec.gnss) > 1:
            raise InteropError(
                f"{path}: several NavSatFix topics ({', '.join(rec.gnss)}); name one (--topic)"
            )
        topic = next(iter(rec.gnss))
    if topic not in rec.gnss:
        raise InteropError(
            f"{path}: no NavSatFix topic {topic!r}; NavSatFix topics: {', '.join(rec.gnss)}"
        )
    fixes = rec.gnss[topic]
    ok = (fixes.status >= 0) & np.all(np.isfinite(fixes.lat_lon_alt), axis=1)
    if not np.any(ok):
        raise InteropError(f"{path}: {topic}: no valid fix")
    lla = fixes.lat_lon_alt[ok]
    origin = EnuDatum(*(datum if datum is not None else tuple(float(v) for v in lla[0])))
    enu = enu_from_geodetic(lla[:, 0], lla[:, 1], lla[:, 2], origin)
    return PoseTrajectory.from_unsorted(fixes.stamps_ns[ok], enu, None, name or topic)


def read_reference(
    path: str | Path,
    *,
    name: str | None = None,
    topic: str | None = None,
    datum: tuple[float, float, float] | None = None,
) -> PoseTrajectory:
    """Read a reference trajectory in any of the data sets' formats (see the module docs).

    Args:
        path: the file or folder.
        name: the trajectory's name (default: from the file).
        topic: a bag's NavSatFix topic (default: its only one).
        datum: the ENU origin for NavSatFix (lat, lon, alt); default the first valid fix.

    Raises:
        InteropError: missing, unreadable or malformed, or ambiguous (several references).
    """
    p = Path(path)
    if not p.exists():
        raise InteropError(f"{p}: no such file or directory")
    if (p.is_file() and p.suffix.lower() in _ROS_BAG_SUFFIXES) or (
        p.is_dir() and (p / "metadata.yaml").is_file()
    ):
        return _navsatfix(p, topic, datum, name)
    from vind.interop.ranges import first_word

    if p.is_file() and first_word(p) == "point2":
        return _labyrinth_gt(p, name)
    if p.is_file() and p.suffix.lower() in (".tum", ".txt", ".csv"):
        return read_trajectory(p, name)
    if p.is_dir() and ((p / "data.csv").is_file() or any(p.glob("*/data.csv"))):
        return read_trajectory(p, name)  # an ASL folder: its ground truth or pose sensor
    truth = _truth_trajectory(p, name)
    if truth is not None:
        return truth
    return read_trajectory(p, name)
