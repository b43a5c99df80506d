"""The batch driver of the fusion step: whole recorded streams through one compiled loop.

:func:`run_sequence` puts the events of every stream in the core's order, (stamp, stream, seq),
lays their values out as the tables the compiled loop reads, and calls
:func:`vind.fusion.step.run_events`, which applies :func:`vind.fusion.step.fuse_event` to each
event in turn — the function the live core calls per event — and samples the belief on the
output grid with :func:`vind.fusion.step.sample_grid`. Afterwards the core holds the final
belief with its history collapsed, as if every event had been pushed.

Relative and differential pose streams are turned into what is fused first, in Python, with the
functions :class:`~vind.fusion.FusionCore` uses live, on the same messages in the same order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vind.filters.base import check_status
from vind.fusion import poses, step
from vind.fusion.codes import Outcome, Pre
from vind.fusion.state import KernelState
from vind.fusion.streams import SequenceOutput
from vind.msg import MessageBatch, SensorMessage

if TYPE_CHECKING:
    from vind.fusion.core import FusionCore

__all__ = ["run_sequence"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def run_sequence(
    core: FusionCore,
    streams: Sequence[tuple[str, MessageBatch]],
    *,
    output_period_ns: int,
    predict_to_now: bool,
) -> SequenceOutput:
    """Fuse whole streams into a core that has not been fed yet.

    Each event is processed exactly as :meth:`FusionCore.push` would process it (bit-identical
    beliefs, outcomes and counters), with the belief sampled on the output grid: at every
    multiple of ``output_period_ns`` after the first stamp, predicted to it
    (``predict_to_now``) or the newest belief at its own stamp.

    Raises:
        ValueError: a core already fed, a period ≤ 0, or a stream given twice.
        KeyError: an unknown stream.
        TypeError: a batch a stream cannot take.
        EstimationError: a prediction that failed numerically.
    """
    if core.fed:
        raise ValueError("fusion: run_sequence needs a core that has not been fed yet")
    period = int(output_period_ns)
    if period <= 0:
        raise ValueError(f"fusion: expected an output period > 0 ns, got {period}")
    table = core.table
    V, D = table.n_values, table.n_dim
    seen: set[int] = set()
    stamps: list[IntArray] = []
    stream_of: list[IntArray] = []
    seqs: list[IntArray] = []
    mrows: list[IntArray] = []
    total = sum(len(b.stamps_ns) for _, b in streams)
    vals = np.full((total, V), np.nan)
    cov = np.zeros((total, D, D))
    masks = np.zeros(total, dtype=np.int64)
    pose_batches: dict[int, tuple[MessageBatch, int]] = {}
    off = 0
    for name, b in streams:
        idx = core.stream_index(name)
        if idx in seen:
            raise ValueError(f"fusion: stream {name!r} given twice")
        seen.add(idx)
        n = len(b.stamps_ns)
        if not isinstance(b, MessageBatch):
            raise TypeError(f"fusion: stream {name!r} takes a MessageBatch, got {type(b).__name__}")
        core.check_kind(idx, name, b.kind)
        if idx >= core._n_updates:  # values: range, beacon id, ...; covariance: the variance
            if n:
                vals[off : off + n, :5] = b.values
                cov[off : off + n, 0, 0] = b.covariance[:, 0, 0]
            beacons = table.beacon_rows[idx]
            ids, inverse = np.unique(b.beacon_id, return_inverse=True)
            rows = np.array([beacons.get(int(v), -1) for v in ids], dtype=np.int64)
            mrows.append(rows[inverse].reshape(n) if n else np.zeros(0, np.int64))
            seqs.append(np.arange(n, dtype=np.int64) if b.seq is None else b.seq.astype(np.int64))
        else:
            vs = b.values.shape[1] if b.values.ndim == 2 else 0
            d = b.covariance.shape[1] if b.covariance.ndim == 3 else 0
            if idx >= core._n_inputs:
                spec = core.measurements[idx - core._n_inputs]
                if spec.differential or spec.relative:
                    pose_batches[idx] = (b, off)  # turned into what is fused after sorting
            if n:
                vals[off : off + n, :vs] = b.values
                cov[off : off + n, :d, :d] = b.covariance
                masks[off : off + n] = b.mask
            mrows.append(np.full(n, table.model_row[idx], dtype=np.int64))
            seqs.append(np.arange(n, dtype=np.int64) if b.seq is None else b.seq.astype(np.int64))
        stamps.append(np.asarray(b.stamps_ns, dtype=np.int64) + core.time_offset_ns(name))
        stream_of.append(np.full(n, idx, dtype=np.int64))
        off += n
    empty = np.zeros(0, np.int64)
    ev_stamp = np.concatenate(stamps) if stamps else empty
    ev_stream = np.concatenate(stream_of) if stamps else empty
    ev_seq = np.concatenate(seqs) if stamps else empty
    ev_model = np.concatenate(mrows) if stamps else empty
    order = np.lexsort((ev_seq, ev_stream, ev_stamp))
    ev_stamp, ev_stream, ev_seq = ev_stamp[order], ev_stream[order], ev_seq[order]
    ev_model = np.ascontiguousarray(ev_model[order])
    ev_row = order.astype(np.int64)
    ev_dup = np.zeros(total, dtype=np.bool_)
    if total > 1:
        ev_dup[1:] = (
            (ev_stamp[1:] == ev_stamp[:-1])
            & (ev_stream[1:] == ev_stream[:-1])
            & (ev_seq[1:] == ev_seq[:-1])
        )
    ev_pre = np.zeros(total, dtype=np.int64)
    if pose_batches:
        vals, cov, masks = _pose_events(
            core, pose_batches, ev_stream, ev_dup, ev_row, ev_pre, vals, cov, masks
        )
    mm = core.motion_model
    cap = 3 + (int(ev_stamp[-1] - ev_stamp[0]) // period if total else 0)
    out_t = np.zeros(cap, dtype=np.int64)
    out_x = np.zeros((cap, mm.dim_x))
    out_P = np.zeros((cap, mm.dim_dx, mm.dim_dx))
    outcome = np.zeros(total, dtype=np.int64)
    n_streams = len(core.stats)
    s_nis = np.zeros((n_streams, 5))  # sum, count, last, down-weighted, last one's dof
    s_nis[:, 2] = math.nan
    s0 = core._initial
    fin_x = np.zeros(mm.dim_x)
    fin_P = np.zeros((mm.dim_dx, mm.dim_dx))
    fin_si = np.zeros(4, dtype=np.int64)
    fin_sin = np.zeros((2, 3))
    fin_n = np.zeros(2, dtype=np.int64)
    status, n_out, failed = step.run_events(
        core._tab, s0.x, s0.P, ev_stamp, ev_stream, ev_dup, ev_row, ev_model,
        ev_pre, vals, cov, masks, period, bool(predict_to_now), out_t, out_x, out_P, outcome,
        s_nis, fin_x, fin_P, fin_si, fin_sin, fin_n,
    )  # fmt: skip
    if status:
        where = f"{type(core.filter).__name__}.predict to {int(ev_stamp[failed])} ns"
        check_status(status, where)
    _absorb(core, ev_stamp, ev_stream, ev_seq, outcome, s_nis, fin_x, fin_P, fin_si, fin_sin,
            fin_n)  # fmt: skip
    return SequenceOutput(out_t[:n_out].copy(), out_x[:n_out].copy(), out_P[:n_out].copy())


def _pose_events(
    core: FusionCore,
    pose_batches: Mapping[int, tuple[MessageBatch, int]],
    ev_stream: IntArray,
    ev_dup: NDArray[np.bool_],
    ev_row: IntArray,
    ev_pre: IntArray,
    vals: FloatArray,
    cov: FloatArray,
    masks: IntArray,
) -> tuple[FloatArray, FloatArray, IntArray]:
    """Differential and relative poses turned into what the core fuses (the same functions on
    the same messages, in the same order), appended to the value tables; ``ev_row`` then
    points at them, and ``ev_pre`` marks a differential stream's first pose (held) and a pose
    at its predecessor's stamp (unusable). A pose before the inputs are complete (waiting) or
    a duplicate is left to the loop, which counts it as the core does."""
    t = core.table
    ready_from = step.first_ready_event(core._tab, ev_stream, ev_row, ev_dup, vals)
    V, D = t.n_values, t.n_dim
    new_vals: list[FloatArray] = []
    new_cov: list[FloatArray] = []
    new_masks: list[int] = []
    base = vals.shape[0]
    for idx, (batch, off) in pose_batches.items():
        spec = core.measurements[idx - core._n_inputs]
        shift = spec.time_offset_ns
        first_pose: SensorMessage | None = None
        prev: SensorMessage | None = None
        for i in np.flatnonzero((ev_stream == idx) & ~ev_dup).tolist():
            if i < ready_from:
                continue  # waiting
            msg = batch.message(int(ev_row[i]) - off)
            if shift:
                msg = msg.shifted(shift)
            if spec.relative:
                if first_pose is None:
                    first_pose = msg
                msg = poses.relative_pose(first_pose, msg)
            if spec.differential:
                a, prev = prev, msg
                if a is None:
                    ev_pre[i] = Pre.HELD
                    continue
                twist = poses.velocity_between(a, msg)
                if twist is None:
                    ev_pre[i] = Pre.UNUSABLE
                    continue
                msg = twist
            d = msg.covariance.shape[0]
            row = np.full(V, np.nan)
            row[: msg.values.size] = msg.values
            c = np.zeros((D, D))
            c[:d, :d] = msg.covariance
            ev_row[i] = base + len(new_vals)
            new_vals.append(row)
            new_cov.append(c)
            new_masks.append(msg.mask)
    if not new_vals:
        return vals, cov, masks
    return (
        np.concatenate([vals, np.array(new_vals)]),
        np.concatenate([cov, np.array(new_cov)]),
        np.concatenate([masks, np.array(new_masks, dtype=np.int64)]),
    )


def _absorb(
    core: FusionCore,
    ev_stamp: IntArray,
    ev_stream: IntArray,
    ev_seq: IntArray,
    outcome: IntArray,
    s_nis: FloatArray,
    fin_x: FloatArray,
    fin_P: FloatArray,
    fin_si: IntArray,
    fin_sin: FloatArray,
    fin_n: IntArray,
) -> None:
    """The core's counters and final state after the pass (its history collapsed into the
    final state: a message older than the last one fused is late)."""
    names = list(core.stats)
    n_streams = len(names)
    counts = np.zeros((n_streams, len(Outcome)), dtype=np.int64)
    np.add.at(counts, (ev_stream, outcome), 1)
    received = np.bincount(ev_stream, minlength=n_streams)
    for i, name in enumerate(names):
        st = core.stats[name]
        st.received += int(received[i])
        st.applied += int(counts[i, Outcome.APPLIED])
        st.gated += int(counts[i, Outcome.GATED])
        st.late += int(counts[i, Outcome.LATE])
        st.waiting += int(counts[i, Outcome.WAITING])
        st.unusable += int(counts[i, Outcome.UNUSABLE])
        st.duplicate += int(counts[i, Outcome.DUPLICATE])
        st.downweighted += int(s_nis[i, 3])
        if s_nis[i, 1]:
            st.nis_sum += float(s_nis[i, 0])
            st.nis_count += int(s_nis[i, 1])
            st.last_nis = float(s_nis[i, 2])
            st.last_nis_dof = int(s_nis[i, 4])
    sensors = [s.sensor for s in core.inputs] + [m.sensor for m in core.measurements]
    sensors += [r.sensor for r in core.ranges]
    for i, sensor in enumerate(sensors):
        mine = ev_stamp[ev_stream == i]
        if mine.size:
            newest = int(mine.max())
            last = core._sensor_last.get(sensor)
            if last is None or newest > last:
                core._sensor_last[sensor] = newest
    if ev_stamp.size:
        core._started_ns = int(ev_stamp[0])
        core._floor_key = (int(ev_stamp[-1]), int(ev_stream[-1]), int(ev_seq[-1]))
    core.fused += int(fin_n[0])
    core.rejected += int(fin_n[1])
    core._floor = KernelState(
        fin_x,
        fin_P,
        fin_si,
        fin_sin,
        core._initial.previous_pose,
        core._initial.first_pose,
    )
