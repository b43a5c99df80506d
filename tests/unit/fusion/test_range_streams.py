"""Direct range fusion: RangeStream in the core, the Range sensor's configuration, replay."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from vind.apps.replay import replay
from vind.config import load_config_text
from vind.errors import ConfigError, InteropError
from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter
from vind.fusion import FusionCore, MeasurementStream, Outcome, RangeStream
from vind.fusion.plan import build_fusion
from vind.interop import RangeBatch, Recording
from vind.models import Cv2D, RangeMeasurement, Twist2DMeasurement, Unicycle2D
from vind.msg import MessageBatch, MessageKind, SensorMessage, sensor_message

MS = 1_000_000
BEACONS = {1: (0.0, 0.0), 2: (10.0, 0.0), 3: (0.0, 10.0)}
ROBOT = np.array([3.0, 4.0])


def _range_batch(t: np.ndarray, r: np.ndarray, var: np.ndarray, beacon: np.ndarray) -> MessageBatch:
    """Ranges as a batch of ``Range`` messages (values: range, beacon id, no beacon position)."""
    n = len(t)
    values = np.full((n, 5), np.nan)
    values[:, 0] = r
    values[:, 1] = beacon
    return MessageBatch.build(
        MessageKind.RANGE, np.asarray(t, np.int64), values, np.asarray(var).reshape(n, 1, 1)
    )


def _range(t: int, r: float, var: float, beacon: int, seq: int = 0) -> SensorMessage:
    """One ``Range`` message."""
    return sensor_message(
        MessageKind.RANGE, t, [r, beacon, math.nan, math.nan, math.nan], [[var]], seq=seq
    )


def _core(
    *,
    scale: float = 1.0,
    bias_m: float = 0.0,
    gate: float | None = None,
    variance: float | None = 0.01,
    offset_ns: int = 0,
    flt: object | None = None,
) -> FusionCore:
    mm = Cv2D(Qc=np.full(6, 1e-4))
    models = {b: RangeMeasurement(mm, [*p, 0.0]) for b, p in BEACONS.items()}
    radio = RangeStream(
        "radio", "radio", models, variance, scale, bias_m, gate, offset_ns, timeout_s=5.0
    )
    return FusionCore(
        flt or ExtendedKalmanFilter(),  # type: ignore[arg-type]
        mm,
        [2.0, 2.0, 0.0, 0.0, 0.0, 0.0],
        [4.0, 4.0, 0.1, 0.01, 0.01, 0.01],
        ranges=[radio],
    )


def _readings(
    n: int, seed: int, scale: float = 1.0, bias_m: float = 0.0, sigma: float = 0.1
) -> list[SensorMessage]:
    """Ranges from a robot standing at ROBOT, to the beacons in turn, at 10 Hz."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        b = 1 + i % 3
        d = float(np.hypot(*(ROBOT - BEACONS[b])))
        r = scale * d + bias_m + float(rng.normal(0.0, sigma))
        out.append(_range(i * 100 * MS, r, sigma**2, b, i))
    return out


def _position(core: FusionCore) -> np.ndarray:
    return np.asarray(core.belief.x[:2])


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter()])
def test_three_beacons_locate_a_standing_robot(flt: object) -> None:
    core = _core(flt=flt)
    outcomes = [core.push("radio", r) for r in _readings(90, seed=1)]
    assert all(o is Outcome.APPLIED for o in outcomes)
    assert np.linalg.norm(_position(core) - ROBOT) < 0.05
    assert np.all(np.diag(core.belief.P)[:2] < 0.01)
    assert core.fused == 90 and core.stats["radio"].applied == 90


def test_scale_and_bias_are_corrected() -> None:
    readings = _readings(90, seed=2, scale=1.07, bias_m=0.8)
    corrected, raw = _core(scale=1.07, bias_m=0.8), _core()
    for r in readings:
        corrected.push("radio", r)
        raw.push("radio", r)
    assert np.linalg.norm(_position(corrected) - ROBOT) < 0.05
    assert np.linalg.norm(_position(raw) - ROBOT) > 0.2
    # the variance is the reading's over scale²: the corrected belief is tighter than σ² / 3
    assert corrected.belief.P[0, 0] < 0.01


