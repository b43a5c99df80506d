"""A timed sequence of poses: the unit the evaluation and plotting tools work on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import GeometryError
from vind.geometry import FloatArray, euler_zyx_from_quat, quat_normalize
from vind.tools.errors import EvaluationError

__all__ = ["PoseTrajectory", "display_name"]

IntArray = NDArray[np.int64]


def _readonly(a: NDArray[np.generic]) -> NDArray[np.generic]:
    a = np.array(a, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class PoseTrajectory:
    """Poses of a body in a world frame at strictly increasing stamps.

    Immutable; the arrays are read-only copies and the quaternions are normalised.

    Attributes:
        stamps_ns: (N,) int64 stamps, strictly increasing.
        position_m: (N, 3) body positions in the world frame.
        q_wxyz: (N, 4) body orientations ``q_world_body`` (w, x, y, z), or ``None`` for a
            position-only trajectory (e.g. a laser tracker).
        name: label used in reports and legends.
    """

    stamps_ns: IntArray
    position_m: FloatArray
    q_wxyz: FloatArray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        label = self.name or "trajectory"
        t = np.asarray(self.stamps_ns)
        if t.ndim != 1 or not (np.issubdtype(t.dtype, np.integer) or t.size == 0):
            raise EvaluationError(
                f"{label}: stamps_ns: expected a 1-D array of integer nanoseconds, got "
                f"shape {t.shape} dtype {t.dtype}"
            )
        t = t.astype(np.int64)
        n = t.shape[0]
        p = np.asarray(self.position_m, dtype=np.float64)
        if p.shape != (n, 3):
            raise EvaluationError(
                f"{label}: position_m: expected shape ({n}, 3) for {n} stamps, got {p.shape}"
            )
        if not np.all(np.isfinite(p)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(p), axis=1))[0])
            raise EvaluationError(f"{label}: position_m[{bad}] is not finite: {p[bad]}")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise EvaluationError(
                f"{label}: stamps_ns must increase strictly; sample {k + 1} ({t[k + 1]} ns) "
                f"follows {t[k]} ns (use PoseTrajectory.from_unsorted to sort and drop duplicates)"
            )
        q: FloatArray | None = None
        if self.q_wxyz is not None:
            qa = np.asarray(self.q_wxyz, dtype=np.float64)
            if qa.shape != (n, 4):
                raise EvaluationError(
                    f"{label}: q_wxyz: expected shape ({n}, 4) for {n} stamps, got {qa.shape}"
                )
            try:
                q = quat_normalize(qa) if n else qa
            except GeometryError as err:
                raise EvaluationError(f"{label}: q_wxyz: {err}") from err
        object.__setattr__(self, "stamps_ns", _readonly(t))
        object.__setattr__(self, "position_m", _readonly(p))
        object.__setattr__(self, "q_wxyz", None if q is None else _readonly(q))

    @classmethod
    def from_unsorted(
        cls,
        stamps_ns: ArrayLike,
        position_m: ArrayLike,
        q_wxyz: ArrayLike | None = None,
        name: str = "",
    ) -> PoseTrajectory:
        """Builds a trajectory from samples in any order: sorts by stamp (stable) and keeps the
        last sample of each repeated stamp."""
        t = np.asarray(stamps_ns, dtype=np.int64).reshape(-1)
        p = np.asarray(position_m, dtype=np.float64)
        q = None if q_wxyz is None else np.asarray(q_wxyz, dtype=np.float64)
        order = np.argsort(t, kind="stable")
        ts = t[order]
        keep = np.ones(ts.shape[0], dtype=bool)
        keep[:-1] = ts[1:] != ts[:-1]  # the last of a run of equal stamps
        idx = order[keep]
        if p.shape[:1] != t.shape or (q is not None and q.shape[:1] != t.shape):
            return cls(t, p, q, name)  # let the constructor report the shapes
        return cls(t[idx], p[idx], None if q is None else q[idx], name)

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    @property
    def has_orientation(self) -> bool:
        """Whether the trajectory carries orientations."""
        return self.q_wxyz is not None

    @property
    def t_s(self) -> FloatArray:
        """(N,) stamps in float seconds (about 0.1 µs resolution for epoch stamps)."""
        return self.stamps_ns.astype(np.float64) * 1e-9

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample (s); 0 for fewer than two samples."""
        return float(self.stamps_ns[-1] - self.stamps_ns[0]) * 1e-9 if len(self) > 1 else 0.0

    @property
    def yaw_rad(self) -> FloatArray:
        """(N,) heading: the ZYX yaw of the orientations, in [-π, π).

        Raises:
            EvaluationError: the trajectory has no orientation.
        """
        q = self.orientation()
        return np.asarray(euler_zyx_from_quat(q)[0]) if len(self) else np.zeros(0)

    def orientation(self) -> FloatArray:
        """(N, 4) orientations; raises :class:`EvaluationError` for a position-only trajectory."""
        if self.q_wxyz is None:
            raise EvaluationError(f"{self.name or 'trajectory'}: has no orientation")
        return self.q_wxyz

    def path_length_m(self) -> FloatArray:
        """(N,) distance travelled along the path from the first sample (m)."""
        if len(self) == 0:
            return np.zeros(0)
        steps = np.linalg.norm(np.diff(self.position_m, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def subset(self, index: ArrayLike) -> PoseTrajectory:
        """The samples at ``index`` (increasing integer indices or a boolean mask)."""
        i = np.asarray(index)
        q = None if self.q_wxyz is None else self.q_wxyz[i]
        return PoseTrajectory(self.stamps_ns[i], self.position_m[i], q, self.name)

    def renamed(self, name: str) -> PoseTrajectory:
        """The same poses under another name."""
        return PoseTrajectory(self.stamps_ns, self.position_m, self.q_wxyz, name)


def display_name(trajectory: PoseTrajectory, default: str) -> str:
    """The trajectory's name for messages, or ``default`` when it has none."""
    return trajectory.name or default
