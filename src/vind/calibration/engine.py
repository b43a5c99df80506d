"""The objective: whitened, per-sensor weighted residuals of every series, and its linearisation.

``F = Σ_s w_s Σ_n ‖W_{s,n} r_{s,n}‖²`` with ``W`` the square-root information of the sample
(``Wᵀ W = Σ⁻¹`` on the used components, zero rows for masked ones) and ``w_s = 1 / N_s`` (each
sensor counts equally whatever its rate), or ``w_s = 1`` for the Fisher information.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from vind.calibration.bias_spline import BiasSpline
from vind.calibration.models import Linearization, ModelInput, evaluate_model
from vind.calibration.normal import NormalEquations, SegmentProducts, segment_products
from vind.calibration.series import Modality, SensorSeries
from vind.calibration.trajectory import SplineTrajectory
from vind.errors import CalibrationError
from vind.geometry import matrix_from_quat, so3_exp, so3_log, so3_right_jacobian_inverse

__all__ = [
    "CalState",
    "ControlPrior",
    "Engine",
    "ParamLayout",
    "PreparedSeries",
    "constant_bias",
    "prepare_series",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

ROT, TRANS, OFFSET, BIAS, GRAVITY = "rot", "trans", "offset", "bias", "gravity"
WORLD_ROT, WORLD_TRANS = "world_rot", "world_trans"

T = TypeVar("T")
#: The standard deviation of the prior that holds a known lever-arm component (m).
KNOWN_AXIS_STD_M = 1e-6
_EXECUTORS: dict[int, ThreadPoolExecutor] = {}


def _executor(threads: int) -> ThreadPoolExecutor:
    """A shared pool per thread count, created on first use (nothing starts at import)."""
    ex = _EXECUTORS.get(threads)
    if ex is None:
        ex = _EXECUTORS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="vind-calib")
    return ex


def constant_bias(b: FloatArray) -> FloatArray:
    """A bias as one constant (d,): itself, or the mean of a time-varying bias's control
    points (n_control, d) — for initial guesses only."""
    out: FloatArray = b if b.ndim == 1 else b.mean(axis=0)
    return out


@dataclass(frozen=True, eq=False)
class CalState:
    """Calibration values.

    Attributes:
        rot: group → R_body_sensor (3, 3).
        trans: group → lever arm t_body_sensor (3,) m.
        offset: group → time offset τ (s).
        bias: series → additive bias: (d,) constant, or (n_control, d) control points of a
            time-varying bias (the series' :class:`BiasSpline` in ``Engine.bias_splines``).
        R_g: gravity direction, ``g = R_g (0, 0, -|g|)``.
        world: series → ``T_world_reference = (R_a, t_a)`` of a sensor in its own frame.
    """

    rot: dict[str, FloatArray]
    trans: dict[str, FloatArray]
    offset: dict[str, float]
    bias: dict[str, FloatArray]
    R_g: FloatArray
    world: dict[str, tuple[FloatArray, FloatArray]] = field(default_factory=dict)

    def copy(self) -> CalState:
        return CalState(
            {k: v.copy() for k, v in self.rot.items()},
            {k: v.copy() for k, v in self.trans.items()},
            dict(self.offset),
            {k: v.copy() for k, v in self.bias.items()},
            self.R_g.copy(),
            {k: (R.copy(), t.copy()) for k, (R, t) in self.world.items()},
        )


@dataclass(frozen=True)
class ParamLayout:
    """Where each free calibration parameter lives in the calibration vector.

    Attributes:
        blocks: (kind, key) → (start, size); kind is rot/trans/offset (key: group),
            bias (key: series) or gravity (key: "").
    """

    blocks: dict[tuple[str, str], tuple[int, int]]

    @staticmethod
    def build(entries: Sequence[tuple[str, str, int]]) -> ParamLayout:
        blocks: dict[tuple[str, str], tuple[int, int]] = {}
        pos = 0
        for kind, key, size in entries:
            blocks[(kind, key)] = (pos, size)
            pos += size
        return ParamLayout(blocks)

    @property
    def size(self) -> int:
        return sum(s for _, s in self.blocks.values())

    def index(self, kind: str, key: str) -> IntArray | None:
        b = self.blocks.get((kind, key))
        return None if b is None else np.arange(b[0], b[0] + b[1])

    def without(self, kinds: set[str]) -> ParamLayout:
        return ParamLayout.build(
            [(k, key, s) for (k, key), (_, s) in self.blocks.items() if k not in kinds]
        )


@dataclass(frozen=True, eq=False)
class PreparedSeries:
    """One series ready for the objective.

    Attributes:
        name: sensor name; group: the sensor whose extrinsic/clock it uses.
        t_s: (N,) stamps on the sensor clock relative to the problem's origin (s).
        inp: measurements for the model.
        W: (N, d, d) square-root information (masked components have zero rows).
        index: (N,) indices of these samples in the original series.
        w_diag: (N, d) the diagonal of W when every W is diagonal (a faster path), else None.
    """

    name: str
    group: str
    t_s: FloatArray
    inp: ModelInput
    W: FloatArray
    index: IntArray
    w_diag: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.w_diag is None:
            diag = np.einsum("nii->ni", self.W)
            off = self.W.copy()
            off[:, np.arange(off.shape[1]), np.arange(off.shape[1])] = 0.0
            if not np.any(off):
                object.__setattr__(self, "w_diag", np.ascontiguousarray(diag))

    def whiten(self, x: FloatArray, scale: float = 1.0) -> FloatArray:
        """``scale · W x`` for x of shape (N, d) or (N, d, m)."""
        if self.w_diag is not None:
            w = self.w_diag * scale
            out: FloatArray = x * (w if x.ndim == 2 else w[:, :, None])
            return out
        if x.ndim == 2:
            out = np.einsum("nij,nj->ni", self.W, x) * scale
            return out
        out = (self.W * scale) @ x
        return out

    @property
    def modality(self) -> Modality:
        return self.inp.modality

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def subset(self, keep: NDArray[np.bool_] | IntArray) -> PreparedSeries:
        sel = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep)
        inp = ModelInput(
            self.inp.modality,
            self.inp.z[sel],
            None if self.inp.Rz is None else self.inp.Rz[sel],
        )
        return replace(
            self,
            t_s=self.t_s[sel],
            inp=inp,
            W=self.W[sel],
            index=self.index[sel],
            w_diag=None if self.w_diag is None else self.w_diag[sel],
        )


def _sqrt_information(
    cov: FloatArray, mask: NDArray[np.bool_], name: str, noise_std: tuple[float, ...] | None
) -> FloatArray:
    """(N, d, d) W with Wᵀ W = Σ_used⁻¹ embedded, zero rows for masked components."""
    N, d, _ = cov.shape
    if noise_std is not None:
        cov = np.broadcast_to(np.diag(np.square(noise_std)), (N, d, d))
    C = np.array(cov, dtype=np.float64)
    unused = ~mask
    # decouple the masked components (identity there), then invert
    C[unused[:, :, None] | unused[:, None, :]] = 0.0
    diag = np.einsum("nii->ni", C)
    diag[unused] = 1.0
    bad = mask & ~(diag > 0)
    if bad.any():
        n, c = np.argwhere(bad)[0]
        raise CalibrationError(
            f"sensor {name!r}: sample {n}: variance of component {c} is {diag[n, c]:g}; "
            "expected a positive variance on every used component (give SensorSpec.noise_std "
            "when the data carry no covariance)"
        )
    try:
        info = np.linalg.inv(C)
        L = np.linalg.cholesky(0.5 * (info + np.swapaxes(info, 1, 2)))
    except np.linalg.LinAlgError as err:
        raise CalibrationError(f"sensor {name!r}: a covariance is not positive definite") from err
    W = np.swapaxes(L, 1, 2).copy()  # upper: Wᵀ W = info
    W[unused] = 0.0
    return W


def prepare_series(
    name: str,
    group: str,
    modality: Modality,
    series: SensorSeries,
    t0_ns: int,
    noise_std: tuple[float, ...] | None,
) -> PreparedSeries:
    """Times relative to ``t0_ns`` in seconds, measurements in model form, whitening.

    Raises:
        CalibrationError: shapes, covariances or masks are invalid.
    """
    series.check(modality, name)
    n = len(series)
    t = (series.stamps_ns - np.int64(t0_ns)).astype(np.float64) * 1e-9
    d = modality.dim
    cov = series.covariance
    if cov.ndim == 2:
        cov = np.broadcast_to(cov, (n, d, d))
    mask = np.ones((n, d), dtype=bool) if series.mask is None else series.mask.astype(bool)
    v = series.values
    finite = np.isfinite(v[:, : (3 if modality is Modality.POSE3D else v.shape[1])])
    if modality is Modality.POSE3D:
        qok = np.isfinite(v[:, 3:]).all(axis=1) & (
            np.linalg.norm(np.nan_to_num(v[:, 3:]), axis=1) > 0.5
        )
        mask = mask & np.concatenate([finite, np.repeat(qok[:, None], 3, axis=1)], axis=1)
        q = np.where(qok[:, None], np.nan_to_num(v[:, 3:]), np.array([1.0, 0, 0, 0]))
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        inp = ModelInput(modality, np.nan_to_num(v[:, :3]), matrix_from_quat(q))
    else:
        mask = mask & finite
        inp = ModelInput(modality, np.nan_to_num(v))
    W = _sqrt_information(cov, mask, name, noise_std)
    keep = np.asarray(mask.any(axis=1), dtype=bool)
    ps = PreparedSeries(name, group, t, inp, W, np.arange(n))
    return ps if keep.all() else ps.subset(keep)


@dataclass(frozen=True, eq=False)
class ControlPrior:
    """A Gaussian prior on one control point, to fix the gauge when no sensor sees the
    absolute position or heading: ``r = (1/σ) (p_j - p₀)`` or ``(1/σ) log(R₀ᵀ R_j)``.

    Attributes:
        index: control point (< order, so that it lies in the first segment's block).
        rotation: a rotation prior (True) or a position prior (False).
        target: R₀ (3, 3) or p₀ (3,).
        sigma: standard deviation (rad or m).
    """

    index: int
    rotation: bool
    target: FloatArray
    sigma: float

    def residual(self, traj: SplineTrajectory) -> tuple[FloatArray, FloatArray]:
        """Whitened residual (3,) and its Jacobian (3, 3) w.r.t. the control point's δ."""
        if self.rotation:
            r = so3_log(self.target.T @ traj.R_ctrl[self.index], atol=None)
            return r / self.sigma, so3_right_jacobian_inverse(r) / self.sigma
        return (traj.p_ctrl[self.index] - self.target) / self.sigma, np.eye(3) / self.sigma


@dataclass(frozen=True)
class Engine:
    """The objective over a set of series, for one parameter layout.

    Attributes:
        series: prepared series (each sorted by time).
        layout: free calibration parameters.
        gravity_m_s2: gravity magnitude.
        unit_weights: w_s = 1 (Fisher information) instead of 1 / N_s.
        threads: evaluate the sensors on this many threads.
        priors: gauge priors on control points (weight 1, like one sample of a sensor).
        bias_splines: series → the spline of its time-varying bias, whose random-walk prior
            is part of the objective.
        bias_prior_weight: the weight of those priors; None = 1 with 1/N weights (the
            design's (1/T)∫‖ḃ‖² term) and T with unit weights (the plain ∫‖ḃ‖², the MAP
            objective whose curvature is the Fisher information).
        known_axes: group → (lever-arm axes, their values) held at those values by a stiff
            prior (σ = ``KNOWN_AXIS_STD_M``): the components the problem gives as known.
    """

    series: tuple[PreparedSeries, ...]
    layout: ParamLayout
    gravity_m_s2: float
    unit_weights: bool = False
    threads: int = 1
    priors: tuple[ControlPrior, ...] = ()
    bias_splines: Mapping[str, BiasSpline] = field(default_factory=dict)
    bias_prior_weight: float | None = None
    known_axes: Mapping[str, tuple[IntArray, FloatArray]] = field(default_factory=dict)

    def _axis_priors(self, cal: CalState) -> list[tuple[IntArray, FloatArray, FloatArray]]:
        """(parameter indices, J, r) holding known lever-arm components: a prior stiff
        enough to fix them (a micrometre), yet an ordinary residual for the solver."""
        out = []
        for g, (axes, values) in self.known_axes.items():
            ix = self.layout.index(TRANS, g)
            if ix is None:
                continue
            J = np.eye(3)[axes] / KNOWN_AXIS_STD_M
            out.append((ix, J, (cal.trans[g][axes] - values) / KNOWN_AXIS_STD_M))
        return out

    def weight(self, s: PreparedSeries) -> float:
        return 1.0 if self.unit_weights else 1.0 / max(len(s), 1)

    def _bias_priors(self, cal: CalState) -> list[tuple[IntArray, FloatArray, FloatArray]]:
        """(parameter indices, L, r = L c) of every estimated time-varying bias."""
        out = []
        for name, spl in self.bias_splines.items():
            ix = self.layout.index(BIAS, name)
            if ix is None:
                continue
            if self.bias_prior_weight is not None:
                weight = self.bias_prior_weight
            else:
                weight = spl.duration_s if self.unit_weights else 1.0
            L = spl.prior_sqrt(weight)
            out.append((ix, L, L @ cal.bias[name].ravel()))
        return out

    def _model(
        self, s: PreparedSeries, traj: SplineTrajectory, cal: CalState, jac: bool
    ) -> Linearization:
        g = s.group
        bias = cal.bias.get(s.name)
        spl = self.bias_splines.get(s.name)
        if spl is not None and bias is not None:
            bias = spl.values(bias, s.t_s)
        return evaluate_model(
            s.inp,
            traj,
            s.t_s + cal.offset[g],
            cal.rot[g],
            cal.trans[g],
            bias,
            cal.R_g,
            self.gravity_m_s2,
            jac,
            cal.world.get(s.name),
        )

    def whitened(
        self, s: PreparedSeries, traj: SplineTrajectory, cal: CalState
    ) -> tuple[FloatArray, FloatArray]:
        """Raw residuals (N, d) and whitened residuals (N, d) of one series (no weight)."""
        lin = self._model(s, traj, cal, jac=False)
        return lin.r, s.whiten(lin.r)

    def _map(self, f: Callable[[PreparedSeries], T], items: Sequence[PreparedSeries]) -> list[T]:
        """``[f(x) for x in items]``, on ``threads`` threads (numpy's products and the
        compiled kernels release the GIL)."""
        if self.threads <= 1 or len(items) < 2:
            return [f(x) for x in items]
        return list(_executor(self.threads).map(f, items))

    def cost(self, traj: SplineTrajectory, cal: CalState) -> float:
        def one(s: PreparedSeries) -> float:
            _, rw = self.whitened(s, traj, cal)
            return self.weight(s) * float(np.sum(rw * rw))

        total = float(sum(self._map(one, [s for s in self.series if len(s)])))
        for prior in self.priors:
            r, _ = prior.residual(traj)
            total += float(r @ r)
        for _, _, r in self._bias_priors(cal) + self._axis_priors(cal):
            total += float(r @ r)
        return total

    def linearize(self, traj: SplineTrajectory, cal: CalState) -> NormalEquations:
        neq = NormalEquations(traj.grid.n_control, traj.order, self.layout.size)

        def one(s: PreparedSeries) -> tuple[SegmentProducts | None, IntArray]:
            lin = self._model(s, traj, cal, jac=True)
            assert lin.J_spline is not None
            sw = float(np.sqrt(self.weight(s)))
            blocks: list[FloatArray] = []
            idx: list[IntArray] = []
            g = s.group
            for kind, key, J in (
                (ROT, g, lin.J_rot),
                (TRANS, g, lin.J_trans),
                (OFFSET, g, lin.J_offset),
                (BIAS, s.name, lin.J_bias),
                (GRAVITY, "", lin.J_gravity),
                (WORLD_ROT, s.name, lin.J_world_rot),
                (WORLD_TRANS, s.name, lin.J_world_trans),
            ):
                ix = self.layout.index(kind, key)
                if ix is not None and J is not None:
                    spl = self.bias_splines.get(s.name) if kind == BIAS else None
                    if spl is not None:
                        # ∂r/∂c_j = ∂r/∂b · B_j(t): control point j, then component
                        Bs = spl.basis(s.t_s)
                        n_r, d_r = J.shape[0], J.shape[1]
                        blocks.append(
                            (J[:, :, None, :] * Bs[:, None, :, None]).reshape(n_r, d_r, spl.size)
                        )
                    else:
                        blocks.append(J)
                    idx.append(ix)
            J_cal = s.whiten(np.concatenate(blocks, axis=2), sw) if blocks else None
            cal_index = np.concatenate(idx) if idx else np.zeros(0, dtype=np.intp)
            products = segment_products(
                neq.n_seg, lin.seg, s.whiten(lin.J_spline, sw), J_cal, s.whiten(lin.r, sw)
            )
            return products, cal_index

        # the costliest first, so that two threads finish together
        work = sorted((s for s in self.series if len(s)), key=lambda s: -len(s) * s.W.shape[1])
        for products, cal_index in self._map(one, work):
            neq.accumulate(products, cal_index)
        for prior in self.priors:
            r, J = prior.residual(traj)
            neq.add_control_prior(prior.index, 0 if prior.rotation else 3, J, r)
        for ix, L, r in self._bias_priors(cal) + self._axis_priors(cal):
            neq.add_cal_prior(ix, L, r)
        return neq

    def retract(self, cal: CalState, d_c: FloatArray) -> CalState:
        out = cal.copy()
        for (kind, key), (start, size) in self.layout.blocks.items():
            d = d_c[start : start + size]
            if kind == ROT:
                out.rot[key] = out.rot[key] @ so3_exp(d)
            elif kind == TRANS:
                out.trans[key] = out.trans[key] + d
            elif kind == OFFSET:
                out.offset[key] = out.offset[key] + float(d[0])
            elif kind == BIAS:
                out.bias[key] = out.bias[key] + d.reshape(out.bias[key].shape)
            elif kind == WORLD_ROT:
                R_a, t_a = out.world[key]
                out.world[key] = (R_a @ so3_exp(d), t_a)
            elif kind == WORLD_TRANS:
                R_a, t_a = out.world[key]
                out.world[key] = (R_a, t_a + d)
            elif kind == GRAVITY:
                out = replace(out, R_g=out.R_g @ so3_exp(np.array([d[0], d[1], 0.0])))
        return out