def test_outlier_is_gated_and_changes_nothing() -> None:
    gated, open_ = _core(gate=9.0), _core()
    for r in _readings(90, seed=3):
        gated.push("radio", r)
        open_.push("radio", r)
    d = float(np.hypot(*(ROBOT - BEACONS[2])))
    outlier = _range(9_000 * MS, d + 5.0, 0.01, 2, 90)
    predicted = gated.belief_at(outlier.stamp_ns)
    assert gated.push("radio", outlier) is Outcome.GATED
    np.testing.assert_array_equal(gated.belief.x, predicted.x)  # the prediction, not updated
    np.testing.assert_array_equal(gated.belief.P, predicted.P)
    assert gated.rejected == 1 and gated.stats["radio"].gated == 1
    assert gated.stats["radio"].last_nis > 9.0
    assert open_.push("radio", outlier) is Outcome.APPLIED
    assert np.linalg.norm(_position(open_) - ROBOT) > 0.1


def test_unknown_beacon_and_missing_variance_are_unusable() -> None:
    core = _core(variance=None)  # each reading's own variance
    assert core.push("radio", _range(0, 5.0, 0.01, 99, 0)) is Outcome.UNUSABLE
    assert core.push("radio", _range(MS, 5.0, math.nan, 1, 1)) is Outcome.UNUSABLE
    assert core.stats["radio"].unusable == 2
    own, configured = _core(variance=None), _core(variance=0.1**2)
    for r in _readings(12, seed=4):  # σ² = 0.1² in every reading
        own.push("radio", r)
        configured.push("radio", r)
    np.testing.assert_array_equal(own.belief.x, configured.belief.x)
    np.testing.assert_array_equal(own.belief.P, configured.belief.P)


def test_out_of_order_ranges_equal_in_order_bit_for_bit() -> None:
    def core() -> FusionCore:
        mm = Unicycle2D()
        models = {b: RangeMeasurement(mm, [*p, 0.0]) for b, p in BEACONS.items()}
        odom = MeasurementStream(
            "odom", "odom", Twist2DMeasurement(mm), noise=np.diag([0.01, 0.01, 0.001])
        )
        radio = RangeStream("radio", "radio", models, 0.04)
        return FusionCore(
            ExtendedKalmanFilter(), mm, [3.0, 4.0, 0.0, 0.0, 0.0], np.full(5, 0.1),
            measurements=[odom], ranges=[radio], lag_window_s=2.0,
        )  # fmt: skip

    events: list[tuple[str, object]] = []
    for i in range(40):
        t = i * 50 * MS
        twist = sensor_message(MessageKind.TWIST2D, t, [0.5, 0.0, 0.1], np.eye(3))
        events.append(("odom", twist))
        if i % 2:
            events.append(("radio", _range(t + 7 * MS, 5.0 + 0.01 * i, 0.04, 1 + i % 3, i)))
    in_order, shuffled = core(), core()
    for name, m in events:
        in_order.push(name, m)  # type: ignore[arg-type]
    middle = events[10:30]  # less than the lag window apart
    random.Random(5).shuffle(middle)
    late = events[:10] + middle + events[30:]
    assert late != events
    for name, m in late:
        shuffled.push(name, m)  # type: ignore[arg-type]
    np.testing.assert_array_equal(in_order.belief.x, shuffled.belief.x)
    np.testing.assert_array_equal(in_order.belief.P, shuffled.belief.P)


def test_time_offset_shifts_range_stamps() -> None:
    core = _core(offset_ns=50 * MS)
    core.push("radio", _range(100 * MS, 5.0, 0.01, 1, 0))
    assert core.stamp_ns == 150 * MS
    assert core.missing_sensors(150 * MS) == []
    assert core.missing_sensors(150 * MS + 6_000 * MS) == ["radio"]


def test_observability_and_misuse() -> None:
    core = _core()
    assert core.unobservable([]) == ["heading"]  # ranges give the position only
    assert core.unobservable(["radio"]) == ["heading", "position"]
    twist = sensor_message(MessageKind.TWIST2D, 0, [0.0, 0.0, 0.0], np.eye(3))
    with pytest.raises(TypeError, match="takes Range messages, got a Twist2D"):
        core.push("radio", twist)
    mm, other = Cv2D(), Cv2D()
    with pytest.raises(ValueError, match="has no beacons"):
        RangeStream("r", "r", {})
    with pytest.raises(ValueError, match="expected a scale > 0"):
        RangeStream("r", "r", {1: RangeMeasurement(mm, [0, 0, 0])}, scale=0.0)
    with pytest.raises(ValueError, match="bound to another motion model"):
        FusionCore(
            ExtendedKalmanFilter(), mm, np.zeros(6), np.ones(6),
            ranges=[RangeStream("r", "r", {1: RangeMeasurement(other, [0, 0, 0])})],
        )  # fmt: skip


# --- configuration ------------------------------------------------------------------------------

