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

Stages 1-3 live in :mod:`vind.calibration.stages`, the result's assembly in
:mod:`vind.calibration.summary`; this module runs them and the cross-validation.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from vind.calibration.bias_spline import BiasSpline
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
    Engine,
    ParamLayout,
    PreparedSeries,
    prepare_series,
)
from vind.calibration.problem import CalibrationProblem
from vind.calibration.result import (
    CalibrationResult,
    CrossValidationPoint,
)
from vind.calibration.series import Modality, SensorSeries
from vind.calibration.solver import ProgressCallback
from vind.calibration.stages import (
    RunContext,
    State,
    align_to_positions,
    fit_state,
    gauge_priors,
    init_gravity_and_rest,
    init_rotations_from_rates,
    init_spline,
    init_spline_from_imu,
    init_time_offsets,
    init_world_frames,
    initial_state,
    resample_spline,
    sees_rotation,
    sees_translation,
)
from vind.calibration.summary import (
    calibration_covariance,
    calibration_snapshot,
    mean_cost,
    observability_warnings,
    residual_stats,
    sensor_result,
)
from vind.calibration.uncertainty import noise_inflation, sandwich_covariance
from vind.errors import CalibrationError

__all__ = ["calibrate"]

_log = logging.getLogger(__name__)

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
        if spec.estimate_rotation and any(sees_rotation(p) for p in mem):
            entries.append((ROT, g, 3))
            if spec.initial.rotation_wxyz is None:
                unknown_rotation.add(g)
        if spec.estimate_translation and any(sees_translation(p) for p in mem):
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
        prepared[n].modality is Modality.TWIST and sees_translation(prepared[n]) for n in names
    )
    early_warnings: list[str] = []
    bias_splines: dict[str, BiasSpline] = {}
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
        if spec.bias_random_walk is not None:
            # a time-varying bias over the sensor's own clock (see bias_spline)
            t_n = prepared[n].t_s
            bias_splines[n] = BiasSpline.covering(
                float(t_n[0]),
                float(t_n[-1]),
                spec.bias_knot_spacing_s,
                spec.bias_random_walk,
                spec.bias_size,
            )
            entries.append((BIAS, n, bias_splines[n].size))
        else:
            entries.append((BIAS, n, spec.bias_size))
    # without any pose or position sensor the world frame is the gravity-aligned frame of the
    # initial IMU attitude: gravity is then -z by definition, and priors fix the gauge
    if has_accel and opts.estimate_gravity and has_absolute:
        entries.append((GRAVITY, "", 2))
    layout = ParamLayout.build(entries)

    cal = initial_state(problem, names, groups, leaders)
    known_axes = {
        g: (
            np.array(sorted(set(problem.sensors[g].known_translation_axes)), dtype=np.intp),
            cal.trans[g][sorted(set(problem.sensors[g].known_translation_axes))].copy(),
        )
        for g in leaders
        if problem.sensors[g].known_translation_axes and layout.index(TRANS, g) is not None
    }
    for n, spl in bias_splines.items():
        cal.bias[n] = np.tile(cal.bias[n], (spl.n_control, 1))
    ctx = RunContext(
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
        bias_splines=bias_splines,
    )

    # --- 1-2. clocks and rotations from rates ---------------------------------------------
    init_time_offsets(ctx, cal)
    init_rotations_from_rates(ctx, cal)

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
        traj = init_spline(ctx, cal, grid0)
    else:
        traj = init_spline_from_imu(ctx, cal, grid0)
        if has_absolute:
            traj = align_to_positions(ctx, cal, traj)
    init_world_frames(ctx, traj, cal, unknown_world)
    cal = init_gravity_and_rest(ctx, traj, cal)
    all_series = tuple(trimmed[n] for n in names)
    engine_all = Engine(
        all_series,
        layout,
        opts.gravity_m_s2,
        threads=opts.threads,
        bias_splines=bias_splines,
        known_axes=known_axes,
    )
    before = {n: residual_stats(engine_all, trimmed[n], traj, cal) for n in names}
    cost_before = engine_all.cost(traj, cal)

    # --- 4. cross-validation ----------------------------------------------------------------
    points: list[CrossValidationPoint] = []
    fits: list[State] = []
    chosen = 0
    if len(cands) > 1:
        block = opts.cv_block_s if opts.cv_block_s is not None else 0.5 * cands[-1]
        ident, valid = _split(ctx, cal, t_lo, block)
        engine_id = replace(engine_all, series=ident)
        engine_val = replace(engine_all, series=valid)
        best_val = math.inf
        state: State = (traj, cal)
        for i, dt in enumerate(cands):
            if i > 0:
                grid = UniformGrid.covering(t_lo, t_hi, dt, opts.spline_order)
                state = (resample_spline(state[0], grid), state[1])
            out = fit_state(
                ctx,
                engine_id,
                state,
                opts.cv_max_iterations,
                f"cv dt={dt:.3f}s",
                opts.cv_rel_tolerance,
            )
            state = out.x
            fits.append(state)
            val = mean_cost(engine_val, *state)
            points.append(
                CrossValidationPoint(
                    dt,
                    state[0].n_params,
                    mean_cost(engine_id, *state),
                    val,
                    out.iterations,
                    calibration_snapshot(ctx, state[1]),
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
    final = fit_state(
        ctx, engine_all, (traj, cal), opts.max_iterations, f"final dt={dt_chosen:.3f}s"
    )
    traj, cal = final.x
    if not final.converged:
        ctx.warnings.append(
            f"the final fit stopped at the iteration limit ({opts.max_iterations}) before "
            "converging; raise max_iterations or check the initial guesses"
        )
    priors = gauge_priors(ctx, traj)
    fisher = replace(engine_all, unit_weights=True)
    fisher_cov = calibration_covariance(replace(fisher, priors=priors), traj, cal)
    # observability is a property of the motion and the configured noise: judged on Fisher's
    observability_warnings(ctx, traj, fisher_cov)
    after = {n: residual_stats(engine_all, trimmed[n], traj, cal) for n in names}
    inflation = {n: noise_inflation(engine_all, trimmed[n], traj, cal) for n in names}
    if opts.uncertainty == "residuals":
        cov = sandwich_covariance(replace(engine_all, priors=priors), traj, cal, inflation)
        sensors = {
            n: sensor_result(ctx, n, cal, cov, before[n], after[n], fisher_cov, inflation[n])
            for n in names
        }
    else:
        cov = fisher_cov
        sensors = {
            n: sensor_result(ctx, n, cal, cov, before[n], after[n], None, inflation[n])
            for n in names
        }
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


def _split(
    ctx: RunContext, cal: CalState, t_lo: float, block_s: float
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
