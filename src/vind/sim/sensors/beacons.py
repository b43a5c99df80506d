"""A simulated ultrasound beacon system (Hexamite HX19-like) and its trilateration.

An emitter on the robot (at the mounting's translation, the lever arm) is heard by receivers at
known positions in the world (on the ceiling). Each sample gives one range per receiver::

    ρ_j = |p_e(t) − b_j| + n_j  (+ an outlier u_j with probability p_out),   n_j ~ N(0, σ²)

where ``p_e = p + R r`` is the emitter's world position. Outliers are positive (a reflection
travels a longer path); a range is missing (NaN) with probability ``range_dropout_probability``.

:meth:`UltrasoundBeacons.range_messages` publishes the raw ranges as ``Range`` messages (one per
range heard, the beacon id being the receiver's index); :meth:`UltrasoundBeacons.messages` turns
the ranges into ``Pose2D`` messages (x, y of the
emitter in the world, mask x, y) with :func:`trilaterate_batch`: a weighted Gauss-Newton solve
vectorised over all samples, with a χ² gate and leave-one-out rejection of one outlier. For a
single fix (range bias/scale models, GDOP checks) use :func:`vind.observers.trilaterate`, which
solves the same least-squares problem one sample at a time (the tests check they agree); the
batch version exists because the simulator needs hundreds of fixes per call and outlier
rejection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import ConfigError
from vind.msg import MessageKind, SensorMessage
from vind.sim._messages import build_messages
from vind.sim.sensors.base import FloatArray, Mounting, Samples, SensorBase, frozen
from vind.sim.trajectory import Trajectory

__all__ = [
    "HEXAMITE_EMITTER",
    "LAB_RECEIVERS_M",
    "BeaconRanges",
    "TrilaterationResult",
    "UltrasoundBeacons",
    "hexamite_hx19r",
    "trilaterate_batch",
]

#: Four receivers at the ceiling corners of an 8 m x 6 m lab, 2.8 m high (world frame) [m].
LAB_RECEIVERS_M: tuple[tuple[float, float, float], ...] = (
    (-4.0, -3.0, 2.8),
    (4.0, -3.0, 2.8),
    (4.0, 3.0, 2.8),
    (-4.0, 3.0, 2.8),
)


#: The default emitter mounting of :func:`hexamite_hx19r`: 0.45 m above the body origin.
HEXAMITE_EMITTER = Mounting((0.0, 0.0, 0.45))


@dataclass(frozen=True, eq=False)
class BeaconRanges(Samples):
    """Raw ranges of a beacon system (published samples only).

    Attributes:
        ranges_m: measured range to each receiver [m], (N, k); NaN where missing.
        receivers_m: receiver positions in the world frame [m], (k, 3).
        outlier: which ranges carry an outlier (truth), (N, k).
        emitter_m: the true emitter position in the world frame [m], (N, 3).
    """

    ranges_m: FloatArray
    receivers_m: FloatArray
    outlier: NDArray[np.bool_]
    emitter_m: FloatArray


@dataclass(frozen=True, eq=False)
class TrilaterationResult:
    """Output of :func:`trilaterate_batch` for N range sets.

    Attributes:
        position_m: solved position [m], (N, 3) (z = the given height in 2D mode).
        covariance: covariance of the solved coordinates [m²], (N, d, d), d = 2 or 3.
        used: ranges used in the final solution, (N, k).
        ok: solution accepted (enough ranges, χ² within the gate), (N,).
        chi2: χ² of the final residuals, (N,).
    """

    position_m: FloatArray
    covariance: FloatArray
    used: NDArray[np.bool_]
    ok: NDArray[np.bool_]
    chi2: FloatArray


def _gauss_newton(
    ranges: FloatArray,
    weights: FloatArray,
    receivers: FloatArray,
    p0: FloatArray,
    d: int,
    iterations: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Weighted GN on the first d coordinates of p; returns (p, JᵀWJ, χ²)."""
    p = p0.copy()
    eye = np.eye(d)
    A = np.zeros((p.shape[0], d, d))
    for it in range(iterations + 1):
        diff = p[:, None, :] - receivers[None, :, :]  # (N, k, 3)
        pred = np.linalg.norm(diff, axis=-1)  # (N, k)
        J = diff[..., :d] / np.maximum(pred, 1e-9)[..., None]  # ∂ρ/∂p
        e = np.where(weights > 0.0, ranges - pred, 0.0)  # y = z − h(x)
        A = np.einsum("nki,nk,nkj->nij", J, weights, J)  # JᵀWJ
        g = np.einsum("nki,nk,nk->ni", J, weights, e)  # JᵀW y
        # singular systems (too few ranges) take no step; they are rejected by the caller
        det_ok = np.linalg.det(A) > 1e-12 * np.maximum(1.0, np.abs(A).max(axis=(1, 2))) ** d
        A_safe = np.where(det_ok[:, None, None], A, eye)
        step = np.linalg.solve(A_safe, np.where(det_ok[:, None], g, 0.0)[..., None])[..., 0]
        if it == iterations:
            break
        p[:, :d] += step
    chi2 = (weights * e**2).sum(axis=1)
    return p, A, chi2


