"""Issue 15, items 1 and 2: time is checked against the node's clock, and the estimate can
never die. Each scenario of the issue, reproduced on a real node loop (zmq inproc sockets)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest

from vind.config import VindConfig, load_config_text
from vind.errors import MessageError
from vind.fusion.plan import build_fusion
from vind.msg import (
    Estimate,
    EstimateFlag,
    FilterDiagnostics,
    MessageKind,
    SensorMessage,
    sensor_message,
    validate_rows,
)
from vind.node.inproc import InprocSystem
from vind.node.runtime import FilterNode, belief_healthy
from vind.node.status import health_name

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
      use_message_covariance: true
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]}
      initial_covariance: {diagonal: [10, 10, 1, 1, 1, 1]}
      output_rate_hz: 50
%(extra)s
"""


def _config(extra: str = "") -> VindConfig:
    return load_config_text(CONFIG % {"extra": extra}, "rel.yaml")


def _pose(stamp_ns: int, xy: tuple[float, float], var: float = 1e-2, seq: int = 0) -> SensorMessage:
    return sensor_message(
        MessageKind.POSE2D, stamp_ns, [xy[0], xy[1], 0.0], np.eye(3) * var, seq=seq
    )


class _Rig:
    """A filter node, a sensor publishing its poses and a listener of the estimates."""

    def __init__(self, system: InprocSystem, extra: str = "") -> None:
        self.system = system
        self.node = system.node("f")
        self.fn = FilterNode(self.node, _config(extra), "f")
        src = system.node("src")
        self.pub = src.publisher("pose", MessageKind.POSE2D)
        self.estimates: list[object] = []
        self.diags: list[object] = []
        listener = system.node("listener")
        listener.subscribe("f", self.estimates.append, Estimate)
        listener.subscribe("f/diagnostics", self.diags.append, FilterDiagnostics)
        system.spin_until(lambda: self.pub.subscriber_count() > 0, timeout_s=10)

    def received(self) -> int:
        return self.fn.core.stats["pose"].received + sum(self.fn.refused["pose"].values())


def test_a_stamp_an_hour_ahead_is_refused_and_later_messages_still_fuse(
    record_property: Callable[[str, object], None],
) -> None:
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system)
        now = rig.node.clock.now_ns()
        rig.pub.publish(_pose(now, (1.0, 2.0), seq=0))
        rig.pub.publish(_pose(now + 3600 * 10**9, (1.0, 2.0), seq=1))  # a broken clock
        for i in range(2, 7):
            rig.pub.publish(_pose(now + i * 10**7, (1.0, 2.0), seq=i))
        system.spin_until(lambda: rig.received() == 7, timeout_s=10)
        st = rig.fn.core.stats["pose"]
        # before the fix: the +1 h stamp was fused and all 5 later messages were late
        assert rig.fn.refused["pose"] == {"future": 1}
        assert (st.applied, st.late) == (6, 0)
        assert rig.fn.clock_ahead_s["pose"] == pytest.approx(3600, abs=5)
        # the sensor's clock shows in the node's status and in the filter's diagnostics
        assert health_name(rig.node.health()) == "DEGRADED"
        assert "future" in rig.node.last_error and "clock is off" in rig.node.last_error
        assert dict(rig.node.status().rejected_by_reason) == {"future": 1}
        # diagnostics go out every second: one published before the messages came (a slow
        # set-up on a loaded machine) does not count them yet, the next one does
        system.spin_until(
            lambda: bool(rig.diags) and bool(rig.diags[-1].sensors[0].refused),  # type: ignore[attr-defined]
            timeout_s=5,
        )
        d = rig.diags[-1].sensors[0]  # type: ignore[attr-defined]
        assert dict(d.refused) == {"future": 1} and d.clock_ahead_s > 3500
        record_property("figures", f"refused future 1, fused {st.applied}/6 real, late {st.late}")


def test_the_largest_stamp_neither_hangs_the_loop_nor_stops_the_estimates(
    record_property: Callable[[str, object], None],
) -> None:
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system, "      predict_to_now: true")
        now = rig.node.clock.now_ns()
        rig.pub.publish(_pose(now, (1.0, 2.0), seq=0))
        rig.pub.publish(_pose(2**63 - 1, (1.0, 2.0), seq=1))
        system.spin_until(lambda: rig.received() == 2, timeout_s=10)
        n = len(rig.estimates)
        system.spin_until(lambda: len(rig.estimates) >= n + 5, timeout_s=5)  # still publishing
        assert rig.fn.refused["pose"] == {"future": 1}
        assert rig.node.rejections == {"future": 1}
        record_property("figures", f"refused future 1; {len(rig.estimates) - n} estimates after")


def test_an_absurdly_old_stamp_is_refused_as_stale() -> None:
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system, "      stamp_max_age_s: 5")
        now = rig.node.clock.now_ns()
        rig.pub.publish(_pose(0, (1.0, 2.0), seq=0))  # 1970: a prediction across 56 years
        rig.pub.publish(_pose(now - 10 * 10**9, (1.0, 2.0), seq=1))
        rig.pub.publish(_pose(now, (1.0, 2.0), seq=2))
        system.spin_until(lambda: rig.received() == 3, timeout_s=10)
        assert rig.fn.refused["pose"] == {"stale": 2}
        assert rig.fn.core.stats["pose"].applied == 1


