"""TUM trajectory files: one line per pose, ``t x y z qx qy qz qw`` with t in seconds.

The format of the TUM RGB-D benchmark, read by evo and most trajectory tools. Note its
quaternion order (x, y, z, w); Vind converts at this boundary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import InteropError

__all__ = ["read_tum", "write_tum"]


def write_tum(
    path: str | Path, stamps_ns: ArrayLike, position_m: ArrayLike, q_wxyz: ArrayLike
) -> None:
    """Write a TUM file.

    Args:
        path: output file.
        stamps_ns: (N,) int64 stamps.
        position_m: (N, 3) positions.
        q_wxyz: (N, 4) orientations (w, x, y, z).
    """
    t = np.asarray(stamps_ns, dtype=np.int64)
    p = np.asarray(position_m, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q_wxyz, dtype=np.float64).reshape(-1, 4)
    if not t.shape[0] == p.shape[0] == q.shape[0]:
        raise InteropError(
            f"{path}: expected as many stamps, positions and quaternions, got "
            f"{t.shape[0]}, {p.shape[0]}, {q.shape[0]}"
        )
    # seconds with 9 decimals, exact from the integer nanoseconds
    secs = [f"{s // 1_000_000_000}.{s % 1_000_000_000:09d}" for s in t.tolist()]
    body = np.hstack([p, q[:, [1, 2, 3, 0]]])
    lines = [
        f"{s} " + " ".join(f"{v:.9g}" for v in row)
        for s, row in zip(secs, body.tolist(), strict=True)
    ]
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""), encoding="utf-8")


def read_tum(
    path: str | Path,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Read a TUM file: (stamps_ns (N,), position_m (N, 3), q_wxyz (N, 4))."""
    stamps: list[int] = []
    rows: list[list[float]] = []
    for lineno, line in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = text.split()
        if len(parts) != 8:
            raise InteropError(
                f"{path}:{lineno}: expected 8 columns 't x y z qx qy qz qw', got {len(parts)}"
            )
        sec, _, frac = parts[0].partition(".")
        try:
            stamps.append(int(sec) * 1_000_000_000 + int((frac + "000000000")[:9]))
            rows.append([float(v) for v in parts[1:]])
        except ValueError as err:
            raise InteropError(f"{path}:{lineno}: {err}") from err
    body = np.array(rows, dtype=np.float64).reshape(-1, 7)
    return np.array(stamps, dtype=np.int64), body[:, :3], body[:, [6, 3, 4, 5]]
