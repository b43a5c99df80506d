"""The result of :func:`~vind.calibration.calibrate` from its final fit: residual statistics,
the calibration's covariance (Schur complement of the Fisher information), observability
warnings and each sensor's estimates with standard deviations.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from vind.calibration.engine import (
    BIAS,
    OFFSET,
    ROT,
    TRANS,
    WORLD_ROT,
    WORLD_TRANS,
    CalState,
    Engine,
    PreparedSeries,
)
from vind.calibration.normal import SolveFailed
from vind.calibration.result import (
    BiasCurve,
    ResidualStats,
    SensorCalibration,
)
from vind.calibration.series import Modality
from vind.calibration.stages import FloatArray, RunContext
from vind.calibration.trajectory import SplineTrajectory
from vind.geometry import quat_from_matrix

__all__ = [
    "calibration_covariance",
    "calibration_snapshot",
    "mean_cost",
    "observability_warnings",
    "residual_stats",
    "sensor_result",
]


def mean_cost(engine: Engine, traj: SplineTrajectory, cal: CalState) -> float:
    """Σ_s mean_n ‖W r‖² over the engine's series."""
    total = 0.0
    for s in engine.series:
        if len(s):
            _, rw = engine.whitened(s, traj, cal)
            total += float(np.sum(rw * rw)) / len(s)
    return total


def residual_stats(
    engine: Engine, ps: PreparedSeries, traj: SplineTrajectory, cal: CalState
) -> ResidualStats:
    if not len(ps):
        return ResidualStats(0, (), (), math.nan)
    r, rw = engine.whitened(ps, traj, cal)
    used = np.any(ps.W != 0.0, axis=1)  # (N, d): component used
    cnt = np.maximum(used.sum(axis=0), 1)
    rr = np.where(used, r, 0.0)
    rms = np.sqrt((rr * rr).sum(axis=0) / cnt)
    mean = rr.sum(axis=0) / cnt
    d_used = max(int(used.sum()), 1)
    return ResidualStats(
        len(ps),
        tuple(float(x) for x in rms),
        tuple(float(x) for x in mean),
        float(np.sqrt(np.sum(rw * rw) / d_used)),
    )


def _mean_bias(ctx: RunContext, name: str, cal: CalState) -> FloatArray:
    """The bias (d,): the constant, or a time-varying bias's mean over the recording."""
    b = cal.bias.get(name, np.zeros(0))
    spl = ctx.bias_splines.get(name)
    if spl is None or b.ndim == 1:
        return b
    out: FloatArray = spl.mean_weights() @ b
    return out


def calibration_snapshot(ctx: RunContext, cal: CalState) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for n in ctx.names:
        g = ctx.groups[n]
        out[n] = {
            "translation": [float(x) for x in cal.trans[g]],
            "rotation_wxyz": [float(x) for x in quat_from_matrix(cal.rot[g], atol=None)],
            "time_offset_s": float(cal.offset[g]),
            "bias": [float(x) for x in _mean_bias(ctx, n, cal)],
        }
    return out


def calibration_covariance(engine: Engine, traj: SplineTrajectory, cal: CalState) -> FloatArray:
    """Inverse of the Schur complement of the Fisher information (unit weights)."""
    n_c = engine.layout.size
    if n_c == 0:
        return np.zeros((0, 0))
    neq = engine.linearize(traj, cal)
    try:
        S = neq.marginal_information(eps=1e-12)
    except SolveFailed:
        return np.full((n_c, n_c), np.inf)
    w, V = np.linalg.eigh(S)
    tiny = 1e-12 * max(float(w.max()), 1e-300)
    inv = np.where(w > tiny, 1.0 / np.maximum(w, tiny), np.inf)
    with np.errstate(invalid="ignore"):
        cov = (V * inv) @ V.T
    # directions with no information: infinite variance on every parameter they touch
    for i in np.flatnonzero(~np.isfinite(inv)):
        touched = np.abs(V[:, i]) > 1e-6
        cov[np.ix_(touched, touched)] = np.inf
    return np.asarray(cov)


