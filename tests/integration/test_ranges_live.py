"""A Range sensor live: raw beacon ranges travel as ``Range`` messages over ZeroMQ into the
filter node, which fuses them as the replay does (bit for bit on the same messages), and under
``vind run`` a simulated beacon radio's node feeds a filter in another process."""

from __future__ import annotations

import functools
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.config import load_config
from vind.fusion.plan import FusionPlan, build_fusion
from vind.msg import Estimate, FilterDiagnostics, MessageBatch, MessageKind, SensorMessage
from vind.node import InprocSystem, Node, NodeOptions
from vind.node.clock import ReplayClock
from vind.node.launcher import Launcher
from vind.node.runtime import FilterNode
from vind.sim.recording import SimRecording, simulate
from vind.sim.scenarios import pioneer_paper_scenario
from vind.transport.options import DirectoryOptions

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "pioneer"
CONFIG = EXAMPLES / "xsens_ranges.yaml"


def _simulated(
    plan: FusionPlan, duration_s: float, seed: int
) -> tuple[list[tuple[str, MessageBatch]], SimRecording]:
    """The plan's streams from one simulated run (the Xsens's accelerometer and gyro messages
    and the Hexamite's raw ranges), and the run itself, with its ground truth."""
    scenario = pioneer_paper_scenario(duration_s)
    rec = simulate(scenario, seed=seed)
    (hexamite,) = [s for s in scenario.sensors if s.name == "hexamite"]
    ranges = hexamite.range_messages(rec.samples["hexamite"], beacon_position=False)  # type: ignore[attr-defined]
    by_kind: dict[MessageKind, list[SensorMessage]] = {}
    for m in rec.streams["xsens"]:
        by_kind.setdefault(m.kind, []).append(m)
    out = []
    for b in plan.bindings:
        msgs = ranges if b.kind is MessageKind.RANGE else by_kind[b.kind]
        out.append((b.stream, MessageBatch.from_messages(msgs)))
    return out, rec


def _caught_up(node: FilterNode, sent: int) -> bool:
    return sum(s.received for s in node.core.stats.values()) >= sent


@pytest.mark.integration
def test_live_ranges_over_zeromq_equal_the_replay() -> None:
    cfg = load_config(CONFIG)
    offline = build_fusion(cfg, "ekf")
    streams, _ = _simulated(offline, 8.0, seed=0)  # the run the example starts from
    period_ns = round(1e9 / offline.output_rate_hz)
    offline.core.run_sequence(streams, output_period_ns=period_ns, predict_to_now=True)
    radio = offline.core.stats["hexamite_ranges"]
    assert radio.applied > 200 and radio.unusable == 0  # 10 Hz × 4 receivers, most heard

    events = sorted(
        ((int(b.stamps_ns[i]), name, b.message(i)) for name, b in streams for i in range(len(b))),
        key=lambda e: (e[0], e[1]),
    )
    rng = np.random.default_rng(1)
    # up to 0.1 s late; the ranges of one sample (one per receiver heard, equal stamps) leave
    # the radio together, in order: the transport's sequence numbers then order them as the
    # recording's do
    delay: dict[tuple[int, str], int] = {}
    arrival = [t + delay.setdefault((t, name), int(rng.uniform(0, 0.1e9))) for t, name, _ in events]
    # the filter node checks stamps against its clock: simulated from 0, they need the
    # recording's clock (a replay clock at each message's arrival, as vind replay --rate has)
    clock = ReplayClock(events[0][0])
    with InprocSystem(status_period_s=0) as system:
        live = FilterNode(system.node("ekf", clock=clock), cfg, "ekf")
        src = system.node("radio")
        pubs = {b.stream: src.publisher(b.topic, b.kind, hwm=100_000) for b in live.plan.bindings}
        system.spin_until(
            lambda: all(p.subscriber_count() > 0 for p in pubs.values()), timeout_s=10
        )
        sent = 0
        order = np.argsort(arrival, kind="stable")
        for start in range(0, len(order), 20):
            for i in order[start : start + 20]:
                _, name, msg = events[i]
                clock.set_ns(max(clock.now_ns(), arrival[i]))
                pubs[name].publish(msg)
                sent += 1
            system.spin_until(functools.partial(_caught_up, live, sent), timeout_s=30)
    assert sum(s.late for s in live.core.stats.values()) == 0
    # the counters describe the events as last applied (a gate decision revised when a late
    # message rewinds the history is counted as revised), as the replay counts them
    live_radio = live.core.stats["hexamite_ranges"]
    assert (live_radio.applied, live_radio.gated, live_radio.waiting) == (
        radio.applied,
        radio.gated,
        radio.waiting,
    )
    assert (live.core.fused, live.core.rejected) == (offline.core.fused, offline.core.rejected)
    assert np.array_equal(live.core.belief.x, offline.core.belief.x)
    assert np.array_equal(live.core.belief.P, offline.core.belief.P)