_CONFIG = """\
topology:
  sensors:
    odom: {message: Twist2D, consumers: {ekf: measurement}}
    radio: {message: Range, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    odom:
      rate_hz: 10
      driver: {kind: replay, options: {topic: sim, part: twist}}
      noise: {std: [0.05, 0.05, 0.02]}
    radio:
      rate_hz: 10
      driver: {kind: replay, options: {topic: sim}}
RADIO
  filters:
    ekf:
      type: ekf
      motion_model: unicycle2d
      process_noise: {diagonal: [0.001, 0.001, 0.001, 0.1, 0.05]}
      initial_state: {x: 3.0, y: 4.0}
      initial_covariance: {diagonal: [0.01, 0.01, 0.01, 0.01, 0.01]}
      output_rate_hz: 10
"""
_RADIO = """\
      noise: {diagonal: [0.04]}
      mahalanobis_threshold: 9.0
      range_model: {scale: 1.07, bias_m: 0.3, height_difference_m: 1.5}
      extrinsic: {translation: [0.1, 0.0, 0.25]}
      producer_options:
        beacons: {1: [0.0, 0.0], 2: [10.0, 0.0], 3: [0.0, 10.0, 2.0]}
"""


def _config(radio: str = _RADIO, extra: str = "") -> str:
    return _CONFIG.replace("RADIO\n", radio) + extra


def test_range_sensor_builds_one_range_stream() -> None:
    plan = build_fusion(load_config_text(_config()), "ekf")
    odom, binding = plan.bindings  # the Range stream last, as the core orders its streams
    assert odom.stream == "odom"
    assert (binding.stream, binding.sensor, binding.kind, binding.topic) == (
        "radio",
        "radio",
        MessageKind.RANGE,
        "radio",
    )
    assert (binding.recording_topic, binding.recording_part) == ("sim", "range")
    (radio,) = plan.core.ranges
    assert sorted(radio.models) == [1, 2, 3]
    assert (radio.variance_m2, radio.scale, radio.bias_m, radio.nis_gate) == (0.04, 1.07, 0.3, 9.0)
    planar = radio.models[2]
    assert isinstance(planar, RangeMeasurement)
    # a planar beacon sits height_difference_m above the antenna (at the lever arm's z)
    np.testing.assert_allclose(planar.beacon_world, [10.0, 0.0, 1.5 + 0.25])
    np.testing.assert_allclose(planar.t_body_sensor, [0.1, 0.0, 0.25])
    spatial = radio.models[3]
    assert isinstance(spatial, RangeMeasurement)
    np.testing.assert_allclose(spatial.beacon_world, [0.0, 10.0, 2.0])


def test_beacons_default_to_the_recordings() -> None:
    radio = "      use_message_covariance: true\n"
    config = load_config_text(_config(radio))
    with pytest.raises(ConfigError, match=r"sensors.radio.producer_options.beacons: no beacon"):
        build_fusion(config, "ekf")
    plan = build_fusion(config, "ekf", beacons={"radio": {7: (1.0, 2.0)}})
    (stream,) = plan.core.ranges
    assert stream.variance_m2 is None and stream.scale == 1.0
    model = stream.models[7]
    assert isinstance(model, RangeMeasurement)
    np.testing.assert_allclose(model.beacon_world, [1.0, 2.0, 0.0])


@pytest.mark.parametrize(
    ("radio", "extra", "problem"),
    [
        (
            "      noise: {std: [0.1]}\n      producer_options: {beacons: {b1: [0, 0]}}\n",
            "",
            r"beacons.b1: expected a beacon id \(a non-negative integer",
        ),
        (
            "      noise: {std: [0.1]}\n      producer_options: {beacons: {1: [0]}}\n",
            "",
            r"beacons.1: expected a position \[x, y\] or \[x, y, z\], got \[0.0\]",
        ),
        (
            "      noise: {std: [0.1]}\n      producer_options: {datum: [1, 2, 3]}\n",
            "",
            r"producer_options.datum: expected no datum",
        ),
        ("      mask: [range]\n", "", r"radio.noise: missing required option"),
        (
            "      noise: {std: [0.1]}\n",
            "",
            None,
        ),
    ],
)
def test_range_sensor_parameter_checks(radio: str, extra: str, problem: str | None) -> None:
    text = _config(radio, extra)
    if problem is None:
        load_config_text(text)
        return
    with pytest.raises(ConfigError, match=problem):
        load_config_text(text)


