"""Reading trajectories for evaluation and plots: TUM files, ASL/EuRoC pose CSVs, replay outputs.

- TUM (``t x y z qx qy qz qw``, t in seconds): any other file (through
  :func:`vind.interop.tum.read_tum`).
- ASL/EuRoC pose CSV: a file whose data lines are comma separated, with a header naming the
  columns: ``#timestamp [ns]``, ``p_RS_R_x [m]``, ``p_RS_R_y``, ``p_RS_R_z`` and optionally
  ``q_RS_w []`` … ``q_RS_z`` (other columns, such as the velocities and biases of EuRoC's
  ``state_groundtruth_estimate0``, are ignored). A folder holding ``data.csv`` reads that file; an
  ASL recording folder reads its ground truth (``state_groundtruth_estimate0``), else its only
  pose sensor.
- A ``vind replay`` output folder: every ``<filter>.tum`` in it, with the standard deviations of
  ``<filter>_state.csv`` (``t_s,<state names>,sigma_<covariance names>``) beside each.

Every failure to read is an :class:`~vind.errors.InteropError` naming the file.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import InteropError
from vind.geometry import FloatArray
from vind.tools.consistency import covariance_from_sigmas
from vind.tools.errors import EvaluationError
from vind.tools.trajectory import PoseTrajectory

__all__ = [
    "StateTable",
    "read_asl_poses",
    "read_state_csv",
    "read_trajectories",
    "read_trajectory",
    "state_csv_for",
    "trajectory_files",
]

log = logging.getLogger(__name__)

_GROUND_TRUTH = "state_groundtruth_estimate0"
_POS = tuple(f"p_RS_R_{a}" for a in "xyz")
_QUAT = tuple(f"q_RS_{a}" for a in "wxyz")


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise InteropError(f"{path}: not a text file ({err.reason} at byte {err.start})") from err
    except OSError as err:
        raise InteropError(f"{path}: cannot read: {err.strerror or err}") from err


def _exists(path: Path) -> None:
    if not path.exists():
        raise InteropError(f"{path}: no such file or directory")


def _first_data_line(text: str) -> str | None:
    for line in text.splitlines():
        s = line.strip()
        if s and not s.startswith("#"):
            return s
    return None


def _build(
    path: Path, stamps: ArrayLike, pos: ArrayLike, q: ArrayLike | None, name: str
) -> PoseTrajectory:
    try:
        traj = PoseTrajectory.from_unsorted(stamps, pos, q, name)
    except EvaluationError as err:
        raise InteropError(f"{path}: {err}") from err
    if len(traj) == 0:
        raise InteropError(f"{path}: no poses in the file")
    n_in = int(np.asarray(stamps).shape[0])
    if len(traj) < n_in:
        log.warning("%s: dropped %d samples with repeated stamps", path, n_in - len(traj))
    return traj


# --- ASL / EuRoC ---------------------------------------------------------------------------------


def _asl_header(path: Path, lines: list[str]) -> tuple[int, list[str]]:
    """(index of the header line, column names without units)."""
    at = next((k for k, ln in enumerate(lines) if ln.strip()), 0)
    first = lines[at].strip() if lines else ""
    names = [re.sub(r"\s*\[.*?\]\s*$", "", c).strip() for c in first.lstrip("#").split(",")]
    if not names or names[0].lower() not in ("timestamp", "time", "t", "stamp", "stamp_ns"):
        raise InteropError(
            f"{path}:{at + 1}: expected an ASL header '#timestamp [ns],p_RS_R_x [m],...', got "
            f"{first[:80]!r}"
        )
    return at, names


def _asl_pose_csv(folder: Path) -> Path:
    """The pose CSV of a folder: its data.csv, else the recording's ground truth / pose sensor."""
    own = folder / "data.csv"
    if own.is_file():
        return own
    gt = folder / _GROUND_TRUTH / "data.csv"
    if gt.is_file():
        return gt
    poses = []
    for csv in sorted(folder.glob("*/data.csv")):
        try:
            with csv.open(encoding="utf-8") as f:
                header = f.readline()
        except (OSError, UnicodeDecodeError):
            continue
        if "p_RS_R_x" in header:
            poses.append(csv)
    if len(poses) == 1:
        return poses[0]
    if not poses:
        raise InteropError(f"{folder}: no trajectory here (no *.tum, no <sensor>/data.csv poses)")
    raise InteropError(
        f"{folder}: several pose sensors ({', '.join(p.parent.name for p in poses)}); "
        "name the one to use (<folder>/<sensor>/data.csv)"
    )


