"""FusionCore.run_sequence (the replay's compiled pass) equals pushing the same events one by one,
bit for bit: beliefs on the output grid, the final belief, the counters."""

from __future__ import annotations

import numpy as np
import pytest

from vind import geometry as geo
from vind.filters import ExtendedKalmanFilter, KalmanFilter, UnscentedKalmanFilter
from vind.fusion import (
    FusionCore,
    InputPart,
    InputStream,
    MeasurementStream,
    RangeReading,
    RangeStream,
    SequenceOutput,
)
from vind.interop import RangeBatch
from vind.models import (
    Augmented,
    Cv2D,
    Imu3D,
    LinearMeasurement,
    LinearMotionModel,
    MeasurementModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Pose2DMeasurement,
    Pose3DMeasurement,
    RangeMeasurement,
    Twist2DMeasurement,
    Twist3DMeasurement,
)
from vind.msg import MessageBatch, MessageKind, SensorMessage, sensor_message

MS = 1_000_000
PERIOD_NS = 25 * MS
T0 = 1000 * MS


def _imu_core(flt: object, *, gate: float | None = None, noise: bool = False) -> FusionCore:
    mm = PlanarImu(Qc=np.full(8, 1e-2))
    tilt = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # yawed 90°
    return FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        np.zeros(8),
        np.full(8, 1.0),
        inputs=[
            InputStream("imu#accel", "imu", InputPart.ACCEL, tilt, time_offset_ns=-2 * MS),
            InputStream("imu#gyro", "imu", InputPart.GYRO, tilt, time_offset_ns=-2 * MS),
        ],
        measurements=[
            MeasurementStream(
                "mocap",
                "mocap",
                Pose2DMeasurement(mm),
                noise=np.diag([1e-3, 1e-3, 1e-3]) if noise else None,
                nis_gate=gate,
            ),
            MeasurementStream(
                "hex", "hex", Pose2DMeasurement(mm, mask=[True, True, False]), nis_gate=gate
            ),
        ],
        max_dt_s=0.004,
    )