def trilaterate_batch(
    ranges_m: ArrayLike,
    receivers_m: ArrayLike,
    *,
    range_sigma_m: float,
    height_m: float | None = None,
    iterations: int = 8,
    gate_probability: float = 0.999,
) -> TrilaterationResult:
    """Positions from ranges to known receivers (weighted Gauss-Newton, vectorised).

    With ``height_m`` the solve is 2D (x, y at the known height, ≥ 3 ranges needed);
    otherwise 3D (≥ 4 ranges; the start point is below the receivers, which picks the solution
    under a ceiling-mounted array). A solution whose χ² exceeds the ``gate_probability``
    quantile is retried without each range in turn (when one range can be spared) and the best
    accepted; otherwise it is rejected (``ok`` False).

    Args:
        ranges_m: (N, k) ranges [m]; NaN = missing.
        receivers_m: (k, 3) receiver positions [m].
        range_sigma_m: σ of a range [m] (> 0).
        height_m: known z of the emitter [m], or None to solve for it.
        iterations: Gauss-Newton iterations.
        gate_probability: χ² gate.
    """
    rho = np.atleast_2d(np.asarray(ranges_m, dtype=np.float64))
    b = np.asarray(receivers_m, dtype=np.float64).reshape(-1, 3)
    if rho.shape[1] != b.shape[0]:
        raise ValueError(
            f"trilaterate_batch: expected ranges of shape (N, {b.shape[0]}), got {rho.shape}"
        )
    if not range_sigma_m > 0.0:
        raise ValueError(f"trilaterate_batch: range_sigma_m expected > 0 m, got {range_sigma_m}")
    n, k = rho.shape
    d = 3 if height_m is None else 2
    valid = np.isfinite(rho)
    w = valid / range_sigma_m**2
    n_valid = valid.sum(axis=1)
    # start: centroid of the receivers heard, at the known height or 1.5 m below them
    cnt = np.maximum(n_valid, 1)[:, None]
    p0 = np.zeros((n, 3))
    p0[:, :2] = (valid[..., None] * b[None, :, :2]).sum(axis=1) / cnt
    p0[:, 2] = b[:, 2].min() - 1.5 if height_m is None else height_m
    p, A, chi2 = _gauss_newton(rho, w, b, p0, d, iterations)
    used = valid.copy()
    dof = n_valid - d

    # the χ² quantile through scipy.special (chi2.ppf(p, k) = chdtri(k, 1 - p)): importing
    # scipy.stats would cost a simulated sensor node most of its start-up
    from scipy.special import chdtri

    def gate(dof: NDArray[np.int64]) -> FloatArray:
        return np.asarray(
            np.where(dof > 0, chdtri(np.maximum(dof, 1), 1.0 - gate_probability), np.inf)
        )

    ok = (dof >= 1) & (chi2 <= gate(dof))
    retry = np.flatnonzero((dof >= 2) & ~ok)
    if retry.size:
        best_chi2 = np.full(retry.size, np.inf)
        best_p = p[retry].copy()
        best_A = A[retry].copy()
        best_used = used[retry].copy()
        for j in range(k):
            w_j = w[retry].copy()
            w_j[:, j] = 0.0
            has_j = valid[retry, j]
            p_j, A_j, c_j = _gauss_newton(rho[retry], w_j, b, p[retry], d, iterations)
            better = has_j & (c_j < best_chi2)
            best_chi2 = np.where(better, c_j, best_chi2)
            best_p[better] = p_j[better]
            best_A[better] = A_j[better]
            best_used[better] = w_j[better] > 0.0
        accept = best_chi2 <= gate(dof[retry] - 1)
        idx = retry[accept]
        p[idx], A[idx], used[idx], chi2[idx] = (
            best_p[accept],
            best_A[accept],
            best_used[accept],
            best_chi2[accept],
        )
        ok[idx] = True
    eye = np.eye(d)
    cov = np.where(ok[:, None, None], np.linalg.inv(np.where(ok[:, None, None], A, eye)), 0.0)
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    return TrilaterationResult(p, cov, used, ok, chi2)


