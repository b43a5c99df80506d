"""The one-call step of every filter equals its predict followed by its update, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from vind import geometry as geo
from vind.errors import EstimationError
from vind.filters import (
    BayesFilter,
    ExtendedKalmanFilter,
    KalmanFilter,
    UnscentedKalmanFilter,
    UpdateResult,
    belief_from,
)
from vind.models import (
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
    Unicycle2D,
)

FloatArray = NDArray[np.float64]

R_BS = geo.matrix_from_euler_zyx(0.3, -0.1, 0.2)
T_BS = [0.3, -0.1, 0.2]
MOTIONS: list[MotionModel] = [
    PlanarImu(),
    Imu3D(),
    Omni3D(Qc=np.full(15, 0.01)),
    Omni3D(two_d=True),
    Cv2D(),
    Unicycle2D(),
]


def _measurements(motion: MotionModel) -> list[MeasurementModel]:
    """Position-only poses (the step's lean residual) and the other kinds (the generic one)."""
    out: list[MeasurementModel] = [
        Pose2DMeasurement(motion, mask=[True, True, False]),
        Pose2DMeasurement(motion, mask=[True, True, False], t_body_sensor=T_BS),
        Pose2DMeasurement(motion, R_body_sensor=R_BS, t_body_sensor=T_BS),
        Pose3DMeasurement(motion, mask=0b000111, R_body_sensor=R_BS, t_body_sensor=T_BS),
        Pose3DMeasurement(motion, R_body_sensor=R_BS, t_body_sensor=T_BS),
        RangeMeasurement(motion, [2.0, -1.0, 0.5], t_body_sensor=T_BS),
    ]
    if "angular_velocity" in motion.kinematics:
        out.append(Twist3DMeasurement(motion, R_body_sensor=R_BS, t_body_sensor=T_BS))
    else:
        out.append(Twist2DMeasurement(motion))
    return out


def _z(meas: MeasurementModel, rng: np.random.Generator) -> FloatArray:
    z = rng.normal(scale=0.3, size=meas.value_size)
    if isinstance(meas, Pose3DMeasurement):
        z[3:7] = geo.quat_from_rotvec(rng.normal(scale=0.3, size=3))
    if isinstance(meas, RangeMeasurement):
        z[0] = 2.5
    return z


def _u(motion: MotionModel, rng: np.random.Generator) -> FloatArray | None:
    return None if motion.dim_u == 0 else rng.normal(size=motion.dim_u)


def _assert_same(a: UpdateResult, b: UpdateResult) -> None:
    for x, y in ((a.belief.x, b.belief.x), (a.belief.P, b.belief.P), (a.y, b.y), (a.S, b.S)):
        assert x.shape == y.shape and x.dtype == y.dtype
        assert x.tobytes() == y.tobytes()  # bit for bit (NaN payloads and signed zeros too)
    np.testing.assert_array_equal(a.used, b.used)
    assert a.used.dtype == b.used.dtype
    assert (a.nis == b.nis or (np.isnan(a.nis) and np.isnan(b.nis))) and a.gated == b.gated


def _run(flt: BayesFilter, motion: MotionModel, meas: MeasurementModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(motion.dim_dx, motion.dim_dx))
    b = belief_from(motion, motion.initial_state(), 0.05 * A @ A.T + 0.1 * np.eye(motion.dim_dx))
    for k in range(12):
        u, z = _u(motion, rng), _z(meas, rng)
        R = np.diag(10.0 ** rng.uniform(-3, 0, meas.dim))
        mask = None if k % 3 else int(rng.integers(0, 1 << meas.dim))
        gate = None if k % 4 else 5.0
        if k % 5 == 4:
            z[0] = np.nan  # a non-finite component drops out
        dt = 0.02 + 0.01 * k
        ref = flt.update(
            flt.predict(b, motion, u, dt), meas, z, R, mask=mask, nis_gate=gate
        )  # fmt: skip
        got = flt.step(b, motion, u, dt, meas, z, R, mask=mask, nis_gate=gate)
        _assert_same(got, ref)
        b = got.belief


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: f"{m.name}{m.dim_x}")
@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(alpha=0.5)])
def test_step_equals_predict_then_update(flt: BayesFilter, motion: MotionModel) -> None:
    for i, meas in enumerate(_measurements(motion)):
        _run(flt, motion, meas, seed=i)


