"""The live FilterNode: estimates, diagnostics, set-pose and reset over inproc transport."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from vind.config import load_config_text
from vind.msg import Estimate, FilterDiagnostics, Header, MessageKind, sensor_message
from vind.node.inproc import InprocSystem
from vind.node.runtime import FilterNode

CONFIG = """\
version: 1
topology:
  sensors:
    pose: {message: Pose2D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    pose:
      rate_hz: 10
      driver: {kind: replay}
      noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-4]}
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]}
      initial_covariance: {diagonal: [10, 10, 1, 1, 1, 1]}
      output_rate_hz: 50
"""


def test_filter_node_estimates_diagnostics_set_pose_reset() -> None:
    cfg = load_config_text(CONFIG, "f.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("f")
        fn = FilterNode(node, cfg, "f")
        src = system.node("src")
        pub = src.publisher("pose", MessageKind.POSE2D)
        set_pose = src.publisher("f/set_pose", MessageKind.POSE2D)
        reset = src.publisher("f/reset", Header)
        got: list[object] = []
        diags: list[object] = []
        listener = system.node("listener")
        listener.subscribe("f", got.append, Estimate)
        listener.subscribe("f/diagnostics", diags.append, FilterDiagnostics)
        system.spin_until(lambda: pub.subscriber_count() > 0 and reset.subscriber_count() > 0)
        now = node.clock.now_ns()
        for i in range(5):
            pub.publish(sensor_message(MessageKind.POSE2D, now + i * 10**7, [1, 2, 0], np.eye(3)))
        system.spin_until(lambda: fn.core.stats["pose"].applied == 5 and len(got) > 0)
        assert abs(fn.core.belief.x[0] - 1.0) < 0.05
        system.spin_until(lambda: len(diags) > 0, timeout_s=3)
        d = diags[-1]
        assert [s.stream for s in d.sensors] == ["pose"]  # type: ignore[attr-defined]
        # set-pose: a planar filter's natural pose, Pose2D (x, y, yaw)
        assert fn.set_pose_kind is MessageKind.POSE2D
        set_pose.publish(sensor_message(MessageKind.POSE2D, now, [5, 6, 0.5], np.eye(3) * 1e-6))
        system.spin_until(lambda: abs(fn.core.belief.x[0] - 5.0) < 1e-9)
        assert abs(fn.core.belief.x[1] - 6.0) < 1e-9 and abs(fn.core.belief.x[2] - 0.5) < 1e-9
        e = fn.core.motion_model.error_names.index("x")
        assert fn.core.belief.P[e, e] == 1e-6
        reset.publish_raw(Header())
        system.spin_until(lambda: abs(fn.core.belief.x[0]) < 1e-12)


def test_a_range_sensor_is_fused_live() -> None:
    text = CONFIG.replace("{message: Pose2D, consumers", "{message: Range, consumers").replace(
        "noise: {diagonal: [1.0e-4, 1.0e-4, 1.0e-4]}",
        "noise: {diagonal: [1.0e-4]}\n      producer_options: {beacons: {1: [0, 0], 2: [5, 0]}}",
    )
    cfg = load_config_text(text, "r.yaml")
    with InprocSystem(status_period_s=0) as system:
        fn = FilterNode(system.node("f"), cfg, "f", None)
        (binding,) = fn.plan.bindings
        assert (binding.topic, binding.kind) == ("pose", MessageKind.RANGE)
        radio = system.node("radio").publisher("pose", MessageKind.RANGE)
        system.spin_until(lambda: radio.subscriber_count() > 0, timeout_s=10)
        now = system.node("radio").clock.now_ns()
        nan = float("nan")
        for i, (beacon, r) in enumerate([(1, 1.0), (2, 4.0), (1, 1.0), (2, 4.0)]):
            radio.publish(
                sensor_message(
                    MessageKind.RANGE,
                    now + i * 1_000_000,
                    [r, beacon, nan, nan, nan],
                    [[1e-4]],
                    seq=i,
                )
            )
        system.spin_until(lambda: fn.core.stats["pose"].applied == 4, timeout_s=10)


def test_a_3d_filter_takes_a_pose3d_on_set_pose() -> None:
    from pathlib import Path

    path = Path(__file__).resolve().parents[3] / "examples" / "robot_localization" / "bag1_ekf.yaml"
    cfg = load_config_text(path.read_text(encoding="utf-8"), str(path))
    with InprocSystem(status_period_s=0) as system:
        fn = FilterNode(system.node("husky"), cfg, "husky")
        assert fn.set_pose_kind is MessageKind.POSE3D
        src = system.node("src")
        set_pose = src.publisher("husky/set_pose", MessageKind.POSE3D)
        system.spin_until(lambda: set_pose.subscriber_count() > 0)
        q = [np.cos(0.25), 0.0, 0.0, np.sin(0.25)]  # yaw 0.5 rad
        cov = np.eye(6) * 1e-4
        msg = sensor_message(MessageKind.POSE3D, 0, [5, 6, 7, *q], cov, mask=0b100111)
        set_pose.publish(msg)
        names = fn.core.motion_model.state_names
        system.spin_until(lambda: abs(fn.core.belief.x[names.index("x")] - 5.0) < 1e-9)
        x = fn.core.belief.x
        assert abs(x[names.index("z")] - 7.0) < 1e-9
        assert abs(x[names.index("yaw")] - 0.5) < 1e-9


def _more_than(items: list[Any], n: int) -> bool:
    return len(items) > n


def test_publishing_on_update_gives_an_estimate_per_message_or_per_backlog() -> None:
    # a timer of one tick per 100 s, which never fires here: every estimate comes from messages
    on_update = "output_rate_hz: 0.01\n      publish_on_update: true"
    text = CONFIG.replace("output_rate_hz: 50", on_update)
    cfg = load_config_text(text, "f.yaml")
    with InprocSystem(status_period_s=0) as system:
        fn = FilterNode(system.node("f"), cfg, "f")
        assert fn.plan.publish_on_update
        src = system.node("src")
        pub = src.publisher("pose", MessageKind.POSE2D)
        got: list[Any] = []
        system.node("listener").subscribe("f", got.append, Estimate)
        system.spin_until(lambda: pub.subscriber_count() > 0)
        now = src.clock.now_ns()
        stamps = [now + i * 10**7 for i in range(40)]
        # one at a time, each taken before the next is sent: an estimate for each, at its stamp
        for k, t in enumerate(stamps[:20]):
            pub.publish(sensor_message(MessageKind.POSE2D, t, [1, 2, 0], np.eye(3)))
            system.spin_until(functools.partial(_more_than, got, k), timeout_s=5)
        assert [e.stamp_ns for e in got] == stamps[:20]
        # a message that leaves the belief at the same stamp publishes nothing more
        pub.publish(sensor_message(MessageKind.POSE2D, stamps[19], [1, 2, 0], np.eye(3)))
        system.spin_until(lambda: fn.core.stats["pose"].received == 21, timeout_s=5)
        system.spin_until(lambda: not fn._publish_pending, timeout_s=5)
        assert fn.estimates_published == 20
        # twenty queued at once (a node behind): fewer estimates, the last at the newest message
        for t in stamps[20:]:
            pub.publish(sensor_message(MessageKind.POSE2D, t, [1, 2, 0], np.eye(3)))
        system.spin_until(lambda: bool(got) and got[-1].stamp_ns == stamps[-1], timeout_s=5)
        later = [e.stamp_ns for e in got[20:]]
        assert 1 <= len(later) < 20 and set(later) <= set(stamps[20:])
        assert later == sorted(later)


def test_a_sensor_fallen_silent_degrades_the_filter_node() -> None:
    from vind.node.status import HEALTH_DEGRADED

    text = CONFIG.replace(
        "      noise: {diagonal: [1.0e-4", "      timeout_s: 0.2\n      noise: {diagonal: [1.0e-4"
    )
    cfg = load_config_text(text, "f.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("f")
        fn = FilterNode(node, cfg, "f")
        pub = system.node("src").publisher("pose", MessageKind.POSE2D)
        got: list[Any] = []
        system.node("listener").subscribe("f", got.append, Estimate)
        system.spin_until(lambda: pub.subscriber_count() > 0)
        pub.publish(sensor_message(MessageKind.POSE2D, node.clock.now_ns(), [1, 2, 0], np.eye(3)))
        system.spin_until(lambda: fn.core.stats["pose"].applied == 1)
        fn.publish_diagnostics()
        assert node.last_error == ""  # just heard from
        # then nothing: the belief's stamp stays at the message, the clock goes on
        system.spin_until(lambda: bool(got) and got[-1].missing_sensors == ("pose",), timeout_s=3)
        fn.publish_diagnostics()
        assert node.last_error == "f: no data from pose for longer than its timeout_s"
        assert node.health() == HEALTH_DEGRADED
