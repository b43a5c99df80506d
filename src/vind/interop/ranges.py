"""Range-beacon data sets: wheel odometry plus ranges from the robot's radio to fixed beacons.

Two public formats, each read into a :class:`~vind.interop.recording.Recording` with, for a
data set called ``<name>``:

- ``<name>#twist`` — the odometry as a ``Twist2D`` (vx, vy, yaw_rate) in the body frame;
- ``<name>#truth`` — the ground truth as a ``Pose2D`` (yaw masked out where the data set has
  none), for scoring: do not fuse it;
- ``recording.ranges[<name>]`` — a :class:`~vind.interop.recording.RangeBatch` with the
  beacons' positions.

**CMU Plaza** (J. Djugash et al., "Navigating with Ranging Radios: Five Data Sets with Ground
Truth", CMU RI 2009; ``Plaza1_.mat``, ``Plaza2_.mat``; ``<name>`` is the file stem without its
trailing ``_``): ``GT`` [t, x, y, heading], ``DR`` [t, Δdistance, Δheading] (odometry
increments over the interval ending at t), ``TL`` [id, x, y] (surveyed beacons, planar),
``TD`` [t, sender, receiver, range]. The twist is vx = Δd/Δt, vy = 0 (a wheeled robot),
yaw_rate = Δheading/Δt, stamped at the middle of its interval (the time the mean velocity is
valid at; the first interval is taken as long as the second); its covariance is zero (the
sensor's configured noise applies). A range's beacon is whichever of sender and receiver is a
surveyed beacon (the sender is the robot's radio); rows between two beacons or two unknown
radios are dropped. The ranges have no variance (NaN). In Plaza 2 the ground-truth heading is
opposite to the direction of travel (the robot drives with positive Δd the other way, i.e.
``GT`` heading + π is the odometry's forward axis); it is kept as the file gives it.

**TU Chemnitz Labyrinth** (T. Pfeifer, libRSF ``datasets/Indoor_UWB``, CC BY-SA 4.0): a folder
with ``<name>_Input.txt`` (lines ``range2 t range variance module_x module_y module_id snr`` and
``odom2diff t v_right v_left v_y wheel_distance var_right var_left var_y``) and
``<name>_GT.txt`` (lines ``point2 t x y`` + a zero 2×2 covariance). The beacons are the UWB
modules at the positions the range lines give. The odometry becomes

    vx = (v_r + v_l) / 2,    vy = v_y,    yaw_rate = (v_l − v_r) / (2 · wheel_distance)

with the covariance mapped through that Jacobian. This is *not* the readme's
(v_r − v_l) / wheel_distance: fitted against the ground-truth heading, the yaw rate is
−(v_r − v_l) / 0.159 m (so the file's "wheel distance", 0.0785 m, is half the track, and the
sense of the right/left columns is swapped with respect to the ground truth's right-handed
x, y frame); dead reckoning with the formula above (from the best start heading) stays within
0.15 m of the ground truth over the 30 s run, with the readme's it is 3 m off.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.errors import InteropError, MessageError
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import RangeBatch, Recording
from vind.msg import MessageBatch, MessageKind

__all__ = [
    "LABYRINTH_TRACK_FACTOR",
    "READERS",
    "accepts_labyrinth",
    "accepts_plaza",
    "read_labyrinth",
    "read_plaza",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

#: The Labyrinth's track (distance between the wheels) is this × its ``wheel_distance`` column.
LABYRINTH_TRACK_FACTOR = 2.0
_PLAZA_KEYS = {"DR", "TD", "TL"}


def _ns(t_s: FloatArray) -> NDArray[np.int64]:
    return np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)


# --- CMU Plaza -------------------------------------------------------------------------------


def accepts_plaza(path: Path) -> bool:
    """A MATLAB ``.mat`` file holding ``DR``, ``TD`` and ``TL`` arrays."""
    if not (path.is_file() and path.suffix.lower() == ".mat"):
        return False
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        names = {entry[0] for entry in scipy.io.whosmat(str(path))}
    except (MatReadError, ValueError, OSError, TypeError):  # not a MATLAB file after all
        return False
    return names >= _PLAZA_KEYS


def _array(data: dict[str, object], key: str, cols: int, path: Path) -> FloatArray:
    if key not in data:
        raise InteropError(f"{path}: expected an array {key!r} in the .mat file")
    a = np.asarray(data[key], dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != cols:
        raise InteropError(f"{path}: {key}: expected an N×{cols} array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        row = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
        raise InteropError(f"{path}: {key}[{row}]: expected finite values, got {a[row].tolist()}")
    return a


def read_plaza(path: Path) -> Recording:
    """Read a CMU Plaza ``.mat`` file (see the module docs for what it becomes)."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        data = scipy.io.loadmat(str(path))
    except (MatReadError, ValueError, OSError, TypeError) as err:
        raise InteropError(f"{path}: cannot read the .mat file: {err}") from err
    name = path.stem.rstrip("_") or path.stem
    rec = Recording(str(path))
    dr = _array(data, "DR", 3, path)
    td = _array(data, "TD", 4, path)
    tl = _array(data, "TL", 3, path)
    # odometry increments -> twist at the middle of each interval
    order = np.argsort(dr[:, 0], kind="stable")
    dr = dr[order]
    t = dr[:, 0]
    if len(t) < 2:
        raise InteropError(f"{path}: DR: expected at least 2 odometry rows, got {len(t)}")
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    ok = dt > 0
    if not ok.all():
        log.warning("%s: DR: %d rows with a repeated stamp dropped", path, int((~ok).sum()))
    dt, dr = dt[ok], dr[ok]
    mid = dr[:, 0] - dt / 2
    values = np.column_stack([dr[:, 1] / dt, np.zeros(len(dt)), dr[:, 2] / dt])
    rec.streams[f"{name}#twist"] = MessageBatch.build(
        MessageKind.TWIST2D, _ns(mid), values, np.zeros((3, 3)), frame_id="base_link",
        source_id=name,
    )  # fmt: skip
    if "GT" in data:
        gt = _array(data, "GT", 4, path)
        yaw = np.angle(np.exp(1j * gt[:, 3]))
        rec.streams[f"{name}#truth"] = MessageBatch.build(
            MessageKind.POSE2D, _ns(gt[:, 0]), np.column_stack([gt[:, 1:3], yaw]),
            np.zeros((3, 3)), frame_id="world", source_id=name,
        )  # fmt: skip
    # ranges: the beacon is whichever end of the pair is surveyed
    beacon_ids = tl[:, 0].astype(np.int64)
    if len(set(beacon_ids.tolist())) != len(beacon_ids):
        raise InteropError(f"{path}: TL: expected each beacon id once, got {beacon_ids.tolist()}")
    sender, receiver = td[:, 1].astype(np.int64), td[:, 2].astype(np.int64)
    s_is, r_is = np.isin(sender, beacon_ids), np.isin(receiver, beacon_ids)
    keep = s_is ^ r_is
    if not keep.all():
        log.info(
            "%s: TD: %d ranges not between the robot and a surveyed beacon dropped",
            path,
            int((~keep).sum()),
        )
    beacon = np.where(r_is, receiver, sender)[keep]
    radios = sorted(set(np.where(r_is, sender, receiver)[keep].tolist()))
    rec.ranges[name] = RangeBatch.build(
        _ns(td[keep, 0]),
        td[keep, 3],
        np.nan,
        beacon,
        {int(row[0]): (float(row[1]), float(row[2])) for row in tl},
        frame_id="radio" + "_".join(str(r) for r in radios),
        source=f"{path}: TD",
    )
    return rec