def test_step_on_a_linear_model_for_every_filter() -> None:
    motion = LinearMotionModel(
        np.array([[1, 0, 0.1, 0], [0, 1, 0, 0.1], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
        np.diag([1e-4, 1e-4, 1e-2, 1e-2]),
        [[0.005, 0], [0, 0.005], [0.1, 0], [0, 0.1]],
    )
    meas = LinearMeasurement(motion, [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0.5, 0, 0.5, 0]])
    for flt in (KalmanFilter(), ExtendedKalmanFilter(), UnscentedKalmanFilter()):
        _run(flt, motion, meas, seed=7)


def test_step_takes_lists_read_only_message_arrays_and_a_diagonal_R() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, mask=[True, True, False], t_body_sensor=T_BS)
    b = belief_from(motion, np.zeros(8), np.eye(8))
    z = np.array([0.3, -0.2, 0.0])
    z.flags.writeable = False
    R = np.diag([0.1, 0.2, 1.0])
    for flt in (ExtendedKalmanFilter(), UnscentedKalmanFilter()):
        ref = flt.update(flt.predict(b, motion, [0.1, 0.2, 0.3], 0.1), meas, z, R)
        lists = flt.step(b, motion, [0.1, 0.2, 0.3], 0.1, meas, z.tolist(), [0.1, 0.2, 1.0])
        _assert_same(lists, ref)
        _assert_same(flt.step(b, motion, np.array([0.1, 0.2, 0.3]), 0.1, meas, z, R), ref)


def test_step_trims_to_the_components_used() -> None:
    motion = Omni3D()
    meas = Pose3DMeasurement(motion)
    b = belief_from(motion, np.zeros(15), np.eye(15))
    z = np.array([0.1, 0.2, np.nan, 1.0, 0.0, 0.0, 0.0])
    res = ExtendedKalmanFilter().step(b, motion, None, 0.1, meas, z, np.eye(6))
    np.testing.assert_array_equal(res.used, [0, 1, 3, 4, 5])
    assert res.y.shape == (5,) and res.S.shape == (5, 5)
    none = ExtendedKalmanFilter().step(b, motion, None, 0.1, meas, z, np.eye(6), mask=0b000100)
    assert none.used.size == 0 and none.y.shape == (0,) and none.S.shape == (0, 0)
    ref = ExtendedKalmanFilter().predict(b, motion, None, 0.1)
    np.testing.assert_array_equal(none.belief.x, ref.x)
    np.testing.assert_array_equal(none.belief.P, ref.P)


@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(), KalmanFilter()])
def test_step_errors(flt: BayesFilter) -> None:
    F = np.eye(2)
    motion = LinearMotionModel(F, np.eye(2) * 0.01)
    other = LinearMotionModel(F, np.eye(2) * 0.01)
    meas = LinearMeasurement(other, [[1.0, 0.0]])
    b = belief_from(motion, np.zeros(2), np.eye(2))
    with pytest.raises(EstimationError, match="observes 'linear', not the motion model"):
        flt.step(b, motion, None, 0.1, meas, [0.0], [[1.0]])
    meas = LinearMeasurement(motion, [[1.0, 0.0]])
    with pytest.raises(EstimationError, match="expected z with 1 values, got 2"):
        flt.step(b, motion, None, 0.1, meas, [0.0, 1.0], [[1.0]])
    with pytest.raises(EstimationError, match="belief has x"):
        flt.step(belief_from(other, np.zeros(2), np.eye(2))._replace(x=np.zeros(3)), motion,
                 None, 0.1, meas, [0.0], [[1.0]])  # fmt: skip
    with pytest.raises(EstimationError, match="nis_gate: expected a positive threshold"):
        flt.step(b, motion, None, 0.1, meas, [0.0], [[1.0]], nis_gate=0.0)
    with pytest.raises(EstimationError, match="innovation covariance S is not positive definite"):
        flt.step(b, motion, None, 0.1, meas, [0.0], [[-5.0]])