# the example's two sensors and its filter alone (every sensor of a configuration gets a node)
RUN_CONFIG = """\
version: 1
system: {name: ranges-run-test}
directory: {endpoint: "tcp://127.0.0.1:%(port)d", ttl_s: 2.0, refresh_s: 0.5}
topology:
  sensors:
    xsens: {message: imu, consumers: {ekf: input}}
    hexamite_ranges: {message: Range, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    xsens:
      rate_hz: 100
      driver: {kind: sim, options: {sensor: xsens, duration_s: 60}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
      extrinsic: {translation: [0.0, 0.0, 0.25]}
      timeout_s: 0.3
    hexamite_ranges:
      rate_hz: 10
      driver: {kind: sim, options: {sensor: hexamite, duration_s: 60}}
      noise: {std: [0.015]}
      extrinsic: {translation: [-0.05, 0.0, 0.45]}
      time_offset_s: -0.030
      timeout_s: 1.0
      mahalanobis_threshold: 16.0
      producer_options:
        beacons: {0: [-4.0, -3.0, 2.8], 1: [4.0, -3.0, 2.8], 2: [4.0, 3.0, 2.8],
                  3: [-4.0, 3.0, 2.8]}
  filters:
    ekf:
      motion_model: planar_imu
      process_noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-4, 1.0e-6, 1.0e-5, 1.0e-5, 1.0e-8]}
      initial_state: {x: 0.06, y: -1.90, yaw: 0.05}
      initial_covariance: {diagonal: [0.25, 0.25, 0.01, 0.01, 0.1, 0.01, 0.01, 1.0e-4]}
      output_rate_hz: 20
      lag_window_s: 0.5
"""


def _ranges_fused(diagnostics: list[Any]) -> int:
    if not diagnostics:
        return 0
    return int(sum(d.fused for d in diagnostics[-1].sensors if d.sensor == "hexamite_ranges"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.integration
@pytest.mark.slow
def test_a_range_sensor_runs_under_vind_run(tmp_path: Path) -> None:
    """``vind run`` of the example: the Hexamite's node publishes its ranges, the filter
    node fuses them, and its estimate follows the replay of the same simulated run."""
    port = _free_port()
    cfg_path = tmp_path / "ranges.yaml"
    cfg_path.write_text(RUN_CONFIG % {"port": port}, encoding="utf-8")
    cfg = load_config(cfg_path)
    offline = build_fusion(cfg, "ekf")
    streams, rec = _simulated(offline, 60.0, seed=0)  # as the sim drivers simulate it
    track = offline.core.run_sequence(
        streams, output_period_ns=round(1e9 / offline.output_rate_hz), predict_to_now=True
    )
    # compile (or load) the filter node's kernels here first, so that the node, which loads
    # them from the same cache, subscribes before the simulated run starts
    build_fusion(cfg, "ekf").core.warm_up()
    launcher = Launcher(cfg_path, log_dir=tmp_path / "logs")
    estimates: list[Any] = []
    diagnostics: list[Any] = []
    monitor: Node | None = None
    try:
        launcher.start(start_delay_s=10.0)  # every node up before sim time 0
        monitor = Node(
            "monitor",
            NodeOptions(
                directory=DirectoryOptions(endpoint=launcher.directory_endpoint), status_period_s=0
            ),
        )
        monitor.subscribe("ekf", estimates.append, Estimate)
        monitor.subscribe("ekf/diagnostics", diagnostics.append, FilterDiagnostics)
        monitor.start()
        deadline = time.monotonic() + 90
        while not (
            estimates and not estimates[-1].missing_sensors and _ranges_fused(diagnostics) > 300
        ):
            launcher.poll()
            assert time.monotonic() < deadline, f"no fused estimate; events: {launcher.events}"
            time.sleep(0.1)
        diag, last = diagnostics[-1], estimates[-1]
        events = list(launcher.events)
    finally:
        if monitor is not None:
            monitor.close()
        launcher.stop()
    assert not [e for e in events if e.what == "restarting"], events
    radio = {d.sensor: d for d in diag.sensors}["hexamite_ranges"]
    assert radio.role == "measurement" and radio.fused > 300
    t_sim = last.stamp_ns - launcher.start_ns  # the drivers map sim time 0 to start_ns
    k = int(np.searchsorted(track.stamps_ns, t_sim))
    assert 0 < k < len(track.stamps_ns)
    x_replay = track.states[k - 1]
    truth = rec.trajectory.evaluate(t_sim / 1e9)
    xy_live = np.asarray(last.pose.values[:2])
    names = list(last.covariance_names)
    i_xy = [names.index("x"), names.index("y")]
    P_xy = last.covariance[np.ix_(i_xy, i_xy)]
    err = xy_live - truth.position_m[0, :2]
    yaw = last.state[list(last.state_names).index("yaw")]
    yaw_err = np.angle(np.exp(1j * (yaw - truth.yaw_rad[0])))
    # live, the filter fuses what arrived in time (on a loaded machine a node may start after
    # sim time 0, the filter from a robot that has moved, and the ranges pull it back through
    # the gate's 4 sigma), so its estimate is held to the truth, with the covariance it states,
    # and to the replay closely rather than bit for bit (the test above feeds both the same
    # messages and compares bits); the replay's own error on this run stays under 0.2 m
    assert np.hypot(*err) < 0.15, (err, t_sim)
    assert float(err @ np.linalg.solve(P_xy, err)) < 18.4, (err, P_xy)  # χ²(2) at 99.99 %
    assert abs(yaw_err) < 0.3, yaw_err
    assert np.hypot(*(xy_live - x_replay[:2])) < 0.15, (xy_live, x_replay[:2])
