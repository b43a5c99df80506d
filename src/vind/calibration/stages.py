"""The stages before the first fit of :func:`~vind.calibration.calibrate`: the run's context,
what each modality observes, and the first guess of every quantity.

Time offsets of unknown clocks by cross-correlating angular-rate magnitudes (or speeds /
specific-force magnitudes for sensors that see no rotation); rotations of unknown extrinsics by
Kabsch on angular-rate vectors; the spline fitted to one pose3d sensor (or integrated from the
IMU); world frames; gravity from the mean specific force; gyro biases from the mean rate
residual. See docs/calibration.md.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.calibration.bias_spline import BiasSpline
from vind.calibration.bspline import UniformGrid
from vind.calibration.engine import (
    BIAS,
    GRAVITY,
    CalState,
    ControlPrior,
    Engine,
    ParamLayout,
    PreparedSeries,
    constant_bias,
)
from vind.calibration.initialization import (
    angular_rate_from_poses,
    cross_correlation_offset,
    kabsch,
    resample,
)
from vind.calibration.problem import CalibrationProblem, SensorSpec
from vind.calibration.series import Modality
from vind.calibration.solver import LMOutcome, ProgressCallback, levenberg_marquardt
from vind.calibration.trajectory import SplineTrajectory
from vind.geometry import matrix_from_quat, quat_from_matrix, quat_slerp, so3_exp

__all__ = [
    "FloatArray",
    "RunContext",
    "State",
    "align_to_positions",
    "fit_state",
    "gauge_priors",
    "init_gravity_and_rest",
    "init_rotations_from_rates",
    "init_spline",
    "init_spline_from_imu",
    "init_time_offsets",
    "init_world_frames",
    "initial_state",
    "resample_spline",
    "sees_rotation",
    "sees_translation",
]

# one logger for a whole calibration run, whichever module of it speaks
_log = logging.getLogger("vind.calibration.pipeline")


FloatArray = NDArray[np.float64]
State = tuple[SplineTrajectory, CalState]

#: Rate sensors by preference for the time-offset and rotation initialisation (least noisy first).
_RATE_PRIORITY = {Modality.GYRO: 0, Modality.TWIST: 1, Modality.POSE3D: 2}


@dataclass
class RunContext:
    """What every stage of one calibration run reads and adds to."""

    problem: CalibrationProblem
    names: list[str]
    groups: dict[str, str]
    ref_group: str
    prepared: dict[str, PreparedSeries]
    layout: ParamLayout
    unknown_rotation: set[str]
    unknown_offset: set[str]
    warnings: list[str]
    progress: ProgressCallback | None
    iterations: int = 0
    gauge: bool = False
    has_velocity: bool = False
    bias_splines: dict[str, BiasSpline] = field(default_factory=dict)

    def spec(self, name: str) -> SensorSpec:
        return self.problem.sensors[name]

    def members(self, group: str) -> list[str]:
        return [n for n in self.names if self.groups[n] == group]


# --- observability of each quantity by modality ---------------------------------------------


def sees_rotation(ps: PreparedSeries) -> bool:
    return ps.modality is not Modality.POSITION


def sees_translation(ps: PreparedSeries) -> bool:
    if ps.modality is Modality.TWIST:
        return bool(np.any(ps.W[:, :, :3] != 0.0))
    return ps.modality in (Modality.POSE3D, Modality.POSITION, Modality.ACCEL)


def _sees_rate(ps: PreparedSeries) -> bool:
    if ps.modality is Modality.TWIST:
        return bool(np.any(ps.W[:, :, 3:] != 0.0))
    return ps.modality in (Modality.GYRO, Modality.POSE3D)


def _rate_member(ctx: RunContext, group: str) -> str | None:
    cands = [n for n in ctx.members(group) if _sees_rate(ctx.prepared[n])]
    if not cands:
        return None
    return min(cands, key=lambda n: (_RATE_PRIORITY[ctx.prepared[n].modality], n))


def _rate_signal(ps: PreparedSeries) -> tuple[FloatArray, FloatArray]:
    """Angular rate (sensor frame) of a rate-sensing series on its own clock."""
    if ps.modality is Modality.POSE3D:
        assert ps.inp.Rz is not None
        return angular_rate_from_poses(ps.t_s, ps.inp.Rz)
    if ps.modality is Modality.TWIST:
        return ps.t_s, ps.inp.z[:, 3:]
    return ps.t_s, ps.inp.z


def _differentiate(
    t: FloatArray, x: FloatArray, half_window_s: float
) -> tuple[FloatArray, FloatArray]:
    dt = float(np.median(np.diff(t)))
    m = max(1, min(round(half_window_s / dt), (t.shape[0] - 1) // 2))
    return t[m:-m], (x[2 * m :] - x[: -2 * m]) / (t[2 * m :] - t[: -2 * m])[:, None]


# --- stages ---------------------------------------------------------------------------------


def initial_state(
    problem: CalibrationProblem, names: list[str], groups: dict[str, str], leaders: list[str]
) -> CalState:
    rot: dict[str, FloatArray] = {}
    trans: dict[str, FloatArray] = {}
    offset: dict[str, float] = {}
    for g in leaders:
        ini = problem.sensors[g].initial
        rot[g] = np.eye(3) if ini.rotation_wxyz is None else matrix_from_quat(ini.rotation_wxyz)
        trans[g] = np.zeros(3) if ini.translation is None else np.array(ini.translation, float)
        offset[g] = 0.0 if ini.time_offset_s is None else float(ini.time_offset_s)
    bias: dict[str, FloatArray] = {}
    for n in names:
        spec = problem.sensors[n]
        if spec.initial.bias is not None:
            bias[n] = np.array(spec.initial.bias, dtype=np.float64)
        elif spec.has_bias:
            bias[n] = np.zeros(spec.bias_size)
    world: dict[str, tuple[FloatArray, FloatArray]] = {}
    for n in names:
        spec = problem.sensors[n]
        if spec.estimate_world_frame:
            ini = spec.initial
            R_a = (
                np.eye(3)
                if ini.world_rotation_wxyz is None
                else matrix_from_quat(ini.world_rotation_wxyz)
            )
            t_a = np.zeros(3) if ini.world_translation is None else np.array(ini.world_translation)
            world[n] = (R_a, t_a.astype(np.float64))
    return CalState(rot, trans, offset, bias, np.eye(3), world)


def _linear_signal(
    ctx: RunContext, name: str, cal: CalState
) -> tuple[FloatArray, FloatArray] | None:
    """(t, scalar) of a sensor without rate: speed or specific-force magnitude."""
    ps = ctx.prepared[name]
    g = ctx.problem.options.gravity_m_s2
    if ps.modality in (Modality.POSE3D, Modality.POSITION):
        t, v = _differentiate(ps.t_s, ps.inp.z, 0.05)
        return t, np.linalg.norm(v, axis=1)
    if ps.modality is Modality.TWIST:
        return ps.t_s, np.linalg.norm(ps.inp.z[:, :3], axis=1)
    if ps.modality is Modality.ACCEL:
        return ps.t_s, np.linalg.norm(ps.inp.z, axis=1) - g
    return None


def _specific_force_norm(ctx: RunContext, name: str) -> tuple[FloatArray, FloatArray]:
    """(t on the sensor's clock, |a - g| - |g|) of a pose/position sensor (z-up world)."""
    g = ctx.problem.options.gravity_m_s2
    ps = ctx.prepared[name]
    t, v = _differentiate(ps.t_s, ps.inp.z, 0.05)
    t2, a = _differentiate(t, v, 0.05)
    return t2, np.linalg.norm(a + np.array([0.0, 0.0, g]), axis=1) - g


def _anchor_linear(
    ctx: RunContext, cal: CalState, accel: bool, known: set[str]
) -> tuple[FloatArray, FloatArray] | None:
    """Speed or |a - g| (z-up world assumed) of a pose/position sensor with a known clock."""
    g = ctx.problem.options.gravity_m_s2
    for n in ctx.names:
        ps = ctx.prepared[n]
        if ps.modality in (Modality.POSE3D, Modality.POSITION) and ctx.groups[n] in known:
            t, v = _differentiate(ps.t_s, ps.inp.z, 0.05)
            tt = t + cal.offset[ctx.groups[n]]
            if not accel:
                return tt, np.linalg.norm(v, axis=1)
            t2, a = _differentiate(t, v, 0.05)
            return t2 + cal.offset[ctx.groups[n]], np.linalg.norm(
                a + np.array([0.0, 0.0, g]), axis=1
            ) - g
    return None


def init_time_offsets(ctx: RunContext, cal: CalState) -> None:
    opts = ctx.problem.options
    if not ctx.unknown_offset:
        return
    ref_rate = _rate_member(ctx, ctx.ref_group)
    assert ref_rate is not None  # validated: the reference sees rotation
    tr, wr = _rate_signal(ctx.prepared[ref_rate])
    tr = tr + cal.offset[ctx.ref_group]
    mag_r = np.linalg.norm(wr, axis=1)
    known = {g for g in set(ctx.groups.values()) if g not in ctx.unknown_offset}
    pending: list[str] = []
    for g in sorted(ctx.unknown_offset):
        rm = _rate_member(ctx, g)
        if rm is None:
            pending.append(g)
            continue
        ts, ws = _rate_signal(ctx.prepared[rm])
        tau, rho = cross_correlation_offset(
            tr, mag_r, ts, np.linalg.norm(ws, axis=1), opts.max_time_offset_s, opts.xcorr_dt_s
        )
        _note_xcorr(ctx, g, tau, rho)
        cal.offset[g] = tau
        known.add(g)
    for g in pending:
        mem = ctx.members(g)
        is_accel = any(ctx.prepared[n].modality is Modality.ACCEL for n in mem)
        n = next(
            (m for m in mem if ctx.prepared[m].modality is Modality.ACCEL)
            if is_accel
            else iter(mem)
        )
        sig = _linear_signal(ctx, n, cal)
        anchor = _anchor_linear(ctx, cal, is_accel, known)
        if anchor is None and not is_accel:
            # a position sensor and no pose/position sensor on a known clock: compare its
            # twice-differentiated |a - g| with the specific force of the reference's accel
            pos = [
                m for m in mem if ctx.prepared[m].modality in (Modality.POSE3D, Modality.POSITION)
            ]
            ref_acc = [
                m for m in ctx.members(ctx.ref_group) if ctx.prepared[m].modality is Modality.ACCEL
            ]
            if pos and ref_acc:
                sig = _specific_force_norm(ctx, pos[0])
                ps = ctx.prepared[ref_acc[0]]
                anchor = (
                    ps.t_s + cal.offset[ctx.ref_group],
                    np.linalg.norm(ps.inp.z, axis=1) - opts.gravity_m_s2,
                )
        if sig is None or anchor is None:
            ctx.warnings.append(
                f"sensor {g!r}: no signal to cross-correlate its clock with; time offset starts "
                f"at {cal.offset[g]:g} s"
            )
            continue
        tau, rho = cross_correlation_offset(
            anchor[0],
            anchor[1],
            sig[0],
            sig[1],
            opts.max_time_offset_s,
            opts.xcorr_dt_s,
            smooth_s=0.1,
        )
        _note_xcorr(ctx, g, tau, rho)
        cal.offset[g] = tau


def _note_xcorr(ctx: RunContext, group: str, tau: float, rho: float) -> None:
    _log.debug("time offset of %s from cross-correlation: %.4f s (peak %.2f)", group, tau, rho)
    if rho < 0.5:
        ctx.warnings.append(
            f"sensor {group!r}: weak cross-correlation peak ({rho:.2f}) for its time offset "
            f"({tau:.4f} s); give an initial guess if the result looks wrong"
        )


def _body_rate(ctx: RunContext, cal: CalState) -> tuple[FloatArray, FloatArray]:
    """Body angular velocity (t on the reference clock, ω (N, 3) body frame)."""
    ref_rate = _rate_member(ctx, ctx.ref_group)
    assert ref_rate is not None
    t, w = _rate_signal(ctx.prepared[ref_rate])
    return t + cal.offset[ctx.ref_group], w @ cal.rot[ctx.ref_group].T


def init_rotations_from_rates(ctx: RunContext, cal: CalState) -> None:
    if not ctx.unknown_rotation:
        return
    tb, wb = _body_rate(ctx, cal)
    for g in sorted(ctx.unknown_rotation):
        rm = _rate_member(ctx, g)
        if rm is None:
            continue  # accel-only or linear-only: after the spline
        ts, ws = _rate_signal(ctx.prepared[rm])
        wb_at = resample(tb, wb, ts + cal.offset[g])
        ok = np.isfinite(wb_at).all(axis=1)
        cal.rot[g] = _kabsch_checked(ctx, g, ws[ok], wb_at[ok])
        ctx.unknown_rotation.discard(g)


def _kabsch_checked(ctx: RunContext, g: str, a: FloatArray, b: FloatArray) -> FloatArray:
    if a.shape[0] < 3:
        ctx.warnings.append(f"sensor {g!r}: too few samples to initialise its rotation")
        return np.eye(3)
    sv = np.linalg.svd(a - 0.0, compute_uv=False)
    if sv[1] < 1e-3 * sv[0]:
        ctx.warnings.append(
            f"sensor {g!r}: the motion excites fewer than two axes; its initial rotation is "
            "ambiguous"
        )
    return kabsch(a, b)


def init_spline(ctx: RunContext, cal: CalState, grid: UniformGrid) -> SplineTrajectory:
    """Control points from one pose3d sensor (interpolated at the control times), then a
    spline-only fit to that sensor."""
    poses = [
        n for n in ctx.names if ctx.prepared[n].modality is Modality.POSE3D and n not in cal.world
    ]
    name = min(poses, key=lambda n: (ctx.groups[n] != ctx.ref_group, n))
    ps = ctx.prepared[name]
    g = ctx.groups[name]
    assert ps.inp.Rz is not None
    t = ps.t_s + cal.offset[g]
    Rb = ps.inp.Rz @ cal.rot[g].T
    pb = ps.inp.z - Rb @ cal.trans[g]
    tc = np.clip(grid.control_times_s(), t[0], t[-1])
    i = np.clip(np.searchsorted(t, tc) - 1, 0, t.shape[0] - 2)
    frac = np.clip((tc - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
    q = quat_from_matrix(Rb, atol=None)
    Rc = matrix_from_quat(quat_slerp(q[i], q[i + 1], frac))
    pc = np.stack([np.interp(tc, t, pb[:, c]) for c in range(3)], axis=1)
    traj = SplineTrajectory(grid, Rc, pc)
    opts = ctx.problem.options
    engine = Engine((ps,), ParamLayout.build([]), opts.gravity_m_s2, bias_splines=ctx.bias_splines)
    out = fit_state(ctx, engine, (traj, cal), 10, "init", 1e-6)
    return out.x[0]


def init_spline_from_imu(ctx: RunContext, cal: CalState, grid: UniformGrid) -> SplineTrajectory:
    """No pose sensor: orientation by integrating the reference gyro from a gravity-aligned
    start (the mean specific force of the first second points up), position zero, then a
    spline-only fit to the reference IMU under the gauge priors."""
    g_ref = ctx.ref_group
    gyro = next(n for n in ctx.members(g_ref) if ctx.prepared[n].modality is Modality.GYRO)
    acc = next(n for n in ctx.members(g_ref) if ctx.prepared[n].modality is Modality.ACCEL)
    pg, pa = ctx.prepared[gyro], ctx.prepared[acc]
    R_e = cal.rot[g_ref]
    t = pg.t_s + cal.offset[g_ref]
    w = (pg.inp.z - constant_bias(cal.bias.get(gyro, np.zeros(3)))) @ R_e.T
    first = pa.t_s + cal.offset[g_ref] < pa.t_s[0] + cal.offset[g_ref] + 1.0
    f_up = (pa.inp.z[first] - constant_bias(cal.bias.get(acc, np.zeros(3)))) @ R_e.T
    R = np.empty((t.shape[0], 3, 3))
    R[0] = _rotation_between(f_up.mean(axis=0), np.array([0.0, 0.0, 1.0]))
    steps = so3_exp(w[:-1] * np.diff(t)[:, None])
    for n in range(t.shape[0] - 1):
        R[n + 1] = R[n] @ steps[n]
    tc = np.clip(grid.control_times_s(), t[0], t[-1])
    i = np.clip(np.searchsorted(t, tc) - 1, 0, t.shape[0] - 2)
    frac = np.clip((tc - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
    q = quat_from_matrix(R, atol=None)
    traj = SplineTrajectory(
        grid, matrix_from_quat(quat_slerp(q[i], q[i + 1], frac)), np.zeros((grid.n_control, 3))
    )
    engine = Engine(
        (pg, pa),
        ParamLayout.build([]),
        ctx.problem.options.gravity_m_s2,
        bias_splines=ctx.bias_splines,
    )
    gauge, ctx.gauge = ctx.gauge, True
    out = fit_state(ctx, engine, (traj, cal), 15, "init", 1e-6)
    ctx.gauge = gauge
    return out.x[0]


def align_to_positions(ctx: RunContext, cal: CalState, traj: SplineTrajectory) -> SplineTrajectory:
    """Rotate (about the vertical) and shift an IMU-integrated trajectory onto the position
    sensors' frame (2D Kabsch on the horizontal components, mean for the offset)."""
    src: list[FloatArray] = []
    dst: list[FloatArray] = []
    for n in ctx.names:
        ps = ctx.prepared[n]
        if ps.modality is not Modality.POSITION or n in cal.world:
            continue
        g = ctx.groups[n]
        ev = traj.evaluate(ps.t_s + cal.offset[g])
        src.append(ev.p + ev.R @ cal.trans[g])
        dst.append(ps.inp.z)
    a, b = np.concatenate(src), np.concatenate(dst)
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    M = (b - cb)[:, :2].T @ (a - ca)[:, :2]
    yaw = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    Rz = so3_exp(np.array([0.0, 0.0, yaw]))
    t = cb - Rz @ ca
    return SplineTrajectory(traj.grid, Rz @ traj.R_ctrl, traj.p_ctrl @ Rz.T + t)


def gauge_priors(ctx: RunContext, traj: SplineTrajectory) -> tuple[ControlPrior, ...]:
    """Without pose or position sensors: the first control point's orientation (1 rad; only
    its heading lacks other information) and position (1 m), and the second's position
    (fixing the velocity) unless a twist measures it."""
    if not ctx.gauge:
        return ()
    priors = [
        ControlPrior(0, True, traj.R_ctrl[0].copy(), 1.0),
        ControlPrior(0, False, traj.p_ctrl[0].copy(), 1.0),
    ]
    if not ctx.has_velocity:
        priors.append(ControlPrior(1, False, traj.p_ctrl[1].copy(), 1.0))
    return tuple(priors)


def init_world_frames(
    ctx: RunContext, traj: SplineTrajectory, cal: CalState, unknown: set[str]
) -> None:
    """``T_world_reference`` of sensors in their own frame, from the initial trajectory: the
    chordal mean of ``R R_e R_zᵀ`` and the mean offset (pose3d), or a point-set Kabsch
    (position)."""
    for n in sorted(unknown):
        ps = ctx.prepared[n]
        g = ctx.groups[n]
        ev = traj.evaluate(ps.t_s + cal.offset[g])
        a = ev.p + ev.R @ cal.trans[g]  # the sensor's position in the world
        if ps.modality is Modality.POSE3D:
            assert ps.inp.Rz is not None
            Ms = np.sum(ev.R @ cal.rot[g] @ np.swapaxes(ps.inp.Rz, 1, 2), axis=0)
            U, _, Vt = np.linalg.svd(Ms)
            R_a = U @ np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)) or 1.0)]) @ Vt
        else:
            R_a = kabsch(ps.inp.z - ps.inp.z.mean(axis=0), a - a.mean(axis=0))
        t_a = np.mean(a - ps.inp.z @ R_a.T, axis=0)
        cal.world[n] = (R_a, t_a)