# --- TU Chemnitz Labyrinth -------------------------------------------------------------------

_LAB_KINDS = ("range2", "odom2diff", "point2")


def first_word(path: Path) -> str:
    """The first word of a text file ('' when empty or unreadable): the Labyrinth's files say
    what they hold there (``range2``, ``odom2diff``, ``point2``)."""
    try:
        with path.open(encoding="utf-8") as f:
            for line in f:
                if line.strip():
                    return line.split()[0]
    except (OSError, UnicodeDecodeError):
        return ""
    return ""


def _inputs(path: Path) -> list[Path]:
    if path.is_file():
        return [path] if path.name.endswith("_Input.txt") else []
    if not path.is_dir():
        return []
    return sorted(path.glob("*_Input.txt"))


def accepts_labyrinth(path: Path) -> bool:
    """A folder with a ``*_Input.txt`` of range2/odom2diff lines, or such a file."""
    return any(first_word(p) in _LAB_KINDS[:2] for p in _inputs(path))


def _parse(path: Path) -> dict[str, list[tuple[int, list[float]]]]:
    """Lines by kind: (line number, numbers)."""
    want = {"range2": 6, "odom2diff": 8, "point2": 3}
    out: dict[str, list[tuple[int, list[float]]]] = {k: [] for k in want}
    with path.open(encoding="utf-8") as f:
        for no, line in enumerate(f, start=1):
            words = line.split()
            if not words:
                continue
            kind = words[0]
            if kind not in want:
                raise InteropError(
                    f"{path}:{no}: expected a line starting with one of "
                    f"{', '.join(_LAB_KINDS)}, got {kind!r}"
                )
            try:
                numbers = [float(w) for w in words[1:]]
            except ValueError as err:
                raise InteropError(f"{path}:{no}: {kind}: expected numbers: {err}") from None
            if len(numbers) < want[kind]:
                raise InteropError(
                    f"{path}:{no}: {kind}: expected at least {want[kind]} numbers, got "
                    f"{len(numbers)}"
                )
            if not all(np.isfinite(numbers)):
                raise InteropError(f"{path}:{no}: {kind}: expected finite numbers, got {words}")
            out[kind].append((no, numbers))
    return out