def _events(seed: int, n: int = 300) -> dict[str, list[SensorMessage]]:
    """A robot accelerating while turning; IMU at 100 Hz, two pose sensors, with the things a
    recording brings: a mocap pose before the first IMU sample (waiting), a NaN accelerometer
    sample (unusable), a duplicate, an outlier (gated when a gate is set), a zero variance
    (floored) and equal stamps across streams."""
    rng = np.random.default_rng(seed)
    out: dict[str, list[SensorMessage]] = {"imu#accel": [], "imu#gyro": [], "mocap": [], "hex": []}
    out["mocap"].append(_pose(T0 - 50 * MS, 0.0, 0.0, 0.0, 1e-3, seq=10_000))
    for i in range(n):
        t = T0 + i * 10 * MS
        ax = float("nan") if i == 40 else 0.2 + rng.normal(0, 0.05)
        out["imu#accel"].append(
            sensor_message(MessageKind.ACCEL3D, t, [ax, 0, 9.81, 0, 0, 0], np.eye(6), seq=i)
        )
        wz = 0.1 + rng.normal(0, 0.01)
        out["imu#gyro"].append(
            sensor_message(MessageKind.TWIST3D, t, [0, 0, 0, 0, 0, wz], np.eye(6), seq=i)
        )
        ts = (t - T0) / 1e9
        if i % 5 == 2:
            var = 0.0 if i == 77 else 1e-3
            y = 5.0 if i == 152 else 0.0  # an outlier
            out["mocap"].append(_pose(t - 2 * MS, 0.1 * ts**2, y, 0.1 * ts, var, seq=i))
        if i % 7 == 3:
            out["hex"].append(_pose(t, 0.1 * ts**2 + rng.normal(0, 0.05), 0.0, 0.0, 1e-2, seq=i))
    out["hex"].append(out["hex"][len(out["hex"]) // 2])  # a duplicate
    return out


def _pose(t: int, x: float, y: float, yaw: float, var: float, seq: int) -> SensorMessage:
    return sensor_message(MessageKind.POSE2D, t, [x, y, yaw], np.diag([var, var, var]), seq=seq)


def _batches(events: dict[str, list[SensorMessage]]) -> list[tuple[str, MessageBatch]]:
    out = []
    for name, unsorted in events.items():
        msgs = sorted(unsorted, key=lambda m: m.stamp_ns)
        batch = MessageBatch.from_messages(msgs)
        seq = np.array([m.seq for m in msgs], dtype=np.uint64)
        out.append((name, MessageBatch(**{**batch.__dict__, "seq": seq})))
    return out


def _push_all(
    core: FusionCore,
    streams: list[tuple[str, MessageBatch | RangeBatch]],
    predict_to_now: bool,
) -> SequenceOutput:
    """The reference: every event pushed in the core's order, sampled as the replay samples."""
    events: list[tuple[tuple[int, int, int], str, SensorMessage | RangeReading]] = []
    for name, b in streams:
        idx = core.stream_index(name)
        for i in range(len(b.stamps_ns)):
            if isinstance(b, MessageBatch):
                msg: SensorMessage | RangeReading = b.message(i)
            else:
                msg = RangeReading(
                    int(b.stamps_ns[i]),
                    float(b.range_m[i]),
                    float(b.variance_m2[i]),
                    int(b.beacon_id[i]),
                    i,
                )
            key = (msg.stamp_ns + core.time_offset_ns(name), idx, msg.seq)
            events.append((key, name, msg))
    events.sort(key=lambda e: e[0])
    out_t: list[int] = []
    out_x: list[np.ndarray] = []
    out_P: list[np.ndarray] = []
    nxt: int | None = None
    for key, name, msg in events:
        if nxt is not None:
            while nxt < key[0]:
                if predict_to_now:
                    belief = core.belief_at(nxt)
                    out_t.append(nxt)
                    out_x.append(belief.x)
                    out_P.append(belief.P)
                elif core.stamp_ns is not None and (not out_t or core.stamp_ns > out_t[-1]):
                    out_t.append(core.stamp_ns)
                    out_x.append(core.belief.x)
                    out_P.append(core.belief.P)
                nxt += PERIOD_NS
        core.push(name, msg)
        if nxt is None and core.stamp_ns is not None:
            nxt = (core.stamp_ns // PERIOD_NS + 1) * PERIOD_NS
    if core.stamp_ns is not None and (not out_t or core.stamp_ns > out_t[-1]):
        out_t.append(core.stamp_ns)
        out_x.append(core.belief.x)
        out_P.append(core.belief.P)
    return SequenceOutput(np.array(out_t), np.array(out_x), np.array(out_P))


def _assert_same(a: FusionCore, b: FusionCore, fa: SequenceOutput, fb: SequenceOutput) -> None:
    assert np.array_equal(fa.stamps_ns, fb.stamps_ns)
    assert np.array_equal(fa.states, fb.states)
    assert np.array_equal(fa.covariances, fb.covariances)
    assert np.array_equal(a.belief.x, b.belief.x)
    assert np.array_equal(a.belief.P, b.belief.P)
    assert a.stamp_ns == b.stamp_ns
    assert (a.fused, a.rejected) == (b.fused, b.rejected)
    for name in a.stats:
        sa, sb = a.stats[name], b.stats[name]
        assert sa.nis_sum == sb.nis_sum and sa.nis_count == sb.nis_count
        assert sa == sb or (np.isnan(sa.last_nis) and np.isnan(sb.last_nis)), name
    assert a.missing_sensors(10**10) == b.missing_sensors(10**10)


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter()])
@pytest.mark.parametrize("predict_to_now", [True, False])
@pytest.mark.parametrize("gate", [None, 9.0])
def test_sequence_equals_pushing_bit_for_bit(
    flt: object, predict_to_now: bool, gate: float | None
) -> None:
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [*_batches(_events(1))]
    fast_core, ref_core = _imu_core(flt, gate=gate), _imu_core(flt, gate=gate)
    fast = fast_core.run_sequence(
        streams, output_period_ns=PERIOD_NS, predict_to_now=predict_to_now
    )
    assert fast is not None
    ref = _push_all(ref_core, streams, predict_to_now)
    _assert_same(fast_core, ref_core, fast, ref)
    st = fast_core.stats
    assert st["mocap"].waiting == 1 and st["imu#accel"].unusable == 1
    assert st["hex"].duplicate == 1
    assert st["mocap"].gated == (1 if gate else 0)
    # the core goes on from where the pass ended
    later = _pose(10**10, 1.0, 0.0, 0.0, 1e-3, seq=99_999)
    assert fast_core.push("mocap", later) is ref_core.push("mocap", later)
    assert np.array_equal(fast_core.belief.x, ref_core.belief.x)


def test_configured_noise_is_used() -> None:
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [*_batches(_events(2))]
    fast_core = _imu_core(ExtendedKalmanFilter(), noise=True)
    ref_core = _imu_core(ExtendedKalmanFilter(), noise=True)
    fast = fast_core.run_sequence(streams, output_period_ns=PERIOD_NS, predict_to_now=True)
    assert fast is not None
    _assert_same(fast_core, ref_core, fast, _push_all(ref_core, streams, True))


def _range_core(flt: object, mode: str = "fixed") -> FusionCore:
    """Odometry and ranges; ``mode``: fixed scale/bias correction, scale and bias ``estimated``
    as states, or estimated with Huber down-weighting (``huber``)."""
    base = Cv2D(Qc=np.full(6, 1e-3))
    beacons = {1: (0.0, 0.0), 2: (10.0, 0.0), 3: (0.0, 10.0)}
    x0 = [2.0, 2.0, 0.0, 0.0, 0.0, 0.0]
    P0 = [4.0, 4.0, 0.1, 0.01, 0.01, 0.01]
    if mode == "fixed":
        mm: Cv2D | Augmented = base
        models = {b: RangeMeasurement(mm, [*p, 0.0]) for b, p in beacons.items()}
        stream = RangeStream("radio", "radio", models, None, 1.05, 0.3, 16.0, 3 * MS)
    else:
        names = ("radio.range_scale", "radio.range_bias_m")
        mm = Augmented(base, names, [1e-4, 1e-3], [1.0, 0.0])
        models = {
            b: RangeMeasurement(mm, [*p, 0.0], scale_state=names[0], bias_state=names[1])
            for b, p in beacons.items()
        }
        stream = RangeStream(
            "radio", "radio", models, None, nis_gate=16.0, time_offset_ns=3 * MS,
            huber=mode == "huber",
        )  # fmt: skip
        x0 += [1.0, 0.0]
        P0 += [0.01, 0.25]
    return FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        x0,
        P0,
        measurements=[MeasurementStream("odom", "odom", Twist2DMeasurement(mm))],
        ranges=[stream],
    )


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter()])
@pytest.mark.parametrize("mode", ["fixed", "estimated", "huber"])
def test_ranges_and_twists_equal_pushing(flt: object, mode: str) -> None:
    rng = np.random.default_rng(3)
    n = 200
    t = np.arange(n, dtype=np.int64) * 50 * MS
    beacon = 1 + np.arange(n) % 4  # beacon 4 is unknown: unusable
    robot = np.column_stack([3.0 + 0.1 * t / 1e9, np.full(n, 4.0)])
    pos = {1: (0.0, 0.0), 2: (10.0, 0.0), 3: (0.0, 10.0), 4: (5.0, 5.0)}
    d = np.array([np.hypot(*(robot[i] - pos[int(b)])) for i, b in enumerate(beacon)])
    r = 1.05 * d + 0.3 + rng.normal(0, 0.05, n)
    r[17] = 40.0  # an outlier: gated (down-weighted with Huber)
    var = np.full(n, 0.05**2)
    var[22] = np.nan  # no variance and none configured: unusable
    ranges = RangeBatch.build(t, r, var, beacon, pos)
    odom = MessageBatch.build(
        MessageKind.TWIST2D,
        t[::2] + 7 * MS,
        np.column_stack([np.full(n // 2, 0.1), np.zeros(n // 2), np.zeros(n // 2)]),
        np.diag([1e-3, 1e-3, 1e-3]),
    )
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [("odom", odom), ("radio", ranges)]
    fast_core, ref_core = _range_core(flt, mode), _range_core(flt, mode)
    fast = fast_core.run_sequence(streams, output_period_ns=PERIOD_NS, predict_to_now=True)
    assert fast is not None
    _assert_same(fast_core, ref_core, fast, _push_all(ref_core, streams, True))
    st = fast_core.stats["radio"]
    assert st.unusable == n // 4 + 1
    if mode == "huber":
        assert st.gated == 0 and st.downweighted >= 1
        assert st.applied == st.received - st.unusable
    else:
        assert st.gated >= 1 and st.downweighted == 0
    if mode != "fixed":  # the calibration states were updated
        assert fast_core.belief.x[6] != 1.0 and fast_core.belief.x[7] != 0.0


def test_a_fed_core_is_refused_and_left_untouched() -> None:
    batches = _batches(_events(4, n=50))
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [*batches]
    core = _imu_core(ExtendedKalmanFilter())
    core.push(batches[0][0], batches[0][1].message(0))
    before = core.belief
    with pytest.raises(ValueError, match="not been fed"):
        core.run_sequence(streams, output_period_ns=PERIOD_NS, predict_to_now=True)
    assert np.array_equal(core.belief.x, before.x) and core.stats["imu#accel"].received == 1


def _kf_core() -> FusionCore:
    F = np.eye(3)
    F[0, 2] = 0.01
    lin = LinearMotionModel(F, np.eye(3) * 1e-3)
    return FusionCore(
        KalmanFilter(),
        lin,
        np.zeros(3),
        np.ones(3),
        measurements=[
            MeasurementStream("p", "p", LinearMeasurement(lin, np.eye(3))),
            MeasurementStream("q", "q", LinearMeasurement(lin, np.eye(3)), nis_gate=9.0),
        ],
        max_dt_s=0.05,
    )


@pytest.mark.parametrize("predict_to_now", [True, False])
def test_linear_kf_equals_pushing(predict_to_now: bool) -> None:
    rng = np.random.default_rng(8)
    events: dict[str, list[SensorMessage]] = {"p": [], "q": []}
    for i in range(120):
        t = T0 + i * 20 * MS
        events["p" if i % 3 else "q"].append(
            _pose(t, 0.01 * i + rng.normal(0, 0.01), 0.5, float(rng.normal(0, 0.1)), 1e-3, seq=i)
        )
    events["q"][10] = _pose(events["q"][10].stamp_ns, 40.0, 0.5, 0.0, 1e-3, seq=10_000)  # gated
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [*_batches(events)]
    fast_core, slow_core = _kf_core(), _kf_core()
    fast = fast_core.run_sequence(
        streams, output_period_ns=PERIOD_NS, predict_to_now=predict_to_now
    )
    _assert_same(fast_core, slow_core, fast, _push_all(slow_core, streams, predict_to_now))
    assert fast_core.stats["q"].gated >= 1 and fast_core.fused + fast_core.rejected == 120


def test_wrong_streams_are_errors() -> None:
    core = _imu_core(ExtendedKalmanFilter())
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [*_batches(_events(5, n=20))]
    with pytest.raises(KeyError, match="unknown stream 'lidar'"):
        core.run_sequence(
            [("lidar", streams[0][1])], output_period_ns=PERIOD_NS, predict_to_now=True
        )
    with pytest.raises(ValueError, match="output period"):
        core.run_sequence(streams, output_period_ns=0, predict_to_now=True)
    with pytest.raises(ValueError, match="given twice"):
        core.run_sequence([*streams, streams[0]], output_period_ns=PERIOD_NS, predict_to_now=True)
    by_name = dict(streams)
    with pytest.raises(TypeError, match="takes 3 values"):
        core.run_sequence(
            [("mocap", by_name["imu#accel"])], output_period_ns=PERIOD_NS, predict_to_now=True
        )
    with pytest.raises(TypeError, match="Accel3D or Twist3D"):
        core.run_sequence(
            [("imu#accel", by_name["mocap"])], output_period_ns=PERIOD_NS, predict_to_now=True
        )


def _imu3d_core(flt: object) -> FusionCore:
    mm = Imu3D()
    x0 = mm.initial_state()
    return FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        x0,
        np.full(15, 0.1),
        inputs=[
            InputStream("imu#accel", "imu", InputPart.ACCEL),
            InputStream("imu#gyro", "imu", InputPart.GYRO),
        ],
        measurements=[
            MeasurementStream(
                "mocap",
                "mocap",
                Pose3DMeasurement(mm, t_body_sensor=[0.05, -0.02, 0.1]),
            )
        ],
    )


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(alpha=0.5)])
def test_quaternion_model_with_the_error_state_reset_equals_pushing(flt: object) -> None:
    """imu3d: the manifold boxplus and the covariance reset after each pose update."""
    rng = np.random.default_rng(9)
    n = 200
    t = T0 + np.arange(n, dtype=np.int64) * 5 * MS
    accel = np.column_stack([rng.normal(0, 0.2, (n, 2)), 9.81 + rng.normal(0, 0.2, n)])
    gyro = rng.normal(0, 0.3, (n, 3))
    eye6 = np.eye(6) * 1e-3
    a = MessageBatch.build(MessageKind.ACCEL3D, t, np.column_stack([accel, np.zeros((n, 3))]), eye6)
    w = MessageBatch.build(MessageKind.TWIST3D, t, np.column_stack([np.zeros((n, 3)), gyro]), eye6)
    k = n // 10
    angles = rng.normal(0, 0.1, (k, 3))
    q = np.array([geo.quat_from_rotvec(v) for v in angles])
    poses = MessageBatch.build(
        MessageKind.POSE3D,
        t[::10] + 2 * MS,
        np.column_stack([rng.normal(0, 0.05, (k, 3)), q]),
        np.diag([1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3]),
    )
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [
        ("imu#accel", a),
        ("imu#gyro", w),
        ("mocap", poses),
    ]
    fast_core, ref_core = _imu3d_core(flt), _imu3d_core(flt)
    fast = fast_core.run_sequence(streams, output_period_ns=PERIOD_NS, predict_to_now=True)
    assert fast is not None
    _assert_same(fast_core, ref_core, fast, _push_all(ref_core, streams, True))
    assert fast_core.stats["mocap"].applied == k