def observability_warnings(ctx: RunContext, traj: SplineTrajectory, cov: FloatArray) -> None:
    opts = ctx.problem.options
    lay = ctx.layout
    for (kind, key), (start, size) in lay.blocks.items():
        block = cov[start : start + size, start : start + size]
        if kind in (ROT, TRANS):
            if not np.all(np.isfinite(block)):
                worst, axis = math.inf, np.full(3, np.nan)
            else:
                w, V = np.linalg.eigh(0.5 * (block + block.T))
                worst, axis = float(np.sqrt(max(w[-1], 0.0))), V[:, -1]
            ax = "[" + ", ".join(f"{x:+.2f}" for x in axis) + "]"
            if kind == ROT and worst > math.radians(opts.warn_rotation_std_deg):
                ctx.warnings.append(
                    f"sensor {key!r}: rotation poorly observable: std up to "
                    f"{math.degrees(worst):.3g}° about sensor axis {ax} (more rotation about "
                    "other axes would help)"
                )
            if kind == TRANS and worst > opts.warn_translation_std_m:
                ctx.warnings.append(
                    f"sensor {key!r}: lever arm poorly observable: std up to {worst:.3g} m "
                    f"along body axis {ax} (rotate more about the axes perpendicular to it)"
                )
        elif kind == OFFSET:
            sd = math.sqrt(block[0, 0]) if np.isfinite(block[0, 0]) else math.inf
            if sd > opts.warn_time_offset_std_s:
                ctx.warnings.append(
                    f"sensor {key!r}: time offset poorly observable: std {sd:.3g} s"
                )
        elif kind == BIAS:
            dim = size
            spl = ctx.bias_splines.get(key)
            if spl is not None:
                # judged on the mean bias; the curve's wiggles are the prior's business
                A = np.kron(spl.mean_weights()[None, :], np.eye(spl.dim))
                finite = bool(np.all(np.isfinite(block)))
                block = A @ block @ A.T if finite else np.full((spl.dim, spl.dim), np.inf)
                dim = spl.dim
            sds = np.sqrt(np.diag(block)) if np.all(np.isfinite(block)) else np.full(dim, np.inf)
            mod = ctx.spec(key).modality
            gyro_lim, acc_lim = opts.warn_gyro_bias_std_rad_s, opts.warn_accel_bias_std_m_s2
            limits = {Modality.GYRO: [gyro_lim] * 3, Modality.ACCEL: [acc_lim] * 3}.get(
                mod, [acc_lim] * 3 + [gyro_lim] * 3
            )
            bad = [i for i in range(dim) if sds[i] > limits[i]]
            if bad:
                ctx.warnings.append(
                    f"sensor {key!r}: bias poorly observable: std "
                    + ", ".join(f"{sds[i]:.3g}" for i in bad)
                    + f" on component(s) {bad}"
                )
    # excitation of the body rotation
    t = np.linspace(
        traj.grid.t0_s, traj.grid.t_end_s, max(200, int(100 * (traj.grid.t_end_s - traj.grid.t0_s)))
    )
    ev = traj.evaluate(t, deriv=1)
    assert ev.w is not None
    w_eig, V = np.linalg.eigh(ev.w.T @ ev.w / t.shape[0])
    for i in range(3):
        rms = math.sqrt(max(float(w_eig[i]), 0.0))
        if rms < opts.warn_rotation_rate_rad_s:
            ax = "[" + ", ".join(f"{x:+.2f}" for x in V[:, i]) + "]"
            ctx.warnings.append(
                f"little rotation about body axis {ax} (RMS {rms:.3g} rad/s): rotations and "
                "lever arms that depend on it are poorly determined"
            )


