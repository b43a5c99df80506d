"""``calibrate``: initialise, choose the knot spacing by cross-validation, fit, report.

The stages (see docs/calibration.md):

1. time offsets of unknown clocks by cross-correlating angular-rate magnitudes (or speeds /
   specific-force magnitudes for sensors that see no rotation);
2. rotations of unknown extrinsics by Kabsch on angular-rate vectors;
3. the spline fitted to one pose3d sensor; gravity from the mean specific force; gyro biases
   from the mean rate residual;
4. for each candidate knot spacing, coarse to fine: a fit on the identification blocks and its
   score on the validation blocks; stop where the validation cost stops improving;
5. the final fit on all data at the chosen spacing, the Fisher information of the calibration
   (Schur complement) for standard deviations and observability warnings.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.calibration.bspline import UniformGrid
from vind.calibration.engine import (
    BIAS,
    GRAVITY,
    OFFSET,
    ROT,
    TRANS,
    WORLD_ROT,
    WORLD_TRANS,
    CalState,
    ControlPrior,
    Engine,
    ParamLayout,
    PreparedSeries,
    prepare_series,
)
from vind.calibration.initialization import (
    angular_rate_from_poses,
    cross_correlation_offset,
    kabsch,
    resample,
)
from vind.calibration.normal import SolveFailed
from vind.calibration.problem import CalibrationProblem, SensorSpec
from vind.calibration.result import (
    CalibrationResult,
    CrossValidationPoint,
    ResidualStats,
    SensorCalibration,
)
from vind.calibration.series import Modality, SensorSeries
from vind.calibration.solver import LMOutcome, ProgressCallback, levenberg_marquardt
from vind.calibration.trajectory import SplineTrajectory
from vind.errors import CalibrationError
from vind.geometry import matrix_from_quat, quat_from_matrix, quat_slerp, so3_exp

__all__ = ["calibrate"]

_log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
State = tuple[SplineTrajectory, CalState]

#: Rate sensors by preference for the time-offset and rotation initialisation (least noisy first).
_RATE_PRIORITY = {Modality.GYRO: 0, Modality.TWIST: 1, Modality.POSE3D: 2}


@dataclass
class _Context:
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

    def spec(self, name: str) -> SensorSpec:
        return self.problem.sensors[name]

    def members(self, group: str) -> list[str]:
        return [n for n in self.names if self.groups[n] == group]


# --- observability of each quantity by modality ---------------------------------------------


def _sees_rotation(ps: PreparedSeries) -> bool:
    return ps.modality is not Modality.POSITION


def _sees_translation(ps: PreparedSeries) -> bool:
    if ps.modality is Modality.TWIST:
        return bool(np.any(ps.W[:, :, :3] != 0.0))
    return ps.modality in (Modality.POSE3D, Modality.POSITION, Modality.ACCEL)


def _sees_rate(ps: PreparedSeries) -> bool:
    if ps.modality is Modality.TWIST:
        return bool(np.any(ps.W[:, :, 3:] != 0.0))
    return ps.modality in (Modality.GYRO, Modality.POSE3D)


def _rate_member(ctx: _Context, group: str) -> str | None:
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


# --- the calibration ------------------------------------------------------------------------


def calibrate(
    series: Mapping[str, SensorSeries],
    problem: CalibrationProblem,
    progress: ProgressCallback | None = None,
) -> CalibrationResult:
    """Estimate every sensor's extrinsic, time offset and biases from one recording.

    Args:
        series: sensor name → samples; the names must be those of ``problem.sensors``.
        problem: sensors, reference, what to estimate, options.
        progress: called after every Levenberg–Marquardt iteration with a
            :class:`~vind.calibration.solver.StepInfo`.

    Returns:
        A :class:`CalibrationResult`.

    Raises:
        CalibrationError: invalid problem or data, or no overlap between the sensors.
    """
    started = time.perf_counter()
    problem.validate()
    opts = problem.options
    names = sorted(problem.sensors)
    missing = [n for n in names if n not in series]
    extra = [n for n in series if n not in problem.sensors]
    if missing or extra:
        raise CalibrationError(
            "series: expected one per sensor of the problem ("
            + ", ".join(names)
            + ")"
            + (f"; missing: {', '.join(missing)}" if missing else "")
            + (f"; not in the problem: {', '.join(sorted(extra))}" if extra else "")
        )
    groups = {n: problem.group_of(n) for n in names}
    ref_group = groups[problem.reference]
    t0_ns = int(series[problem.reference].stamps_ns[0])
    prepared = {
        n: prepare_series(
            n,
            groups[n],
            problem.sensors[n].modality,
            series[n],
            t0_ns,
            problem.sensors[n].noise_std,
        )
        for n in names
    }
    for n, ps in prepared.items():
        if len(ps) < 10:
            raise CalibrationError(
                f"sensor {n!r}: expected at least 10 usable samples, got {len(ps)}"
            )

    # --- free parameters -------------------------------------------------------------------
    entries: list[tuple[str, str, int]] = []
    unknown_rotation: set[str] = set()
    unknown_offset: set[str] = set()
    leaders = sorted(set(groups.values()))
    for g in leaders:
        if g == ref_group:
            continue
        spec = problem.sensors[g]
        mem = [prepared[n] for n in names if groups[n] == g]
        if spec.estimate_rotation and any(_sees_rotation(p) for p in mem):
            entries.append((ROT, g, 3))
            if spec.initial.rotation_wxyz is None:
                unknown_rotation.add(g)
        if spec.estimate_translation and any(_sees_translation(p) for p in mem):
            entries.append((TRANS, g, 3))
        if spec.estimate_time_offset:
            entries.append((OFFSET, g, 1))
            if spec.initial.time_offset_s is None and opts.init_time_offsets:
                unknown_offset.add(g)
    has_accel = any(problem.sensors[n].modality is Modality.ACCEL for n in names)
    # sensors that define the world frame (pose/position sensors not in a frame of their own)
    anchors = [
        n
        for n in names
        if problem.sensors[n].modality in (Modality.POSE3D, Modality.POSITION)
        and not problem.sensors[n].estimate_world_frame
    ]
    has_pose = any(problem.sensors[n].modality is Modality.POSE3D for n in anchors)
    has_absolute = bool(anchors)
    unknown_world: set[str] = set()
    for n in names:
        spec = problem.sensors[n]
        if spec.estimate_world_frame:
            entries.append((WORLD_ROT, n, 3))
            entries.append((WORLD_TRANS, n, 3))
            if spec.initial.world_rotation_wxyz is None or spec.initial.world_translation is None:
                unknown_world.add(n)
    has_velocity = any(
        prepared[n].modality is Modality.TWIST and _sees_translation(prepared[n]) for n in names
    )
    early_warnings: list[str] = []
    for n in names:
        spec = problem.sensors[n]
        if not spec.has_bias:
            continue
        if groups[n] == ref_group and not (has_absolute or has_velocity):
            # nothing constrains the body's acceleration or attitude but the reference IMU:
            # its biases would only move the trajectory, so they stay at the initial guess
            early_warnings.append(
                f"sensor {n!r}: its bias is not observable without a pose, position or velocity "
                "sensor (the trajectory absorbs it) and stays at the initial guess; the other "
                "sensors' biases are relative to it"
            )
            continue
        entries.append((BIAS, n, spec.bias_size))
    # without any pose or position sensor the world frame is the gravity-aligned frame of the
    # initial IMU attitude: gravity is then -z by definition, and priors fix the gauge
    if has_accel and opts.estimate_gravity and has_absolute:
        entries.append((GRAVITY, "", 2))
    layout = ParamLayout.build(entries)

    cal = _initial_state(problem, names, groups, leaders)
    ctx = _Context(
        problem,
        names,
        groups,
        ref_group,
        prepared,
        layout,
        unknown_rotation,
        unknown_offset,
        early_warnings,
        progress,
    )

    # --- 1-2. clocks and rotations from rates ---------------------------------------------
    _init_time_offsets(ctx, cal)
    _init_rotations_from_rates(ctx, cal)

    # --- the common domain -----------------------------------------------------------------
    starts = [ps.t_s[0] + cal.offset[groups[n]] for n, ps in prepared.items()]
    ends = [ps.t_s[-1] + cal.offset[groups[n]] for n, ps in prepared.items()]
    t_lo, t_hi = max(starts), min(ends)
    cands = sorted(set(opts.knot_spacings_s), reverse=True)
    if not t_hi - t_lo > 4 * cands[0]:
        raise CalibrationError(
            f"the sensors overlap for {max(t_hi - t_lo, 0.0):.3g} s after time alignment; "
            f"expected more than 4 knot spacings ({4 * cands[0]:.3g} s)"
        )
    trimmed: dict[str, PreparedSeries] = {}
    for n, ps in prepared.items():
        tt = ps.t_s + cal.offset[groups[n]]
        keep = (tt >= t_lo) & (tt <= t_hi)
        if keep.mean() < 0.9:
            ctx.warnings.append(
                f"sensor {n!r}: {100 * (1 - keep.mean()):.0f}% of the samples lie outside the "
                f"time span all sensors share ({t_lo:.3f} … {t_hi:.3f} s) and are not used"
            )
        trimmed[n] = ps.subset(keep)
    ctx.prepared = trimmed

    # --- 3. the spline from a pose sensor, gravity, biases -----------------------------------
    grid0 = UniformGrid.covering(t_lo, t_hi, cands[0], opts.spline_order)
    ctx.gauge = not has_absolute
    ctx.has_velocity = has_velocity
    if has_pose:
        traj = _init_spline(ctx, cal, grid0)
    else:
        traj = _init_spline_from_imu(ctx, cal, grid0)
        if has_absolute:
            traj = _align_to_positions(ctx, cal, traj)
    _init_world_frames(ctx, traj, cal, unknown_world)
    cal = _init_gravity_and_rest(ctx, traj, cal)
    all_series = tuple(trimmed[n] for n in names)
    engine_all = Engine(all_series, layout, opts.gravity_m_s2, threads=opts.threads)
    before = {n: _stats(engine_all, trimmed[n], traj, cal) for n in names}
    cost_before = engine_all.cost(traj, cal)

    # --- 4. cross-validation ----------------------------------------------------------------
    points: list[CrossValidationPoint] = []
    fits: list[State] = []
    chosen = 0
    if len(cands) > 1:
        block = opts.cv_block_s if opts.cv_block_s is not None else 0.5 * cands[-1]
        ident, valid = _split(ctx, cal, t_lo, block)
        engine_id = Engine(ident, layout, opts.gravity_m_s2, threads=opts.threads)
        engine_val = Engine(valid, layout, opts.gravity_m_s2, threads=opts.threads)
        best_val = math.inf
        state: State = (traj, cal)
        for i, dt in enumerate(cands):
            if i > 0:
                grid = UniformGrid.covering(t_lo, t_hi, dt, opts.spline_order)
                state = (_resample_spline(state[0], grid), state[1])
            out = _fit(
                ctx,
                engine_id,
                state,
                opts.cv_max_iterations,
                f"cv dt={dt:.3f}s",
                opts.cv_rel_tolerance,
            )
            state = out.x
            fits.append(state)
            val = _mean_cost(engine_val, *state)
            points.append(
                CrossValidationPoint(
                    dt,
                    state[0].n_params,
                    _mean_cost(engine_id, *state),
                    val,
                    out.iterations,
                    _snapshot(ctx, state[1]),
                )
            )
            if val < best_val * (1.0 - opts.cv_rel_tol):
                best_val = val
                chosen = i
            elif not opts.cv_exhaustive:
                break
        traj, cal = fits[chosen]
    dt_chosen = cands[chosen]

    # --- 5. the final fit -------------------------------------------------------------------
    final = _fit(ctx, engine_all, (traj, cal), opts.max_iterations, f"final dt={dt_chosen:.3f}s")
    traj, cal = final.x
    if not final.converged:
        ctx.warnings.append(
            f"the final fit stopped at the iteration limit ({opts.max_iterations}) before "
            "converging; raise max_iterations or check the initial guesses"
        )
    fisher = Engine(all_series, layout, opts.gravity_m_s2, True, opts.threads)
    cov = _calibration_covariance(replace(fisher, priors=_gauge_priors(ctx, traj)), traj, cal)
    _observability_warnings(ctx, traj, cov)
    after = {n: _stats(engine_all, trimmed[n], traj, cal) for n in names}

    sensors = {n: _sensor_result(ctx, n, cal, cov, before[n], after[n]) for n in names}
    gravity = None
    gravity_std = None
    if has_accel:
        g = cal.R_g @ np.array([0.0, 0.0, -opts.gravity_m_s2])
        gravity = (float(g[0]), float(g[1]), float(g[2]))
        ix = layout.index(GRAVITY, "")
        if ix is not None:
            sd = np.sqrt(np.diag(cov)[ix])
            gravity_std = (float(sd[0]), float(sd[1]))
    return CalibrationResult(
        sensors=sensors,
        reference=problem.reference,
        gravity_m_s2=gravity,
        gravity_std_rad=gravity_std,
        knot_spacing_s=dt_chosen,
        cross_validation=tuple(points),
        cost_before=cost_before,
        cost_after=final.cost,
        iterations=ctx.iterations,
        elapsed_s=time.perf_counter() - started,
        warnings=tuple(ctx.warnings),
        trajectory=traj,
        t0_ns=t0_ns,
    )


# --- stages ---------------------------------------------------------------------------------


def _initial_state(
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


def _linear_signal(ctx: _Context, name: str, cal: CalState) -> tuple[FloatArray, FloatArray] | None:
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


def _specific_force_norm(ctx: _Context, name: str) -> tuple[FloatArray, FloatArray]:
    """(t on the sensor's clock, |a - g| - |g|) of a pose/position sensor (z-up world)."""
    g = ctx.problem.options.gravity_m_s2
    ps = ctx.prepared[name]
    t, v = _differentiate(ps.t_s, ps.inp.z, 0.05)
    t2, a = _differentiate(t, v, 0.05)
    return t2, np.linalg.norm(a + np.array([0.0, 0.0, g]), axis=1) - g


def _anchor_linear(
    ctx: _Context, cal: CalState, accel: bool, known: set[str]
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


def _init_time_offsets(ctx: _Context, cal: CalState) -> None:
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


def _note_xcorr(ctx: _Context, group: str, tau: float, rho: float) -> None:
    _log.debug("time offset of %s from cross-correlation: %.4f s (peak %.2f)", group, tau, rho)
    if rho < 0.5:
        ctx.warnings.append(
            f"sensor {group!r}: weak cross-correlation peak ({rho:.2f}) for its time offset "
            f"({tau:.4f} s); give an initial guess if the result looks wrong"
        )


def _body_rate(ctx: _Context, cal: CalState) -> tuple[FloatArray, FloatArray]:
    """Body angular velocity (t on the reference clock, ω (N, 3) body frame)."""
    ref_rate = _rate_member(ctx, ctx.ref_group)
    assert ref_rate is not None
    t, w = _rate_signal(ctx.prepared[ref_rate])
    return t + cal.offset[ctx.ref_group], w @ cal.rot[ctx.ref_group].T


def _init_rotations_from_rates(ctx: _Context, cal: CalState) -> None:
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


def _kabsch_checked(ctx: _Context, g: str, a: FloatArray, b: FloatArray) -> FloatArray:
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


def _init_spline(ctx: _Context, cal: CalState, grid: UniformGrid) -> SplineTrajectory:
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
    engine = Engine((ps,), ParamLayout.build([]), ctx.problem.options.gravity_m_s2)
    out = _fit(ctx, engine, (traj, cal), 10, "init", 1e-6)
    return out.x[0]


def _init_spline_from_imu(ctx: _Context, cal: CalState, grid: UniformGrid) -> SplineTrajectory:
    """No pose sensor: orientation by integrating the reference gyro from a gravity-aligned
    start (the mean specific force of the first second points up), position zero, then a
    spline-only fit to the reference IMU under the gauge priors."""
    g_ref = ctx.ref_group
    gyro = next(n for n in ctx.members(g_ref) if ctx.prepared[n].modality is Modality.GYRO)
    acc = next(n for n in ctx.members(g_ref) if ctx.prepared[n].modality is Modality.ACCEL)
    pg, pa = ctx.prepared[gyro], ctx.prepared[acc]
    R_e = cal.rot[g_ref]
    t = pg.t_s + cal.offset[g_ref]
    w = (pg.inp.z - cal.bias.get(gyro, np.zeros(3))) @ R_e.T
    first = pa.t_s + cal.offset[g_ref] < pa.t_s[0] + cal.offset[g_ref] + 1.0
    f_up = (pa.inp.z[first] - cal.bias.get(acc, np.zeros(3))) @ R_e.T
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
    engine = Engine((pg, pa), ParamLayout.build([]), ctx.problem.options.gravity_m_s2)
    gauge, ctx.gauge = ctx.gauge, True
    out = _fit(ctx, engine, (traj, cal), 15, "init", 1e-6)
    ctx.gauge = gauge
    return out.x[0]


def _align_to_positions(ctx: _Context, cal: CalState, traj: SplineTrajectory) -> SplineTrajectory:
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


def _gauge_priors(ctx: _Context, traj: SplineTrajectory) -> tuple[ControlPrior, ...]:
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


def _init_world_frames(
    ctx: _Context, traj: SplineTrajectory, cal: CalState, unknown: set[str]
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


def _resample_spline(traj: SplineTrajectory, grid: UniformGrid) -> SplineTrajectory:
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


def _init_gravity_and_rest(ctx: _Context, traj: SplineTrajectory, cal: CalState) -> CalState:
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
        cal.bias[n] = np.mean(ps.inp.z - ev.w @ cal.rot[g], axis=0)
    return cal


def _fit(
    ctx: _Context,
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
        engine = replace(engine, priors=_gauge_priors(ctx, state[0]))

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


def _split(
    ctx: _Context, cal: CalState, t_lo: float, block_s: float
) -> tuple[tuple[PreparedSeries, ...], tuple[PreparedSeries, ...]]:
    """Interleaved blocks of the reference time: even → identification, odd → validation,
    the same for every sensor."""
    ident: list[PreparedSeries] = []
    valid: list[PreparedSeries] = []
    for n in ctx.names:
        ps = ctx.prepared[n]
        b = np.floor((ps.t_s + cal.offset[ctx.groups[n]] - t_lo) / block_s).astype(np.int64)
        held = (b % 2) == 1
        ident.append(ps.subset(~held))
        valid.append(ps.subset(held))
    return tuple(ident), tuple(valid)


def _mean_cost(engine: Engine, traj: SplineTrajectory, cal: CalState) -> float:
    """Σ_s mean_n ‖W r‖² over the engine's series."""
    total = 0.0
    for s in engine.series:
        if len(s):
            _, rw = engine.whitened(s, traj, cal)
            total += float(np.sum(rw * rw)) / len(s)
    return total


def _stats(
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


def _snapshot(ctx: _Context, cal: CalState) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for n in ctx.names:
        g = ctx.groups[n]
        out[n] = {
            "translation": [float(x) for x in cal.trans[g]],
            "rotation_wxyz": [float(x) for x in quat_from_matrix(cal.rot[g], atol=None)],
            "time_offset_s": float(cal.offset[g]),
            "bias": [float(x) for x in cal.bias.get(n, np.zeros(0))],
        }
    return out


def _calibration_covariance(engine: Engine, traj: SplineTrajectory, cal: CalState) -> FloatArray:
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


def _observability_warnings(ctx: _Context, traj: SplineTrajectory, cov: FloatArray) -> None:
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
            sds = np.sqrt(np.diag(block)) if np.all(np.isfinite(block)) else np.full(size, np.inf)
            mod = ctx.spec(key).modality
            gyro_lim, acc_lim = opts.warn_gyro_bias_std_rad_s, opts.warn_accel_bias_std_m_s2
            limits = {Modality.GYRO: [gyro_lim] * 3, Modality.ACCEL: [acc_lim] * 3}.get(
                mod, [acc_lim] * 3 + [gyro_lim] * 3
            )
            bad = [i for i in range(size) if sds[i] > limits[i]]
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


def _sensor_result(
    ctx: _Context,
    name: str,
    cal: CalState,
    cov: FloatArray,
    before: ResidualStats,
    after: ResidualStats,
) -> SensorCalibration:
    g = ctx.groups[name]
    lay = ctx.layout

    def std(kind: str, key: str, size: int) -> tuple[float, ...]:
        ix = lay.index(kind, key)
        if ix is None:
            return tuple(0.0 for _ in range(size))
        return tuple(float(math.sqrt(v)) if np.isfinite(v) else math.inf for v in np.diag(cov)[ix])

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
    bias = cal.bias.get(name, np.zeros(0))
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
    )
