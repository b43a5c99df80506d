"""The fusion core: ordering, late data, offsets, masks, NaN, dropout, differential/relative."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter
from vind.fusion import FusionCore, InputPart, InputStream, MeasurementStream, Outcome
from vind.models import Cv2D, PlanarImu, Pose2DMeasurement, Twist2DMeasurement
from vind.msg import EstimateFlag, MessageKind, SensorMessage, sensor_message

MS = 1_000_000


def _pose(t_ns: int, x: float, y: float, yaw: float = 0.0, var: float = 1e-2) -> SensorMessage:
    return sensor_message(MessageKind.POSE2D, t_ns, [x, y, yaw], np.diag([var, var, var]))


def _imu_core(flt: object | None = None, lag_s: float = 1.0) -> FusionCore:
    mm = PlanarImu(Qc=np.full(8, 1e-2))
    return FusionCore(
        flt or ExtendedKalmanFilter(),  # type: ignore[arg-type]
        mm,
        np.zeros(8),
        np.full(8, 1.0),
        inputs=[
            InputStream("imu#accel", "imu", InputPart.ACCEL),
            InputStream("imu#gyro", "imu", InputPart.GYRO),
        ],
        measurements=[
            MeasurementStream("mocap", "mocap", Pose2DMeasurement(mm), timeout_s=0.5),
            MeasurementStream(
                "hex", "hex", Pose2DMeasurement(mm, mask=[True, True, False]), timeout_s=0.5
            ),
        ],
        lag_window_s=lag_s,
    )


def _stream(seed: int, n: int = 400) -> list[tuple[str, SensorMessage]]:
    """A robot accelerating along x while turning; IMU at 100 Hz, two pose sensors."""
    rng = np.random.default_rng(seed)
    out: list[tuple[str, SensorMessage]] = []
    for i in range(n):
        t = i * 10 * MS
        out.append(
            (
                "imu#accel",
                sensor_message(
                    MessageKind.ACCEL3D, t, [0.2 + rng.normal(0, 0.05), 0, 9.81, 0, 0, 0], np.eye(6)
                ),
            )
        )
        out.append(
            (
                "imu#gyro",
                sensor_message(
                    MessageKind.TWIST3D, t, [0, 0, 0, 0, 0, 0.1 + rng.normal(0, 0.01)], np.eye(6)
                ),
            )
        )
        ts = t / 1e9
        if i % 5 == 2:
            out.append(("mocap", _pose(t - 4 * MS, 0.1 * ts**2, 0.0, 0.1 * ts, var=1e-3)))
        if i % 7 == 3:
            out.append(("hex", _pose(t - 13 * MS, 0.1 * ts**2 + rng.normal(0, 0.05), 0.0)))
    return out


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter()])
def test_out_of_order_within_window_equals_in_order_bit_for_bit(flt: object) -> None:
    msgs = _stream(1)
    in_order = sorted(msgs, key=lambda sm: sm[1].stamp_ns)
    a = _imu_core(flt)
    for s, m in in_order:
        a.push(s, m)
    shuffled = list(msgs)
    rng = np.random.default_rng(2)
    # delay each message by up to 0.3 s of arrival (well within the 1 s window)
    arrival = [m.stamp_ns + int(rng.uniform(0, 0.3e9)) for _, m in shuffled]
    b = _imu_core(flt)
    for i in np.argsort(arrival, kind="stable"):
        b.push(*shuffled[i])
    assert np.array_equal(a.belief.x, b.belief.x)
    assert np.array_equal(a.belief.P, b.belief.P)
    assert a.stamp_ns == b.stamp_ns


def test_message_older_than_window_is_late_and_dropped() -> None:
    core = _imu_core(lag_s=0.2)
    for s, m in _stream(0, n=100):
        core.push(s, m)
    before = core.belief
    assert core.push("mocap", _pose(100 * MS, 5.0, 5.0)) is Outcome.LATE
    assert core.stats["mocap"].late == 1
    assert np.array_equal(core.belief.x, before.x)


def test_duplicate_is_detected() -> None:
    core = _imu_core()
    msgs = _stream(0, n=20)
    for s, m in msgs:
        core.push(s, m)
    assert core.push(*msgs[-1]) is Outcome.DUPLICATE


def test_measurements_before_first_input_wait() -> None:
    core = _imu_core()
    assert core.push("mocap", _pose(0, 1, 1)) is Outcome.WAITING
    assert core.stats["mocap"].waiting == 1


def _cv_core(**kw: object) -> tuple[FusionCore, Cv2D]:
    mm = Cv2D(Qc=np.full(6, 1e-3))
    stream = MeasurementStream("pose", "pose", Pose2DMeasurement(mm), **kw)  # type: ignore[arg-type]
    return FusionCore(ExtendedKalmanFilter(), mm, np.zeros(6), np.full(6, 10.0), [], [stream]), mm


def test_time_offset_shifts_stamps() -> None:
    core, _ = _cv_core(time_offset_ns=-25 * MS)
    core.push("pose", _pose(1000 * MS, 1, 2))
    assert core.stamp_ns == 975 * MS


def test_nan_component_is_dropped_not_poisoning() -> None:
    core, _ = _cv_core()
    msg = sensor_message(MessageKind.POSE2D, 0, [1.0, math.nan, 0.0], np.diag([1e-4] * 3))
    assert core.push("pose", msg) is Outcome.APPLIED
    x = core.belief.x
    assert abs(x[0] - 1.0) < 1e-3 and abs(x[1]) < 1e-12  # y untouched, x fused
    assert np.all(np.isfinite(core.belief.P))
    all_nan = sensor_message(MessageKind.POSE2D, 10 * MS, [math.nan] * 3, np.eye(3))
    assert core.push("pose", all_nan) is Outcome.UNUSABLE


def test_gate_rejects_outlier() -> None:
    core, _ = _cv_core(nis_gate=11.34)
    for i in range(20):
        core.push("pose", _pose(i * 100 * MS, 0.0, 0.0, var=1e-4))
    assert core.push("pose", _pose(2100 * MS, 50.0, 0.0, var=1e-4)) is Outcome.GATED
    assert core.stats["pose"].gated == 1 and core.rejected == 1
    assert abs(core.belief.x[0]) < 0.1


def test_configured_noise_replaces_message_covariance() -> None:
    core_a, _ = _cv_core(noise=np.diag([1e-6] * 3))
    core_b, _ = _cv_core()
    msg = _pose(0, 1.0, 0.0, var=100.0)
    core_a.push("pose", msg)
    core_b.push("pose", msg)
    assert abs(core_a.belief.x[0] - 1.0) < 1e-5  # trusted
    assert core_b.belief.x[0] < 0.2  # its own large variance: barely moved


def test_zero_message_covariance_is_floored() -> None:
    core, _ = _cv_core()
    msg = sensor_message(MessageKind.POSE2D, 0, [1.0, 2.0, 0.0], np.zeros((3, 3)))
    assert core.push("pose", msg) is Outcome.APPLIED
    assert np.allclose(core.belief.x[:2], [1.0, 2.0], atol=1e-6)


def test_dropout_grows_covariance_flags_and_recovers() -> None:
    core = _imu_core()
    msgs = [sm for sm in _stream(3, n=600) if sm[0] != "hex"]
    # the mocap stops between 2 s and 4 s
    dropped = [sm for sm in msgs if not (sm[0] == "mocap" and 2e9 <= sm[1].stamp_ns < 4e9)]
    sigma: list[float] = []
    for s, m in dropped:
        core.push(s, m)
        if s == "imu#gyro" and m.stamp_ns in (int(1.9e9), int(3.9e9)):
            sigma.append(math.sqrt(core.belief.P[0, 0]))
            est = core.estimate(m.stamp_ns)
            if m.stamp_ns == int(3.9e9):
                assert "mocap" in est.missing_sensors and "hex" in est.missing_sensors
                assert est.status & EstimateFlag.SENSOR_MISSING
                assert est.status & EstimateFlag.UNOBSERVABLE
    assert sigma[1] > 5 * sigma[0]  # honest growth while the only pose sensor is gone
    est = core.estimate()
    assert "mocap" not in est.missing_sensors
    assert math.sqrt(core.belief.P[0, 0]) < sigma[1] / 5  # back after its return
    truth_x = 0.1 * (core.stamp_ns / 1e9) ** 2  # type: ignore[operator]
    assert abs(core.belief.x[0] - truth_x) < 0.05


def test_sensors_fallen_silent_are_missing_at_the_clock_not_at_the_belief() -> None:
    # live, every sensor stops: the belief's stamp stops with them, and only the clock shows
    # how long they have been gone
    core, _ = _cv_core(timeout_s=0.5)
    for i in range(10):
        core.push("pose", _pose(i * 100 * MS, 0.0, 0.0))
    last = 900 * MS
    assert core.estimate().missing_sensors == ()
    assert core.estimate(now_ns=last + 400 * MS).missing_sensors == ()
    est = core.estimate(now_ns=last + 600 * MS)
    assert est.missing_sensors == ("pose",) and est.status & EstimateFlag.SENSOR_MISSING
    assert est.stamp_ns == last  # not predicted: only judged at the clock


def test_differential_pose_becomes_velocity() -> None:
    mm = Cv2D(Qc=np.full(6, 1e-3))
    odom = MeasurementStream(
        "odom", "odom", Twist2DMeasurement(mm), differential=True, noise=np.diag([1e-4] * 3)
    )
    core = FusionCore(ExtendedKalmanFilter(), mm, np.zeros(6), np.full(6, 1.0), [], [odom])
    for i in range(50):  # moving at 0.5 m/s along x, pose reported in an arbitrary origin
        core.push("odom", _pose(i * 100 * MS, 10.0 + 0.05 * i, -3.0, 0.0))
    vx = core.belief.x[mm.index("vx")]
    assert abs(vx - 0.5) < 1e-2
    assert abs(core.belief.x[0]) > 1.0  # position follows from integrated velocity, not 10 m


def test_relative_pose_starts_at_zero() -> None:
    core, _ = _cv_core(relative=True)
    core.push("pose", _pose(0, 10.0, -3.0, 1.0, var=1e-6))
    assert np.allclose(core.belief.x[:3], 0.0, atol=1e-5)
    core.push("pose", _pose(100 * MS, 10.0 + math.cos(1.0), -3.0 + math.sin(1.0), 1.0, var=1e-6))
    assert np.allclose(core.belief.x[:2], [1.0, 0.0], atol=1e-3)  # 1 m ahead in the first frame


def test_configuration_errors() -> None:
    mm = PlanarImu()
    with pytest.raises(ValueError, match="driven by an IMU"):
        FusionCore(ExtendedKalmanFilter(), mm, np.zeros(8), np.ones(8))
    cv = Cv2D()
    with pytest.raises(ValueError, match="takes no input"):
        FusionCore(
            ExtendedKalmanFilter(),
            cv,
            np.zeros(6),
            np.ones(6),
            [InputStream("a", "imu", InputPart.ACCEL)],
        )
    core, _ = _cv_core()
    with pytest.raises(KeyError, match="unknown stream 'nope'"):
        core.push("nope", _pose(0, 0, 0))
    pose3 = sensor_message(MessageKind.POSE3D, 0, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.eye(6))
    with pytest.raises(TypeError, match="takes 3 values and a 3×3 covariance, got a Pose3D"):
        core.push("pose", pose3)
    assert core.stats["pose"].received == 0  # refused before anything is counted


def test_estimate_views() -> None:
    core, mm = _cv_core()
    core.push("pose", _pose(0, 1.0, 2.0, 0.5, var=1e-6))
    est = core.estimate(filter="ekf0", frame_id="map")
    assert est.filter == "ekf0" and est.frame_id == "map"
    assert est.state_names == mm.state_names
    assert est.pose is not None
    assert np.allclose(est.pose.values[:2], [1.0, 2.0], atol=1e-4)
    assert est.status & EstimateFlag.INITIALISED
    later = core.estimate(200 * MS)
    assert later.stamp_ns == 200 * MS and later.status & EstimateFlag.PREDICTED


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(alpha=0.5)])
def test_core_equals_the_filter_bank_called_by_hand(flt: object) -> None:
    """The compiled step against the filters' public predict/update: predicted in equal steps
    of at most max_dt_s, updated with the message covariance (zero variances floored), gated
    updates leaving the prediction — bit for bit."""
    from vind.filters import Belief
    from vind.fusion import MIN_VARIANCE

    mm = Cv2D()
    model = Pose2DMeasurement(mm)
    core = FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        np.zeros(6),
        np.ones(6),
        measurements=[MeasurementStream("pose", "pose", model, nis_gate=16.0)],
        max_dt_s=0.03,
    )
    rng = np.random.default_rng(3)
    belief = Belief(np.zeros(6), np.diag(np.ones(6)))
    last: int | None = None
    for i in range(60):
        t = i * 70 * MS
        var = 0.0 if i == 7 else 1e-2
        x = 50.0 if i == 30 else 0.3 * i * 0.07 + rng.normal(0, 0.05)
        msg = _pose(t, x, 0.1 * rng.normal(), 0.02 * i, var=var)
        outcome = core.push("pose", msg)
        if last is not None and t > last:
            dt = (t - last) * 1e-9
            steps = max(1, math.ceil(dt / 0.03 - 1e-9))
            for _ in range(steps):
                belief = flt.predict(belief, mm, None, dt / steps)  # type: ignore[attr-defined]
        R = np.array(msg.covariance)
        for j in range(3):
            if not R[j, j] > 0:
                R[j, :] = 0.0
                R[:, j] = 0.0
                R[j, j] = MIN_VARIANCE
        res = flt.update(belief, model, msg.values, R, mask=msg.mask, nis_gate=16.0)  # type: ignore[attr-defined]
        assert (outcome is Outcome.GATED) == res.gated
        if not res.gated:
            belief = res.belief
        last = t
        assert np.array_equal(core.belief.x, belief.x), i
        assert np.array_equal(core.belief.P, belief.P), i
    assert core.stats["pose"].gated == 1