def test_ukf_step_reports_a_failed_predict() -> None:
    motion = Cv2D()
    meas = Pose2DMeasurement(motion)
    b = belief_from(motion, np.zeros(6), np.eye(6))._replace(P=-np.eye(6))
    with pytest.raises(EstimationError, match=r"UnscentedKalmanFilter.step \(predict\): covari"):
        UnscentedKalmanFilter().step(b, motion, None, 0.1, meas, np.zeros(3), np.eye(3))


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: f"{m.name}{m.dim_x}")
def test_lean_ekf_update_equals_the_reference_kernel(motion: MotionModel) -> None:
    """``ExtendedKalmanFilter.update`` runs ``ekf_update_into`` (the lean residual, the in-place
    gain and Joseph update); ``ekf_update`` is the plain reference form: the same bytes."""
    from vind.filters.kernels import ekf_update, ekf_update_into

    rng = np.random.default_rng(11)
    A = rng.normal(size=(motion.dim_dx, motion.dim_dx))
    b = belief_from(motion, motion.initial_state(), 0.05 * A @ A.T + 0.1 * np.eye(motion.dim_dx))
    for meas in _measurements(motion):
        for k in range(8):
            z = _z(meas, rng)
            if k == 5:
                z[0] = np.nan
            R = np.diag(10.0 ** rng.uniform(-3, 0, meas.dim))
            mask = -1 if k % 3 else int(rng.integers(0, 1 << meas.dim))
            gate = np.inf if k % 4 else 5.0
            outs = []
            for kernel in (ekf_update, ekf_update_into):
                d = meas.dim
                out = (
                    np.zeros(motion.dim_x),
                    np.zeros((motion.dim_dx, motion.dim_dx)),
                    np.zeros(d),
                    np.zeros((d, d)),
                    np.zeros(d, dtype=np.int64),
                )
                res = kernel(
                    motion.kernel_id, motion.dim_dx, meas.iparams, meas.fparams, b.x, b.P, z,
                    R, mask, gate, *out,
                )  # fmt: skip
                outs.append((res, out))
            (ra, oa), (rb, ob) = outs
            assert ra[:2] == rb[:2] and ra[3] == rb[3]
            assert ra[2] == rb[2] or (np.isnan(ra[2]) and np.isnan(rb[2]))
            m = ra[1]
            for a, c in zip(oa[:2], ob[:2], strict=True):
                assert a.tobytes() == c.tobytes()
            assert oa[2][:m].tobytes() == ob[2][:m].tobytes()
            assert oa[3][:m, :m].tobytes() == ob[3][:m, :m].tobytes()
            assert oa[4][:m].tobytes() == ob[4][:m].tobytes()


def _run_into(flt: BayesFilter, motion: MotionModel, meas: MeasurementModel, seed: int) -> None:
    """``step_into`` on preallocated buffers gives ``step``'s beliefs and outputs, bit for bit."""
    assert isinstance(flt, ExtendedKalmanFilter | UnscentedKalmanFilter)
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(motion.dim_dx, motion.dim_dx))
    b = belief_from(motion, motion.initial_state(), 0.05 * A @ A.T + 0.1 * np.eye(motion.dim_dx))
    buf = flt.step_buffers(motion, meas, b)
    for k in range(12):
        u, z = _u(motion, rng), _z(meas, rng)
        R = np.diag(10.0 ** rng.uniform(-3, 0, meas.dim))
        mask = None if k % 3 else int(rng.integers(0, 1 << meas.dim))
        gate = None if k % 4 else 5.0
        if k % 5 == 4:
            z[0] = np.nan
        dt = 0.02 + 0.01 * k
        ref = flt.step(b, motion, u, dt, meas, z, R, mask=mask, nis_gate=gate)
        m, nis, gated = flt.step_into(buf, u, dt, z, R, mask=mask, nis_gate=gate)
        got = UpdateResult(buf.belief, buf.y[:m].copy(), buf.S[:m, :m].copy(), nis, gated,
                           buf.used[:m])  # fmt: skip
        _assert_same(got, ref)
        b = ref.belief


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: f"{m.name}{m.dim_x}")
@pytest.mark.parametrize("flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter(alpha=0.5)])
def test_step_into_equals_step(flt: BayesFilter, motion: MotionModel) -> None:
    for i, meas in enumerate(_measurements(motion)):
        _run_into(flt, motion, meas, seed=i)


def test_step_into_on_a_linear_model() -> None:
    motion = LinearMotionModel(
        np.array([[1, 0, 0.1, 0], [0, 1, 0, 0.1], [0, 0, 1, 0], [0, 0, 0, 1.0]]),
        np.diag([1e-4, 1e-4, 1e-2, 1e-2]),
        [[0.005, 0], [0, 0.005], [0.1, 0], [0, 0.1]],
    )
    meas = LinearMeasurement(motion, [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0.5, 0, 0.5, 0]])
    for flt in (ExtendedKalmanFilter(), UnscentedKalmanFilter()):
        _run_into(flt, motion, meas, seed=7)