def test_range_sensor_topology_checks() -> None:
    radio = "      noise: {std: [0.1]}\n"
    base = _config(radio)
    with pytest.raises(ConfigError, match=r"expected 'Range' \(ranges to beacons\), got 'range'"):
        load_config_text(base.replace("message: Range", "message: range"))
    with pytest.raises(ConfigError, match=r"expected role measurement for a Range sensor"):
        load_config_text(base.replace("{ekf: measurement}}\n  filters", "{ekf: input}}\n  filters"))
    with pytest.raises(ConfigError, match=r"a Range sensor's measurement is nonlinear"):
        load_config_text(
            base.replace("type: ekf", "type: kf")
            .replace("unicycle2d", "point_cv2d")
            .replace("[0.001, 0.001, 0.001, 0.1, 0.05]", "[0.001, 0.001, 0.1, 0.1]")
            .replace("[0.01, 0.01, 0.01, 0.01, 0.01]", "[0.01, 0.01, 0.01, 0.01]")
        )
    with pytest.raises(ConfigError, match=r"expected a Pose2D or Pose3D message for producer"):
        load_config_text(base.replace("message: Range,", "message: Range, producer: gnss,"))
    with pytest.raises(ConfigError, match=r"odom.range_model: expected no range_model"):
        load_config_text(
            base.replace(
                "      noise: {std: [0.05, 0.05, 0.02]}\n",
                "      noise: {std: [0.05, 0.05, 0.02]}\n      range_model: {scale: 1.1}\n",
            )
        )
    with pytest.raises(ConfigError, match=r"range_model.scale: expected a positive number"):
        load_config_text(base.replace(radio, radio + "      range_model: {scale: 0}\n"))
    # a 3D motion model takes ranges too
    load_config_text(
        base.replace("unicycle2d", "omni3d")
        .replace("message: Twist2D", "message: Twist3D")
        .replace("[0.05, 0.05, 0.02]", "[0.05, 0.05, 0.05, 0.02, 0.02, 0.02]")
        .replace("{diagonal: [0.001, 0.001, 0.001, 0.1, 0.05]}", "{scalar_identity: 0.01}")
        .replace("{diagonal: [0.01, 0.01, 0.01, 0.01, 0.01]}", "{scalar_identity: 0.01}")
    )


# --- replay -------------------------------------------------------------------------------------


def _recording(with_ranges: bool = True) -> tuple[Recording, np.ndarray]:
    """A robot driving a circle (radius 2 m about (5, 5), 0.5 m/s) for 20 s; odometry at
    10 Hz, biased ranges (r = 1.07 d + 0.3 + noise) to three beacons in turn at 10 Hz."""
    rng = np.random.default_rng(7)
    t = np.arange(200) * 0.1
    w = 0.25
    pos = np.column_stack([5.0 + 2.0 * np.sin(w * t), 5.0 - 2.0 * np.cos(w * t)])
    stamps = np.round(t * 1e9).astype(np.int64)
    rec = Recording("synthetic")
    odom = np.column_stack(
        [0.5 + rng.normal(0, 0.02, len(t)), np.zeros(len(t)), np.full(len(t), w)]
    )
    rec.streams["sim#twist"] = MessageBatch.build(
        MessageKind.TWIST2D, stamps, odom, np.zeros((3, 3))
    )
    if with_ranges:
        ids = 1 + np.arange(len(t)) % 3
        b = np.array([BEACONS[int(i)] for i in ids])
        d = np.hypot(pos[:, 0] - b[:, 0], pos[:, 1] - b[:, 1])
        r = 1.07 * d + 0.3 + rng.normal(0, 0.1, len(t))
        rec.ranges["sim"] = RangeBatch.build(stamps + 5 * MS, r, 0.01, ids, BEACONS)
    return rec, pos


def test_replay_fuses_a_recordings_ranges() -> None:
    radio = (
        "      noise: {std: [0.1]}\n      mahalanobis_threshold: 9.0\n"
        "      range_model: {scale: 1.07, bias_m: 0.3}\n"
    )
    text = _config(radio).replace(
        "initial_state: {x: 3.0, y: 4.0}", "initial_state: {x: 5.0, y: 3.0}"
    )
    rec, pos = _recording()
    result = replay(load_config_text(text), rec)
    track = result.tracks["ekf"]
    assert track.stats["radio"]["received"] == 200
    assert track.stats["radio"]["applied"] >= 195
    truth_x = np.interp(track.stamps_ns, np.arange(200) * 100 * MS, pos[:, 0])
    truth_y = np.interp(track.stamps_ns, np.arange(200) * 100 * MS, pos[:, 1])
    err = np.hypot(track.position_m[:, 0] - truth_x, track.position_m[:, 1] - truth_y)
    assert float(np.sqrt(np.mean(err**2))) < 0.1


def test_replay_names_missing_ranges() -> None:
    rec, _ = _recording(with_ranges=False)
    config = load_config_text(_config("      noise: {std: [0.1]}\n"))
    with pytest.raises(InteropError, match=r"sensor radio is bound to ranges 'sim'.*ranges: none"):
        replay(config, rec)