def read_asl_poses(path: str | Path, name: str | None = None) -> PoseTrajectory:
    """Read an ASL/EuRoC pose CSV (or the folder holding it).

    Args:
        path: ``data.csv``, a sensor folder holding it, or an ASL recording folder (its
            ``state_groundtruth_estimate0``, else its only pose sensor).
        name: the trajectory's name (default: the sensor folder's name).

    Returns:
        Positions ``p_RS_R`` (m) and, when the file has them, orientations ``q_RS`` (w, x, y, z).

    Raises:
        InteropError: missing or unreadable file, no ``p_RS_R_*`` columns, malformed rows.
    """
    p = Path(path)
    _exists(p)
    csv = _asl_pose_csv(p) if p.is_dir() else p
    lines = _read_text(csv).splitlines()
    at, cols = _asl_header(csv, lines)
    idx = {c: i for i, c in enumerate(cols)}
    missing = [c for c in _POS if c not in idx]
    if missing:
        raise InteropError(
            f"{csv}:{at + 1}: expected position columns {', '.join(_POS)}; missing "
            f"{', '.join(missing)} (columns: {', '.join(cols)})"
        )
    has_q = all(c in idx for c in _QUAT)
    stamps: list[int] = []
    rows: list[list[float]] = []
    want = [idx[c] for c in (*_POS, *(_QUAT if has_q else ()))]
    for lineno, line in enumerate(lines[at + 1 :], at + 2):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [v.strip() for v in s.split(",")]
        if len(parts) < len(cols):
            raise InteropError(
                f"{csv}:{lineno}: expected {len(cols)} comma-separated columns, got {len(parts)}"
            )
        try:
            stamps.append(int(parts[0]))
            rows.append([float(parts[k]) for k in want])
        except ValueError as err:
            raise InteropError(f"{csv}:{lineno}: {err}") from err
    body = np.array(rows, dtype=np.float64).reshape(-1, len(want))
    label = name if name is not None else (csv.parent.name if csv.name == "data.csv" else csv.stem)
    q = body[:, 3:7] if has_q else None
    return _build(csv, np.array(stamps, dtype=np.int64), body[:, :3], q, label)


# --- any trajectory -------------------------------------------------------------------------------


def _read_tum(path: Path, name: str) -> PoseTrajectory:
    from vind.interop.tum import read_tum

    try:
        stamps, pos, q = read_tum(path)
    except UnicodeDecodeError as err:
        raise InteropError(f"{path}: not a text file ({err.reason} at byte {err.start})") from err
    except OSError as err:
        raise InteropError(f"{path}: cannot read: {err.strerror or err}") from err
    return _build(path, stamps, pos, q, name)


def trajectory_files(path: str | Path) -> list[Path]:
    """The trajectory files a path stands for: a folder holding ``*.tum`` files (a replay
    output) gives all of them, sorted; anything else gives itself.

    Raises:
        InteropError: the path does not exist.
    """
    p = Path(path)
    _exists(p)
    if p.is_dir():
        tums = sorted(q for q in p.glob("*.tum") if q.is_file())
        if tums:
            return tums
    return [p]


def read_trajectory(path: str | Path, name: str | None = None) -> PoseTrajectory:
    """Read one trajectory: a TUM file, an ASL/EuRoC pose CSV, or a folder holding exactly one
    of them (see the module docstring).

    Args:
        path: the file or folder.
        name: the trajectory's name (default: the file's stem, or the ASL sensor's name).

    Raises:
        InteropError: missing, unreadable or malformed, or a folder with several trajectories.
    """
    p = Path(path)
    files = trajectory_files(p)
    if len(files) > 1:
        raise InteropError(
            f"{p}: a folder with {len(files)} trajectories "
            f"({', '.join(f.name for f in files)}); name one"
        )
    f = files[0]
    if f.is_dir():
        return read_asl_poses(f, name)
    first = _first_data_line(_read_text(f))
    if first is not None and "," in first:
        return read_asl_poses(f, name)
    return _read_tum(f, name if name is not None else f.stem)