def test_step_into_takes_lists_and_keeps_its_own_copy_of_the_belief() -> None:
    motion = PlanarImu()
    meas = Pose2DMeasurement(motion, mask=[True, True, False])
    x0, P0 = np.zeros(8), np.eye(8)
    b = belief_from(motion, x0, P0)
    ekf = ExtendedKalmanFilter()
    buf = ekf.step_buffers(motion, meas, b)
    ref = ekf.step(b, motion, [0.1, 0.2, 0.3], 0.1, meas, [0.3, -0.2, 0.0], [0.1, 0.2, 1.0])
    assert ekf.step_into(buf, [0.1, 0.2, 0.3], 0.1, [0.3, -0.2, 0.0], [0.1, 0.2, 1.0])[0] == 2
    assert buf.x.tobytes() == ref.belief.x.tobytes()
    assert buf.P.tobytes() == ref.belief.P.tobytes()
    np.testing.assert_array_equal(b.x, x0)  # the belief passed in is not touched
    np.testing.assert_array_equal(b.P, P0)


def test_step_into_errors() -> None:
    motion = Cv2D()
    meas = Pose2DMeasurement(motion)
    other = Pose2DMeasurement(Cv2D())
    b = belief_from(motion, np.zeros(6), np.eye(6))
    ekf, ukf = ExtendedKalmanFilter(), UnscentedKalmanFilter()
    with pytest.raises(EstimationError, match="step_buffers: the measurement model observes"):
        ekf.step_buffers(motion, other, b)
    with pytest.raises(EstimationError, match="step_buffers: belief has x"):
        ekf.step_buffers(motion, meas, b._replace(x=np.zeros(5)))
    with pytest.raises(EstimationError, match="step_buffers: x and P must be finite"):
        ukf.step_buffers(motion, meas, b._replace(x=np.full(6, np.nan)))
    buf = ekf.step_buffers(motion, meas, b)
    with pytest.raises(EstimationError, match="the buffers were made by another filter"):
        ukf.step_into(buf, None, 0.1, np.zeros(3), np.eye(3))
    with pytest.raises(EstimationError, match="expected z with 3 values, got 2"):
        ekf.step_into(buf, None, 0.1, np.zeros(2), np.eye(3))
    with pytest.raises(EstimationError, match="nis_gate: expected a positive threshold"):
        ekf.step_into(buf, None, 0.1, np.zeros(3), np.eye(3), nis_gate=-1.0)
    with pytest.raises(EstimationError, match="step_into: innovation covariance S is not posit"):
        ekf.step_into(buf, None, 0.1, np.zeros(3), -10.0 * np.eye(3))
    bad = ukf.step_buffers(motion, meas, b)
    bad.P[:] = -np.eye(6)
    with pytest.raises(EstimationError, match=r"step_into \(predict\): covariance P is not pos"):
        ukf.step_into(bad, None, 0.1, np.zeros(3), np.eye(3))
    np.testing.assert_array_equal(bad.P, -np.eye(6))  # a failed predict leaves the belief