def _odometry(path: Path, rows: list[tuple[int, list[float]]], name: str) -> MessageBatch:
    a = np.array([r[1][:8] for r in rows], dtype=np.float64)
    t, v_r, v_l, v_y, half = a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4]
    bad = np.flatnonzero(half <= 0)
    if bad.size:
        no = rows[int(bad[0])][0]
        raise InteropError(
            f"{path}:{no}: odom2diff: expected a wheel distance > 0 m, got {half[bad[0]]}"
        )
    track = LABYRINTH_TRACK_FACTOR * half
    values = np.column_stack([(v_r + v_l) / 2, v_y, (v_l - v_r) / track])
    n = len(t)
    J = np.zeros((n, 3, 3))  # ∂(vx, vy, yaw_rate) / ∂(v_r, v_l, v_y)
    J[:, 0, 0] = J[:, 0, 1] = 0.5
    J[:, 1, 2] = 1.0
    J[:, 2, 0] = -1.0 / track
    J[:, 2, 1] = 1.0 / track
    C_in = np.zeros((n, 3, 3))
    for k in range(3):
        C_in[:, k, k] = a[:, 5 + k]
    cov = J @ C_in @ J.transpose(0, 2, 1)
    try:
        return MessageBatch.build(
            MessageKind.TWIST2D, _ns(t), values, 0.5 * (cov + cov.transpose(0, 2, 1)),
            frame_id="base_link", source_id=name,
        )  # fmt: skip
    except MessageError as err:
        raise InteropError(f"{path}: odom2diff: {err}") from err


def _ranges(path: Path, rows: list[tuple[int, list[float]]]) -> RangeBatch:
    a = np.array([r[1][:6] for r in rows], dtype=np.float64)
    ids = a[:, 5]
    if np.any(ids != np.round(ids)):
        no = rows[int(np.flatnonzero(ids != np.round(ids))[0])][0]
        raise InteropError(f"{path}:{no}: range2: expected an integer module id")
    beacons: dict[int, tuple[float, ...]] = {}
    for b in np.unique(ids).astype(np.int64).tolist():
        xy = a[ids == b][:, 3:5]
        spread = float(np.max(np.ptp(xy, axis=0)))
        if spread > 0.01:
            log.warning("%s: module %d moves by %.3f m between lines; using its median", path,
                        b, spread)  # fmt: skip
        med = np.median(xy, axis=0)
        beacons[b] = (float(med[0]), float(med[1]))
    return RangeBatch.build(
        _ns(a[:, 0]), a[:, 1], a[:, 2], ids.astype(np.int64), beacons, frame_id="uwb",
        source=f"{path}: range2",
    )  # fmt: skip


def read_labyrinth(path: Path) -> Recording:
    """Read a Labyrinth folder (every ``<name>_Input.txt`` and its ``<name>_GT.txt``) or one
    ``<name>_Input.txt`` (see the module docs for what it becomes)."""
    files = _inputs(path)
    if not files:
        raise InteropError(f"{path}: expected a *_Input.txt file or a folder holding one")
    rec = Recording(str(path))
    for inp in files:
        name = inp.name.removesuffix("_Input.txt")
        lines = _parse(inp)
        if not lines["odom2diff"] and not lines["range2"]:
            raise InteropError(f"{inp}: expected range2 or odom2diff lines, got none")
        if lines["odom2diff"]:
            rec.streams[f"{name}#twist"] = _odometry(inp, lines["odom2diff"], name)
        if lines["range2"]:
            rec.ranges[name] = _ranges(inp, lines["range2"])
        truth = lines["point2"]
        gt_file = inp.with_name(f"{name}_GT.txt")
        if gt_file.is_file():
            truth = truth + _parse(gt_file)["point2"]
        if truth:
            a = np.array([r[1][:3] for r in truth], dtype=np.float64)
            values = np.column_stack([a[:, 1:3], np.full(len(a), np.nan)])
            rec.streams[f"{name}#truth"] = MessageBatch.build(
                MessageKind.POSE2D, _ns(a[:, 0]), values, np.zeros((3, 3)), 0b011,
                frame_id="world", source_id=name,
            )  # fmt: skip
    return rec


#: The readers of this module, for the registry (:mod:`vind.interop.readers`).
READERS = (
    ReaderSpec("plaza", "a CMU Plaza .mat file with DR/TD/TL arrays", accepts_plaza, read_plaza),
    ReaderSpec(
        "labyrinth",
        "a TU Chemnitz Labyrinth *_Input.txt of range2/odom2diff lines, or its folder",
        accepts_labyrinth,
        read_labyrinth,
    ),
)