def resample_spline(traj: SplineTrajectory, grid: UniformGrid) -> SplineTrajectory:
    tc = np.clip(grid.control_times_s(), traj.grid.t0_s, traj.grid.t_end_s)
    ev = traj.evaluate(tc)
    return SplineTrajectory(grid, ev.R, ev.p)


def _rotation_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Smallest rotation R with R a ∥ b (unit vectors)."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    s = float(np.linalg.norm(v))
    c = float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return so3_exp(math.pi * perp / np.linalg.norm(perp))
    return so3_exp(v / s * math.atan2(s, c))


def init_gravity_and_rest(ctx: RunContext, traj: SplineTrajectory, cal: CalState) -> CalState:
    opts = ctx.problem.options
    e_down = np.array([0.0, 0.0, -1.0])
    accels = [n for n in ctx.names if ctx.prepared[n].modality is Modality.ACCEL]
    estimate_g = ctx.layout.index(GRAVITY, "") is not None

    def world_force(n: str) -> FloatArray:
        ps = ctx.prepared[n]
        g = ctx.groups[n]
        ev = traj.evaluate(ps.t_s + cal.offset[g])
        f: FloatArray = np.einsum("nij,nj->ni", ev.R, ps.inp.z @ cal.rot[g].T)
        return f

    known = [n for n in accels if ctx.groups[n] not in ctx.unknown_rotation]
    if estimate_g and known:
        fw = np.concatenate([world_force(n) for n in known])
        cal = replace(cal, R_g=_rotation_between(e_down, -fw.mean(axis=0)))
    # rotations of sensors without rate: accelerometers (alternating with gravity) and
    # linear-velocity-only twists
    for grp in sorted(ctx.unknown_rotation):
        mem = ctx.members(grp)
        acc = [n for n in mem if ctx.prepared[n].modality is Modality.ACCEL]
        tw = [n for n in mem if ctx.prepared[n].modality is Modality.TWIST]
        if acc:
            ps = ctx.prepared[acc[0]]
            ev = traj.evaluate(ps.t_s + cal.offset[grp], deriv=2)
            assert ev.a is not None
            for _ in range(4):
                gw = cal.R_g @ (e_down * opts.gravity_m_s2)
                fb = np.einsum("nji,nj->ni", ev.R, ev.a - gw)
                cal.rot[grp] = _kabsch_checked(ctx, grp, ps.inp.z, fb)
                if not estimate_g or known:
                    break
                fw = world_force(acc[0])
                cal = replace(cal, R_g=_rotation_between(e_down, -fw.mean(axis=0)))
        elif tw:
            ps = ctx.prepared[tw[0]]
            ev = traj.evaluate(ps.t_s + cal.offset[grp], deriv=1)
            assert ev.v is not None
            vb = np.einsum("nji,nj->ni", ev.R, ev.v)
            cal.rot[grp] = _kabsch_checked(ctx, grp, ps.inp.z[:, :3], vb)
    ctx.unknown_rotation.clear()
    # gyro biases: the mean rate residual
    for n in ctx.names:
        ps = ctx.prepared[n]
        if ps.modality is not Modality.GYRO or ctx.layout.index(BIAS, n) is None:
            continue
        if ctx.spec(n).initial.bias is not None:
            continue
        g = ctx.groups[n]
        ev = traj.evaluate(ps.t_s + cal.offset[g], deriv=1)
        assert ev.w is not None
        mean = np.mean(ps.inp.z - ev.w @ cal.rot[g], axis=0)
        cal.bias[n] = np.broadcast_to(mean, cal.bias[n].shape).copy()
    return cal


def fit_state(
    ctx: RunContext,
    engine: Engine,
    state: State,
    max_iterations: int,
    stage: str,
    rel_tolerance: float | None = None,
) -> LMOutcome[State]:
    def linearize(x: State) -> Any:
        return engine.linearize(*x)

    def cost(x: State) -> float:
        return engine.cost(*x)

    if ctx.gauge:
        engine = replace(engine, priors=gauge_priors(ctx, state[0]))

    def retract(x: State, d_s: FloatArray, d_c: FloatArray) -> State:
        return x[0].retract(d_s), engine.retract(x[1], d_c)

    out = levenberg_marquardt(
        state,
        linearize,
        cost,
        retract,
        max_iterations=max_iterations,
        rel_tolerance=ctx.problem.options.rel_tolerance if rel_tolerance is None else rel_tolerance,
        cal_step_tolerance=ctx.problem.options.cal_step_tolerance,
        stage=stage,
        progress=ctx.progress,
    )
    ctx.iterations += out.iterations
    _log.debug(
        "%s: cost %.6g -> %.6g in %d iterations", stage, out.initial_cost, out.cost, out.iterations
    )
    return out