def _pose_core(flt: object, *, three_d: bool, imu: bool) -> FusionCore:
    """Differential and relative pose streams (one with a time offset) beside a plain one."""
    mm: MotionModel
    diff: MeasurementModel
    pose: MeasurementModel
    if three_d:
        mm = Omni3D(Qc=np.full(15, 0.01))
        diff, pose = Twist3DMeasurement(mm), Pose3DMeasurement(mm)
    elif imu:  # planar_imu has no yaw-rate state: the differences' linear part only
        mm = PlanarImu(Qc=np.full(8, 1e-2))
        diff, pose = Twist2DMeasurement(mm, mask=[True, True, False]), Pose2DMeasurement(mm)
    else:
        mm = Cv2D(Qc=np.full(6, 1e-2))
        diff, pose = Twist2DMeasurement(mm), Pose2DMeasurement(mm)
    inputs = []
    if imu:
        inputs = [
            InputStream("imu#accel", "imu", InputPart.ACCEL),
            InputStream("imu#gyro", "imu", InputPart.GYRO),
        ]
    return FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        mm.initial_state(),
        np.full(mm.dim_dx, 0.5),
        inputs=inputs,
        measurements=[
            MeasurementStream("odom", "odom", diff, differential=True, time_offset_ns=3 * MS),
            MeasurementStream("slam", "slam", pose, relative=True),
            MeasurementStream("wheels", "wheels", diff, differential=True, relative=True),
            MeasurementStream("gps", "gps", pose),
        ],
        max_dt_s=0.02,
    )


