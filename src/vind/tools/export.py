"""Exporting recordings and filter outputs to other tools' formats: MATLAB/Octave, KITTI.

- :func:`export_mat` writes recordings (anything :func:`vind.interop.open_recording` reads) and
  ``vind replay`` output folders into one ``.mat`` file of Vind's layout
  (:mod:`vind.interop.matlab`, ``docs/interop-matlab.md``).
- :func:`write_kitti` writes a trajectory in the KITTI odometry format: one pose per line as
  the 12 numbers of the 3×4 matrix ``[R | t]`` (row-major, ``T_world_body``), and beside it
  ``<stem>.times.txt`` with each pose's stamp in seconds (KITTI's ``times.txt``), since the pose
  file itself has no time.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vind.errors import InteropError
from vind.geometry import matrix_from_quat
from vind.interop.matlab import FilterSeries, write_mat
from vind.interop.recording import Recording
from vind.tools.io import read_state_csv, read_trajectory, state_csv_for, trajectory_files
from vind.tools.trajectory import PoseTrajectory

__all__ = ["export_mat", "filter_series", "kitti_times_path", "write_kitti"]


def filter_series(tum: str | Path) -> FilterSeries:
    """A ``vind replay`` filter output (``<name>.tum`` and its ``<name>_state.csv`` if present).

    Raises:
        InteropError: unreadable files, or a state CSV whose rows do not match the poses.
    """
    p = Path(tum)
    traj = read_trajectory(p)
    csv = state_csv_for(p)
    if csv is None:
        return FilterSeries(traj.name, traj.stamps_ns, traj.position_m, traj.q_wxyz)
    table = read_state_csv(csv)
    if len(table) != len(traj):
        raise InteropError(f"{csv}: {len(table)} rows for the {len(traj)} poses of {p}")
    return FilterSeries(
        traj.name,
        traj.stamps_ns,
        traj.position_m,
        traj.q_wxyz,
        table.names,
        table.values,
        table.sigma_names,
        table.sigmas,
    )


def _is_replay_output(p: Path) -> bool:
    return (p.is_dir() and any(p.glob("*.tum"))) or (p.is_file() and p.suffix == ".tum")


def export_mat(inputs: Sequence[str | Path], output: str | Path) -> tuple[Path, list[str]]:
    """Write recordings and replay outputs into one ``.mat`` file.

    Args:
        inputs: recordings (any readable format) and ``vind replay`` output folders (or
            ``.tum`` files); streams of several recordings must have distinct names.
        output: the ``.mat`` file.

    Returns:
        The file written and a line per struct written (``sensors.imu0_gyro: 23370 Twist3D``).

    Raises:
        InteropError: an unreadable input, two inputs with the same stream or filter name.
    """
    from vind.interop import open_recording

    rec = Recording(", ".join(str(i) for i in inputs))
    filters: list[FilterSeries] = []
    for item in inputs:
        p = Path(item)
        if _is_replay_output(p):
            for tum in trajectory_files(p):
                f = filter_series(tum)
                if any(g.name == f.name for g in filters):
                    raise InteropError(f"{tum}: a second filter named {f.name!r}")
                filters.append(f)
            continue
        part = open_recording(p)
        for group, mine, theirs in (
            ("stream", rec.streams, part.streams),
            ("ranges", rec.ranges, part.ranges),
            ("gnss", rec.gnss, part.gnss),
        ):
            for name, value in theirs.items():
                if name in mine:
                    raise InteropError(f"{p}: a second {group} named {name!r}")
                mine[name] = value  # type: ignore[assignment]
    written = write_mat(output, rec, filters)
    lines = [f"sensors {k}: {len(b)} {b.kind.value}" for k, b in rec.streams.items()]
    lines += [
        f"ranges {k}: {len(r)} ranges to {len(r.beacons)} beacons" for k, r in rec.ranges.items()
    ]
    lines += [f"gnss {k}: {len(g)} fixes" for k, g in rec.gnss.items()]
    lines += [f"filters {f.name}: {f.stamps_ns.shape[0]} estimates" for f in filters]
    return written, lines


def kitti_times_path(path: str | Path) -> Path:
    """``<stem>.times.txt`` beside a KITTI pose file."""
    p = Path(path)
    return p.with_name(f"{p.stem}.times.txt")


def write_kitti(path: str | Path, trajectory: PoseTrajectory) -> tuple[Path, Path]:
    """Write a trajectory as a KITTI pose file and its times file (see the module docs).

    Raises:
        InteropError: the trajectory has no orientation (KITTI poses are full 3×4 matrices),
            or the files cannot be written.
    """
    p = Path(path)
    if trajectory.q_wxyz is None:
        raise InteropError(
            f"{p}: {trajectory.name or 'the trajectory'} has no orientation; a KITTI pose is a "
            "full [R | t] matrix"
        )
    R = matrix_from_quat(trajectory.q_wxyz)
    rows = np.concatenate([R, trajectory.position_m[:, :, None]], axis=2).reshape(-1, 12)
    times = kitti_times_path(p)
    try:
        np.savetxt(p, rows, fmt="%.9e", delimiter=" ")
        np.savetxt(times, trajectory.t_s, fmt="%.9f")
    except OSError as err:
        raise InteropError(f"{p}: cannot write: {err.strerror or err}") from err
    return p, times