def test_one_prediction_takes_a_bounded_number_of_steps(
    record_property: Callable[[str, object], None],
) -> None:
    # the core alone (no node clock): a stamp 2⁶³−1 after a normal one is one prediction of at
    # most MAX_PREDICT_STEPS steps, not 10¹¹ steps of 0.1 s
    plan = build_fusion(_config(), "f")
    core = plan.core
    core.warm_up()
    core.push("pose", _pose(10**9, (1.0, 2.0)))
    t0 = time.monotonic()
    core.push("pose", _pose(2**63 - 1, (1.0, 2.0), seq=1))
    took = time.monotonic() - t0
    assert took < 30  # generous under load; unbounded it would take days
    assert belief_healthy(core.belief.x, core.belief.P)
    record_property("figures", f"one 2^63-1 ns prediction: {took * 1e3:.0f} ms, finite")


def test_a_finite_outlier_is_refused_as_implausible(
    record_property: Callable[[str, object], None],
) -> None:
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system)
        now = rig.node.clock.now_ns()
        rig.pub.publish(_pose(now, (1.0, 2.0), seq=0))
        for i, v in enumerate((1e300, 1e150, 1e50, -1e8), start=1):
            rig.pub.publish(_pose(now + i * 10**6, (v, 2.0), seq=i))
        rig.pub.publish(_pose(now + 10**7, (1.0, 2.0), var=1e200, seq=9))  # absurd variance
        system.spin_until(lambda: rig.received() == 6, timeout_s=10)
        assert rig.fn.refused["pose"] == {"implausible": 5}
        b = rig.fn.core.belief
        assert belief_healthy(b.x, b.P) and abs(b.x[0] - 1.0) < 0.1
        assert "implausible: a variance of 1e+200, beyond 1e+12" in rig.node.last_error
        n = len(rig.estimates)
        system.spin_until(lambda: len(rig.estimates) >= n + 3, timeout_s=5)
        record_property("figures", "1e300, 1e150, 1e50, -1e8 m and variance 1e200: 5 refused")


def test_a_belief_gone_non_finite_is_flagged_and_reinitialised(
    record_property: Callable[[str, object], None],
) -> None:
    # without the plausibility bounds (raised out of the way), 1e300 makes the belief NaN, as the
    # issue found; the node detects it, flags DIVERGED and goes on from its last good belief
    huge = "      limits: {position_m: 1.0e308, variance: 1.0e308}"
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system, huge)
        now = rig.node.clock.now_ns()
        for i in range(5):
            rig.pub.publish(_pose(now + i * 10**6, (1.0, 2.0), seq=i))
        system.spin_until(lambda: rig.fn.last_good is not None, timeout_s=10)
        rig.pub.publish(_pose(now + 10**7, (1e300, 2.0), seq=10))  # x ~ 1e299, P still finite
        rig.pub.publish(_pose(now + 2 * 10**7, (1e300, 2.0), seq=11))  # P non-finite
        t_bad = time.monotonic()
        system.spin_until(lambda: rig.fn.recoveries >= 1, timeout_s=10)
        recovered_ms = (time.monotonic() - t_bad) * 1e3
        system.spin_until(
            lambda: any(
                e.status & EstimateFlag.DIVERGED  # type: ignore[attr-defined]
                for e in rig.estimates
            ),
            timeout_s=5,
        )
        for e in rig.estimates:  # every published estimate is finite and semi-definite
            assert belief_healthy(e.state, e.covariance)  # type: ignore[attr-defined]
        assert rig.node.rejections.get("diverged", 0) >= 1
        # it fuses on: new measurements move it again, no operator needed
        applied = rig.fn.core.stats["pose"].applied
        for i in range(20, 60):
            rig.pub.publish(_pose(now + i * 10**7, (3.0, 4.0), seq=i))
        system.spin_until(lambda: rig.fn.core.stats["pose"].applied == applied + 40, timeout_s=10)
        assert 2.0 < rig.fn.core.belief.x[0] < 4.5  # from the last good belief (x ≈ 1) towards 3
        record_property(
            "figures",
            f"re-initialised {recovered_ms:.0f} ms after the bad message; 0 bad estimates",
        )
        assert belief_healthy(rig.fn.core.belief.x, rig.fn.core.belief.P)


@pytest.mark.parametrize("var", [1e-20, 1e-30, 1e-300, 5e-324])
def test_tiny_positive_variances_are_floored_like_zero_ones(var: float) -> None:
    plan = build_fusion(_config(), "f")
    core = plan.core
    rng = np.random.default_rng(7)
    for i in range(200):
        xy = (float(rng.normal(1, 0.01)), float(rng.normal(2, 0.01)))
        core.push("pose", _pose(10**9 + i * 10**7, xy, var=var, seq=i))
        P = core.belief.P
        assert belief_healthy(core.belief.x, P), (i, np.linalg.eigvalsh(P)[0])
        assert np.all(np.diag(P) > 0)


def test_a_non_psd_covariance_is_rejected_at_validation() -> None:
    bad = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # correlation 2
    with pytest.raises(MessageError, match="positive semi-definite"):
        sensor_message(MessageKind.POSE2D, 1, [0.0, 0.0, 0.0], bad)
    verdict = validate_rows(
        MessageKind.POSE2D, [1, 2], np.zeros((2, 3)), np.stack([bad, np.eye(3)]), [7, 7]
    )
    assert verdict.accepted.tolist() == [False, True]
    assert "positive semi-definite" in str(verdict.reasons[0])
    # a valid correlated covariance passes, so does rounding of one
    ok = np.array([[1.0, 0.999, 0.0], [0.999, 1.0, 0.0], [0.0, 0.0, 1.0]])
    sensor_message(MessageKind.POSE2D, 1, [0.0, 0.0, 0.0], ok)
    edge = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # singular, valid
    sensor_message(MessageKind.POSE2D, 1, [0.0, 0.0, 0.0], edge)  # accepted: no error
