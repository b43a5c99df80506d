"""The live filter node and the offline replay give bit-identical results on the same messages,
even when the live messages arrive out of order (within the lag window); so does the replay's
compiled pass (FusionCore.run_sequence)."""

from __future__ import annotations

import functools

import numpy as np

from vind.apps.demo import config_dir, to_recording
from vind.apps.replay import bind_streams
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.node.clock import ReplayClock
from vind.node.inproc import InprocSystem
from vind.node.runtime import FilterNode
from vind.sim.recording import simulate
from vind.sim.scenarios import pioneer_paper_scenario


def _caught_up(node: FilterNode, sent: int) -> bool:
    return sum(s.received for s in node.core.stats.values()) >= sent


def test_live_filter_node_equals_replay() -> None:
    cfg = load_config(config_dir() / "xsens_both.yaml")
    rec = to_recording(simulate(pioneer_paper_scenario(8.0), seed=4))
    offline = build_fusion(cfg, "ekf")
    streams = bind_streams(offline, cfg, rec)
    events = sorted(
        ((int(b.stamps_ns[i]), name, b.message(i)) for name, b in streams for i in range(len(b))),
        key=lambda e: (e[0], e[1]),
    )
    for _, name, msg in events:
        offline.core.push(name, msg)

    rng = np.random.default_rng(0)
    arrival = [t + int(rng.uniform(0, 0.2e9)) for t, _, _ in events]  # up to 0.2 s late
    # the filter node's clock is the recording's (a replay clock at each message's arrival):
    # its stamps are checked against it (issue 15), simulated from 0 they are far from the wall
    clock = ReplayClock(events[0][0])
    with InprocSystem(status_period_s=0) as system:
        fnode = system.node("ekf", clock=clock)
        live = FilterNode(fnode, cfg, "ekf")
        src = system.node("recorder")
        pubs = {b.stream: src.publisher(b.topic, b.kind, hwm=100_000) for b in live.plan.bindings}
        system.spin_until(
            lambda: all(p.subscriber_count() > 0 for p in pubs.values()), timeout_s=10
        )
        order = np.argsort(arrival, kind="stable")
        sent = 0
        # deliver in arrival order: a flood would let one topic's socket run ahead of another's
        # by seconds, which no paced live stream does
        for start in range(0, len(order), 20):
            for i in order[start : start + 20]:
                _, name, msg = events[i]
                clock.set_ns(max(clock.now_ns(), arrival[i]))
                pubs[name].publish(msg)
                sent += 1
            system.spin_until(functools.partial(_caught_up, live, sent), timeout_s=30)
    assert sum(s.late for s in live.core.stats.values()) == 0
    assert np.array_equal(live.core.belief.x, offline.core.belief.x)
    assert np.array_equal(live.core.belief.P, offline.core.belief.P)
    assert live.core.stamp_ns == offline.core.stamp_ns
    # and `vind replay`'s compiled pass over the same recording gives the same belief
    fast = build_fusion(cfg, "ekf")
    period_ns = round(1e9 / fast.output_rate_hz)
    out = fast.core.run_sequence(streams, output_period_ns=period_ns, predict_to_now=True)
    assert out is not None
    assert np.array_equal(fast.core.belief.x, live.core.belief.x)
    assert np.array_equal(fast.core.belief.P, live.core.belief.P)
    assert fast.core.stamp_ns == live.core.stamp_ns