def _pose_batch(kind: MessageKind, t: np.ndarray, rng: np.random.Generator) -> MessageBatch:
    k = t.size
    xy = np.cumsum(rng.normal(0.05, 0.01, (k, 2)), axis=0)
    yaw = np.cumsum(rng.normal(0.01, 0.005, k))
    if kind is MessageKind.POSE2D:
        return MessageBatch.build(kind, t, np.column_stack([xy, yaw]), np.diag([1e-3] * 3))
    q = np.array([geo.quat_from_rotvec([0.0, 0.0, float(a)]) for a in yaw])
    values = np.column_stack([xy, np.zeros(k), q])
    return MessageBatch.build(kind, t, values, np.diag([1e-3, 1e-3, 1e-2, 1e-2, 1e-2, 1e-3]))


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(alpha=0.5)])
@pytest.mark.parametrize(("three_d", "imu"), [(False, True), (False, False), (True, False)])
def test_differential_and_relative_poses_equal_pushing(
    flt: object, three_d: bool, imu: bool
) -> None:
    rng = np.random.default_rng(4)
    kind = MessageKind.POSE3D if three_d else MessageKind.POSE2D
    t = T0 + np.arange(60, dtype=np.int64) * 20 * MS
    odom_t = t.copy()
    odom_t[30] = odom_t[29]  # two poses at one stamp: the second is unusable (dt = 0)
    streams: list[tuple[str, MessageBatch | RangeBatch]] = [
        ("odom", _pose_batch(kind, odom_t - 3 * MS, rng)),
        ("slam", _pose_batch(kind, t + 5 * MS, rng)),
        ("wheels", _pose_batch(kind, t + 11 * MS, rng)),
        ("gps", _pose_batch(kind, t[::5] + 7 * MS, rng)),
    ]
    if imu:
        ti = T0 + 100 * MS + np.arange(80, dtype=np.int64) * 20 * MS  # poses before wait
        a = np.column_stack([rng.normal(0, 0.1, (80, 2)), np.full(80, 9.81), np.zeros((80, 3))])
        w = np.column_stack([np.zeros((80, 5)), rng.normal(0, 0.05, 80)])
        a[0, 0] = np.nan  # the first accelerometer sample is unusable
        streams.append(
            ("imu#accel", MessageBatch.build(MessageKind.ACCEL3D, ti + 60 * MS, a, np.eye(6)))
        )
        streams.append(
            ("imu#gyro", MessageBatch.build(MessageKind.TWIST3D, ti + 50 * MS, w, np.eye(6)))
        )
    fast_core = _pose_core(flt, three_d=three_d, imu=imu)
    ref_core = _pose_core(flt, three_d=three_d, imu=imu)
    fast = fast_core.run_sequence(streams, output_period_ns=PERIOD_NS, predict_to_now=True)
    assert fast is not None
    _assert_same(fast_core, ref_core, fast, _push_all(ref_core, streams, True))
    odom = fast_core.stats["odom"]
    assert odom.unusable == 1 and odom.applied >= 50
    if imu:
        assert fast_core.stats["slam"].waiting > 0