@dataclass(frozen=True, kw_only=True)
class UltrasoundBeacons(SensorBase):
    """An ultrasound emitter on the body and receivers in the world (module docstring).

    The emitter sits at ``mounting.translation_m`` (its rotation does not matter).

    Attributes:
        receivers_m: receiver positions in the world frame [m], k x 3.
        range_sigma_m: σ of the range noise [m].
        outlier_probability: probability that a range carries an outlier.
        outlier_range_m: (low, high) of the uniform positive outlier [m].
        range_dropout_probability: probability that a range is missing.
        trilateration_height_m: known emitter height for the 2D solve of :meth:`messages`,
            or None to solve in 3D.
    """

    KINDS = (MessageKind.POSE2D,)

    receivers_m: tuple[tuple[float, float, float], ...] = LAB_RECEIVERS_M
    range_sigma_m: float = 0.015
    outlier_probability: float = 0.0
    outlier_range_m: tuple[float, float] = (0.1, 1.0)
    range_dropout_probability: float = 0.0
    trilateration_height_m: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        b = np.asarray(self.receivers_m, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] != 3 or b.shape[0] < 3 or not np.isfinite(b).all():
            raise ConfigError(
                f"{self.name}.receivers_m: expected at least 3 finite (x, y, z) positions, "
                f"got {self.receivers_m!r}"
            )
        object.__setattr__(self, "receivers_m", tuple(tuple(float(x) for x in r) for r in b))
        if not self.range_sigma_m > 0.0:
            raise ConfigError(
                f"{self.name}.range_sigma_m: expected > 0 m, got {self.range_sigma_m}"
            )
        for key in ("outlier_probability", "range_dropout_probability"):
            if not 0.0 <= getattr(self, key) < 1.0:
                raise ConfigError(f"{self.name}.{key}: expected [0, 1), got {getattr(self, key)}")
        lo, hi = self.outlier_range_m
        if not 0.0 <= lo <= hi:
            raise ConfigError(
                f"{self.name}.outlier_range_m: expected 0 ≤ low ≤ high, got {self.outlier_range_m}"
            )

    def sample(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> BeaconRanges:
        stamps = self.grid_ns(t0_s, t1_s)
        n = stamps.shape[0]
        b = np.asarray(self.receivers_m)
        k = b.shape[0]
        t = self.validity_times_s(stamps, rng)
        p_e, _, _ = trajectory.evaluate(t).point(self.mounting.t)
        true_rho = np.linalg.norm(p_e[:, None, :] - b[None, :, :], axis=-1)
        noise = rng.normal(0.0, self.range_sigma_m, size=(n, k))
        outlier = rng.random((n, k)) < self.outlier_probability
        lo, hi = self.outlier_range_m
        extra = rng.uniform(lo, hi, size=(n, k))
        missing = rng.random((n, k)) < self.range_dropout_probability
        rho = true_rho + noise + np.where(outlier, extra, 0.0)
        rho[missing] = np.nan
        outlier &= ~missing
        keep = self.kept(stamps, rng)
        return BeaconRanges(
            frozen(stamps[keep]),
            frozen(t[keep]),
            frozen(rho[keep]),
            frozen(b.copy()),
            frozen(outlier[keep]),
            frozen(p_e[keep]),
        )

    def trilaterate(self, samples: BeaconRanges) -> TrilaterationResult:
        """:func:`trilaterate_batch` with this sensor's σ and height."""
        return trilaterate_batch(
            samples.ranges_m,
            samples.receivers_m,
            range_sigma_m=self.range_sigma_m,
            height_m=self.trilateration_height_m,
        )

    def messages(self, samples: BeaconRanges) -> list[SensorMessage]:
        """``Pose2D`` (x, y of the emitter; yaw NaN, masked out) for every accepted solve."""
        res = self.trilaterate(samples)
        ok = res.ok
        m = int(ok.sum())
        cov = np.zeros((m, 3, 3))
        cov[:, :2, :2] = res.covariance[ok][:, :2, :2]
        values = np.column_stack([res.position_m[ok, :2], np.full(m, np.nan)])
        return build_messages(
            MessageKind.POSE2D,
            samples.stamps_ns[ok],
            values,
            cov,
            mask=0b011,
            frame_id="map",
            source_id=self.name,
            clock=self.clock,
        )

    def range_messages(
        self, samples: BeaconRanges, *, beacon_position: bool = True
    ) -> list[SensorMessage]:
        """The raw ranges as ``Range`` messages: one per range heard, beacon id = receiver index,
        variance σ², in time order (a sample's ranges by beacon id).

        Args:
            samples: what :meth:`sample` returned.
            beacon_position: carry each receiver's world position in its messages (else the
                receiving side must know the beacons).
        """
        rho = samples.ranges_m
        heard = np.isfinite(rho)
        rows, beacon = np.nonzero(heard)  # row-major: by sample, then by beacon
        m = rows.size
        b = samples.receivers_m[beacon] if beacon_position else np.full((m, 3), np.nan)
        # noise can push a range of a few millimetres below zero; a radio reports none
        values = np.column_stack([np.maximum(rho[rows, beacon], 0.0), beacon, b])
        return build_messages(
            MessageKind.RANGE,
            samples.stamps_ns[rows],
            values,
            np.array([[self.range_sigma_m**2]]),
            mask=1,
            frame_id=self.name,
            source_id=self.name,
            clock=self.clock,
        )

    def generate(
        self, trajectory: Trajectory, t0_s: float, t1_s: float, rng: np.random.Generator
    ) -> list[SensorMessage]:
        return self.messages(self.sample(trajectory, t0_s, t1_s, rng))

    def _parameters(self) -> dict[str, FloatArray]:
        return {
            "receivers_m": np.asarray(self.receivers_m),
            "range_sigma_m": np.array(self.range_sigma_m),
            "emitter_body_m": self.mounting.t,
        }


def hexamite_hx19r(
    name: str = "hexamite",
    *,
    rate_hz: float = 10.0,
    delay_s: float = 0.0,
    mounting: Mounting = HEXAMITE_EMITTER,
    receivers_m: tuple[tuple[float, float, float], ...] = LAB_RECEIVERS_M,
    trilateration_height_m: float | None = None,
) -> UltrasoundBeacons:
    """A Hexamite HX19-like ultrasound system (figures in docs/simulation.md).

    10 Hz, σ = 1.5 cm per range, 2 % outliers of +0.1 to +1.0 m, 3 % of ranges missing, 1 %
    of samples lost; emitter 0.45 m above the body origin; receivers at the ceiling corners
    (:data:`LAB_RECEIVERS_M`).
    """
    return UltrasoundBeacons(
        name=name,
        rate_hz=rate_hz,
        delay_s=delay_s,
        mounting=mounting,
        receivers_m=receivers_m,
        range_sigma_m=0.015,
        outlier_probability=0.02,
        outlier_range_m=(0.1, 1.0),
        range_dropout_probability=0.03,
        dropout_probability=0.01,
        trilateration_height_m=trilateration_height_m,
    )