def read_trajectories(path: str | Path) -> list[PoseTrajectory]:
    """Every trajectory a path stands for (:func:`trajectory_files`), named by file stem."""
    return [read_trajectory(f) for f in trajectory_files(path)]


# --- replay state CSV -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StateTable:
    """A ``<filter>_state.csv`` written by ``vind replay``.

    Attributes:
        path: the file.
        t_s: (N,) stamps (s). ``vind replay`` writes them with 9 significant digits, so epoch
            stamps are coarse: pair rows with the TUM file's poses by row, not by time.
        names: the state names.
        values: (N, n) the states.
        sigma_names: the covariance component names (without ``sigma_``).
        sigmas: (N, m) their standard deviations.
    """

    path: Path
    t_s: FloatArray
    names: tuple[str, ...]
    values: FloatArray
    sigma_names: tuple[str, ...]
    sigmas: FloatArray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def column(self, name: str) -> FloatArray:
        """(N,) the state component ``name``."""
        if name not in self.names:
            raise InteropError(f"{self.path}: no state {name!r}; states: {', '.join(self.names)}")
        out: FloatArray = self.values[:, self.names.index(name)]
        return out

    def sigma(self, name: str) -> FloatArray:
        """(N,) the standard deviation of covariance component ``name``."""
        if name not in self.sigma_names:
            raise InteropError(
                f"{self.path}: no sigma_{name}; covariance components: "
                f"{', '.join(self.sigma_names)}"
            )
        out: FloatArray = self.sigmas[:, self.sigma_names.index(name)]
        return out

    def position_axes(self) -> tuple[str, ...]:
        """The names of the position components with a standard deviation: ``(x, y, z)``,
        ``(px, py, pz)`` or ``(x, y)``; ``()`` if none."""
        for axes in (("x", "y", "z"), ("px", "py", "pz"), ("x", "y")):
            if all(a in self.sigma_names for a in axes):
                return axes
        return ()

    def position_covariance(self) -> FloatArray:
        """(N, d, d) diagonal position covariances (m²) from the standard deviations, d = 3 or
        2 (see :meth:`position_axes`); the file keeps no correlations.

        Raises:
            InteropError: the file has no position standard deviations.
        """
        axes = self.position_axes()
        if not axes:
            raise InteropError(
                f"{self.path}: no position standard deviations (sigma_x, sigma_y or sigma_px, "
                f"sigma_py); covariance components: {', '.join(self.sigma_names)}"
            )
        return covariance_from_sigmas(np.column_stack([self.sigma(a) for a in axes]))


def read_state_csv(path: str | Path) -> StateTable:
    """Read a ``<filter>_state.csv`` of ``vind replay``.

    Raises:
        InteropError: missing or unreadable file, unexpected header, malformed rows.
    """
    p = Path(path)
    _exists(p)
    text = _read_text(p)
    lines = text.splitlines()
    header = [c.strip() for c in lines[0].lstrip("#").split(",")] if lines else []
    if not header or header[0] != "t_s":
        got = lines[0][:80] if lines else ""
        raise InteropError(f"{p}:1: expected a header 't_s,<states>,sigma_<...>', got {got!r}")
    rows: list[list[float]] = []
    for lineno, line in enumerate(lines[1:], 2):
        s = line.strip()
        if not s:
            continue
        parts = s.split(",")
        if len(parts) != len(header):
            raise InteropError(
                f"{p}:{lineno}: expected {len(header)} columns as the header, got {len(parts)}"
            )
        try:
            rows.append([float(v) for v in parts])
        except ValueError as err:
            raise InteropError(f"{p}:{lineno}: {err}") from err
    data = np.array(rows, dtype=np.float64).reshape(-1, len(header))
    sig = [k for k, c in enumerate(header) if c.startswith("sigma_")]
    val = [k for k, c in enumerate(header) if k > 0 and not c.startswith("sigma_")]
    return StateTable(
        p,
        data[:, 0],
        tuple(header[k] for k in val),
        data[:, val],
        tuple(header[k].removeprefix("sigma_") for k in sig),
        data[:, sig],
    )


def state_csv_for(tum_path: str | Path) -> Path | None:
    """``<stem>_state.csv`` beside a ``<stem>.tum``, if it exists."""
    p = Path(tum_path)
    cand = p.with_name(f"{p.stem}_state.csv")
    return cand if cand.is_file() else None
