"""``vind replay --rate X``: a recording replayed through the real transport.

The recording's streams are published by one node at ``rate`` × real time over ZeroMQ (tcp on
loopback) and fused by live :class:`~vind.node.runtime.FilterNode` s — the path a deployed
system takes, timing and all — while ``vind replay`` without ``--rate`` feeds the same
:class:`~vind.fusion.FusionCore` directly, as fast as the CPU allows.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from vind.apps.replay import FilterTrack, ReplayResult, bind_streams, stats_table
from vind.config import VindConfig
from vind.errors import ConfigError
from vind.fusion.plan import build_fusion
from vind.interop import Recording
from vind.msg import Estimate, EstimateData, SensorMessage

__all__ = ["replay_paced"]


def replay_paced(
    config: VindConfig,
    recording: Recording,
    rate: float,
    filters: Sequence[str] | None = None,
) -> ReplayResult:
    """Publish the recording at ``rate`` × real time through the transport into live filter
    nodes; returns their estimates as tracks (the stamps are the recording's)."""
    from vind.node.clock import ReplayClock
    from vind.node.inproc import InprocSystem
    from vind.node.runtime import FilterNode

    if not rate > 0:
        raise ConfigError(f"--rate: expected a positive factor, got {rate}")
    if not math.isfinite(rate):
        # every message would be due at once: most arrive late at the filters and are dropped
        raise ConfigError(f"--rate: expected a finite factor, got {rate}")
    names = [f.name for f in config.filters()] if filters is None else list(filters)
    t_wall0 = time.perf_counter()
    # the filters' clock is the recording's: timers (output rate) and predict-to-now follow it
    clock = ReplayClock(recording.start_ns)
    with InprocSystem(kind="tcp", status_period_s=0) as system:
        fnode = system.node("replay-filters", clock=clock)
        nodes = {n: FilterNode(fnode, config, n, build_fusion(config, n)) for n in names}
        collected: dict[str, list[EstimateData]] = {n: [] for n in names}
        listener = system.node("replay-listener")
        for n, fn in nodes.items():
            listener.subscribe(fn.plan.topic, collected[n].append, Estimate)
        source = system.node("replay-source")
        events: list[tuple[int, str, SensorMessage]] = []
        topics: dict[str, object] = {}
        for fn in nodes.values():
            for name, batch in bind_streams(fn.plan, config, recording):
                b = next(x for x in fn.plan.bindings if x.stream == name)
                if b.topic in topics:
                    continue
                topics[b.topic] = source.publisher(b.topic, b.kind, hwm=100_000)
                stamps = batch.stamps_ns.tolist()
                events += [(stamps[i], b.topic, batch.message(i)) for i in range(len(batch))]
        events.sort(key=lambda e: (e[0], e[1]))
        system.spin_until(
            lambda: all(p.subscriber_count() > 0 for p in topics.values()),  # type: ignore[attr-defined]
            timeout_s=10,
        )
        system.start()
        t0_rec = events[0][0] if events else 0
        t0 = time.monotonic_ns()
        for stamp, topic, msg in events:
            due = t0 + round((stamp - t0_rec) / rate)
            delay = (due - time.monotonic_ns()) * 1e-9
            if delay > 0:
                time.sleep(delay)
            if stamp > clock.now_ns():
                clock.set_ns(stamp)
            topics[topic].publish(msg)  # type: ignore[attr-defined]
        time.sleep(0.5)
    tracks: dict[str, FilterTrack] = {}
    for n, fn in nodes.items():
        ests = collected[n]
        mm = fn.core.motion_model
        stats = stats_table(fn.core)
        pos = np.array([e.pose.values[:3] if e.pose is not None else np.zeros(3) for e in ests])
        quat = np.array([e.pose.values[3:] if e.pose is not None else [1.0, 0, 0, 0] for e in ests])
        tracks[n] = FilterTrack(
            n,
            mm.name,
            mm.state_names,
            mm.error_names,
            np.array([e.stamp_ns for e in ests], dtype=np.int64),
            np.array([e.state for e in ests]).reshape(len(ests), mm.dim_x),
            np.array([e.covariance for e in ests]).reshape(len(ests), mm.dim_dx, mm.dim_dx),
            pos.reshape(len(ests), 3),
            quat.reshape(len(ests), 4),
            stats,
            time.perf_counter() - t_wall0,
        )
    return ReplayResult(recording.source, recording.duration_s, tracks)