def sensor_result(
    ctx: RunContext,
    name: str,
    cal: CalState,
    cov: FloatArray,
    before: ResidualStats,
    after: ResidualStats,
    fisher_cov: FloatArray | None = None,
    inflation: FloatArray | None = None,
) -> SensorCalibration:
    """One sensor's estimates with the standard deviations of ``cov``; ``fisher_cov``, when
    given, is reported beside them (``fisher_std``), ``inflation`` as ``noise_inflation``."""
    g = ctx.groups[name]
    lay = ctx.layout

    spl = ctx.bias_splines.get(name)

    def std(kind: str, key: str, size: int, c: FloatArray = cov) -> tuple[float, ...]:
        ix = lay.index(kind, key)
        if ix is None:
            return tuple(0.0 for _ in range(size))
        block = c[np.ix_(ix, ix)]
        if kind == BIAS and spl is not None:
            # the mean bias a ⊗ I · c: its variance from the control points' covariance
            A = np.kron(spl.mean_weights()[None, :], np.eye(spl.dim))
            finite = bool(np.all(np.isfinite(block)))
            block = A @ block @ A.T if finite else np.full((size, size), np.inf)
        return tuple(float(math.sqrt(v)) if np.isfinite(v) else math.inf for v in np.diag(block))

    estimated = tuple(
        label
        for label, kind, key in (
            ("rotation", ROT, g),
            ("translation", TRANS, g),
            ("time_offset", OFFSET, g),
            ("bias", BIAS, name),
            ("world_frame", WORLD_ROT, name),
        )
        if lay.index(kind, key) is not None
    )
    q = quat_from_matrix(cal.rot[g], atol=None)
    t = cal.trans[g]
    rs = std(ROT, g, 3)
    ts = std(TRANS, g, 3)
    bias = _mean_bias(ctx, name, cal)
    curve = None
    if spl is not None and name in cal.bias and cal.bias[name].ndim == 2:
        curve = BiasCurve(spl, cal.bias[name].copy())
    fisher: dict[str, tuple[float, ...]] = {}
    if fisher_cov is not None:
        fisher = {
            "translation": std(TRANS, g, 3, fisher_cov),
            "rotation": std(ROT, g, 3, fisher_cov),
            "time_offset": std(OFFSET, g, 1, fisher_cov),
            "bias": std(BIAS, name, bias.shape[0], fisher_cov) if bias.shape[0] else (),
        }
    wt = wq = wts = wrs = None
    if name in cal.world:
        R_a, t_a = cal.world[name]
        qa = quat_from_matrix(R_a, atol=None)
        wq = (float(qa[0]), float(qa[1]), float(qa[2]), float(qa[3]))
        wt = (float(t_a[0]), float(t_a[1]), float(t_a[2]))
        s1, s2 = std(WORLD_TRANS, name, 3), std(WORLD_ROT, name, 3)
        wts, wrs = (s1[0], s1[1], s1[2]), (s2[0], s2[1], s2[2])
    return SensorCalibration(
        name=name,
        modality=ctx.spec(name).modality,
        group=g,
        translation=(float(t[0]), float(t[1]), float(t[2])),
        translation_std=(ts[0], ts[1], ts[2]),
        rotation_wxyz=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
        rotation_std_rad=(rs[0], rs[1], rs[2]),
        time_offset_s=float(cal.offset[g]),
        time_offset_std_s=std(OFFSET, g, 1)[0],
        bias=tuple(float(x) for x in bias),
        bias_std=std(BIAS, name, bias.shape[0]) if bias.shape[0] else (),
        estimated=estimated,
        residuals_before=before,
        residuals_after=after,
        world_translation=wt,
        world_rotation_wxyz=wq,
        world_translation_std=wts,
        world_rotation_std_rad=wrs,
        noise_inflation=() if inflation is None else tuple(float(x) for x in inflation),
        fisher_std=fisher,
        bias_curve=curve,
    )
