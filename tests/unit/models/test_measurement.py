"""Measurement models: Jacobians against finite differences, masks, extrinsics, NaN, gravity."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from vind import geometry as geo
from vind.errors import EstimationError
from vind.models import (
    Accel2DMeasurement,
    Accel3DMeasurement,
    Augmented,
    Cv2D,
    Imu3D,
    LinearMeasurement,
    MeasurementModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    PointCa2D,
    PointCa3D,
    PointCv2D,
    PointCv3D,
    Pose2DMeasurement,
    Pose3DMeasurement,
    RangeMeasurement,
    Twist2DMeasurement,
    Twist3DMeasurement,
    Unicycle2D,
    mask_bits,
    measurement_model_from_name,
)

FloatArray = NDArray[np.float64]

R_BS = geo.matrix_from_euler_zyx(0.4, -0.3, 0.2)
T_BS = np.array([0.3, -0.2, 0.5])


def _state(model: MotionModel, seed: int) -> FloatArray:
    rng = np.random.default_rng(seed)
    dx = rng.normal(scale=0.4, size=model.dim_dx)
    return model.boxplus(model.initial_state(), dx)


def _z(meas: MeasurementModel, seed: int) -> tuple[FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    z = rng.normal(scale=0.5, size=meas.value_size)
    if isinstance(meas, Pose3DMeasurement):
        z[3:7] = geo.quat_normalize(np.array([1.0, 0.1, -0.2, 0.3]) + 0.1 * rng.normal(size=4))
    return z, np.eye(meas.dim)


def fd_H(meas: MeasurementModel, x: FloatArray, z: FloatArray, R: FloatArray) -> FloatArray:
    """−∂y/∂δx by central differences of y(x ⊞ δx)."""
    mm = meas.motion_model
    n = mm.dim_dx
    m = meas.linearize(x, z, R)[0].size
    H = np.zeros((m, n))
    eps = 1e-6
    for j in range(n):
        e = np.zeros(n)
        e[j] = eps
        yp = meas.linearize(mm.boxplus(x, e), z, R)[0]
        ym = meas.linearize(mm.boxplus(x, -e), z, R)[0]
        H[:, j] = -(yp - ym) / (2 * eps)
    return H


CASES: list[tuple[str, MeasurementModel]] = []
for _mm in (PlanarImu(), Imu3D(), Omni3D(), Cv2D(), Unicycle2D()):
    CASES.append((f"pose3d-{_mm.name}", Pose3DMeasurement(_mm, None, R_BS, T_BS)))
    CASES.append((f"pose2d-{_mm.name}", Pose2DMeasurement(_mm, None, R_BS, T_BS)))
    CASES.append((f"range-{_mm.name}", RangeMeasurement(_mm, [3.0, -1.0, 2.0], T_BS)))
for _mm in (Omni3D(), Cv2D(), Unicycle2D()):
    CASES.append((f"twist3d-{_mm.name}", Twist3DMeasurement(_mm, None, R_BS, T_BS)))
    CASES.append((f"twist2d-{_mm.name}", Twist2DMeasurement(_mm, None, R_BS, T_BS)))
for _mm in (PlanarImu(), Imu3D()):
    CASES.append((f"twist3d-lin-{_mm.name}", Twist3DMeasurement(_mm, 0b111, R_BS)))
CASES.append(("accel3d-sf", Accel3DMeasurement(Omni3D(), 0b111, R_BS, T_BS, gravity_removed=False)))
CASES.append(("accel3d", Accel3DMeasurement(Omni3D(), None, R_BS, T_BS)))
CASES.append(("accel2d", Accel2DMeasurement(Omni3D(), None, R_BS, T_BS, gravity_removed=False)))
# ranges with the scale and bias as states of an augmented model (and the other model kinds on
# an augmented state: zero columns for the calibration states)
_CAL = ("radio.range_scale", "radio.range_bias_m")
for _base in (PlanarImu(), Imu3D(), Omni3D(), Cv2D(), Unicycle2D()):
    _aug = Augmented(_base, _CAL, [1e-3, 1e-2], [1.0, 0.0])
    CASES.append(
        (
            f"range-estimated-{_base.name}",
            RangeMeasurement(_aug, [3.0, -1.0, 2.0], T_BS, scale_state=_CAL[0], bias_state=_CAL[1]),
        )
    )
    CASES.append((f"pose3d-augmented-{_base.name}", Pose3DMeasurement(_aug, None, R_BS, T_BS)))
_AUG = Augmented(Cv2D(), ("b",), [1e-2])
CASES.append(
    ("range-bias-only", RangeMeasurement(_AUG, [3.0, -1.0, 2.0], scale=1.07, bias_state="b"))
)
_AUG_S = Augmented(Omni3D(), ("s",), [1e-2], [1.0])
CASES.append(
    (
        "range-scale-only",
        RangeMeasurement(_AUG_S, [3.0, -1.0, 2.0], T_BS, bias_m=0.2, scale_state="s"),
    )
)
CASES.append(
    ("range-fixed-affine", RangeMeasurement(Cv2D(), [3.0, -1.0, 2.0], scale=1.1, bias_m=-0.4))
)
# the point masses: every rigid-body kind they can take is affine in their state
for _pm in (PointCv2D(), PointCa2D(), PointCv3D(), PointCa3D()):
    CASES.append((f"pose3d-{_pm.name}", Pose3DMeasurement(_pm, None, R_BS, T_BS)))
    CASES.append((f"pose2d-{_pm.name}", Pose2DMeasurement(_pm, None, R_BS, T_BS)))
    CASES.append((f"twist3d-{_pm.name}", Twist3DMeasurement(_pm, None, R_BS)))
CASES.append(("accel3d-point_ca3d", Accel3DMeasurement(PointCa3D(), None, R_BS, T_BS)))
CASES.append(
    ("accel3d-sf-point_ca3d", Accel3DMeasurement(PointCa3D(), None, R_BS, gravity_removed=False))
)
# a pose sensor with its own heading reference: the offset fixed, and estimated as a state
for _base in (Imu3D(), Omni3D(), Cv2D(), PlanarImu()):
    _yaw = Augmented(_base, ("imu.yaw_offset",), [1e-3], [0.7])
    CASES.append(
        (
            f"pose3d-yaw-offset-state-{_base.name}",
            Pose3DMeasurement(_yaw, None, R_BS, T_BS, yaw_offset_state="imu.yaw_offset"),
        )
    )
    CASES.append(
        (
            f"pose2d-yaw-offset-state-{_base.name}",
            Pose2DMeasurement(_yaw, None, R_BS, T_BS, yaw_offset_state="imu.yaw_offset"),
        )
    )
    CASES.append(
        (
            f"pose3d-yaw-offset-fixed-{_base.name}",
            Pose3DMeasurement(_base, None, R_BS, T_BS, yaw_offset_rad=1.9),
        )
    )


@pytest.mark.parametrize(("name", "meas"), CASES, ids=[c[0] for c in CASES])
def test_jacobian_matches_finite_differences(name: str, meas: MeasurementModel) -> None:
    for seed in (1, 2, 3):
        x = _state(meas.motion_model, seed)
        z, R = _z(meas, seed + 10)
        _, H, _, used = meas.linearize(x, z, R)
        assert used.size > 0
        np.testing.assert_allclose(H, fd_H(meas, x, z, R), atol=1e-6, err_msg=name)


def test_pose3d_residual_is_the_sensor_frame_rotation_vector() -> None:
    mm = Imu3D()
    meas = Pose3DMeasurement(mm, None, R_BS, T_BS)
    x = _state(mm, 4)
    q_wb = x[6:10]
    R_wb = geo.matrix_from_quat(q_wb)
    p_s = x[0:3] + R_wb @ T_BS
    R_ws = R_wb @ R_BS
    err = np.array([0.01, -0.02, 0.03])
    q_z = geo.quat_from_matrix(R_ws @ geo.so3_exp(err))
    z = np.concatenate([p_s + np.array([0.1, 0.0, -0.1]), q_z])
    y, _, _, used = meas.linearize(x, z, np.eye(6))
    np.testing.assert_allclose(y, [0.1, 0.0, -0.1, *err], atol=1e-12)
    np.testing.assert_array_equal(used, np.arange(6))


def test_pose2d_yaw_is_wrapped() -> None:
    meas = Pose2DMeasurement(Cv2D())
    x = np.array([0.0, 0.0, 3.1, 0.0, 0.0, 0.0])
    y, _, _, _ = meas.linearize(x, [0.0, 0.0, -3.1], np.eye(3))
    assert y[2] == pytest.approx(2 * np.pi - 6.2)


def test_lever_arm_on_velocity_known_answer() -> None:
    # forward at 1 m/s turning left at 1 rad/s; a sensor 1 m to the left sees zero velocity
    mm = Cv2D()
    x = np.array([0.0, 0.0, 0.3, 1.0, 0.0, 1.0])
    meas = Twist3DMeasurement(mm, t_body_sensor=[0.0, 1.0, 0.0])
    y, _, _, _ = meas.linearize(x, np.zeros(6), np.eye(6))
    np.testing.assert_allclose(y, [0, 0, 0, 0, 0, -1.0], atol=1e-15)  # z − h: h = (0,0,0, 0,0,1)
    # 1 m to the right sees 2 m/s; a sensor yawed by 90° reads it on its −y axis
    meas = Twist3DMeasurement(
        mm,
        R_body_sensor=geo.matrix_from_euler_zyx(np.pi / 2, 0.0, 0.0),
        t_body_sensor=[0.0, -1.0, 0.0],
    )
    y, _, _, _ = meas.linearize(x, np.zeros(6), np.eye(6))
    np.testing.assert_allclose(-y, [0.0, -2.0, 0.0, 0.0, 0.0, 1.0], atol=1e-12)


def test_lever_arm_on_position() -> None:
    mm = Cv2D()
    meas = Pose2DMeasurement(mm, t_body_sensor=[1.0, 0.0, 0.0])
    x = np.array([2.0, 3.0, np.pi / 2, 0.0, 0.0, 0.0])
    y, _, _, _ = meas.linearize(x, [2.0, 4.0, np.pi / 2], np.eye(3))
    np.testing.assert_allclose(y, 0.0, atol=1e-12)


def test_accelerometer_gravity_handling() -> None:
    mm = Omni3D()
    x = np.zeros(15)
    x[3] = 0.3  # rolled
    sf = Accel3DMeasurement(mm, 0b111, gravity_removed=False, gravity_m_s2=9.8)
    y, _, _, _ = sf.linearize(x, np.zeros(6), np.eye(6))
    # at rest an accelerometer reads −R_wbᵀ g_w = R_wbᵀ (0, 0, g)
    np.testing.assert_allclose(
        -y, geo.matrix_from_euler_zyx(0.0, 0.0, 0.3).T @ [0, 0, 9.8], atol=1e-12
    )
    removed = Accel3DMeasurement(mm)
    y, _, _, used = removed.linearize(x, np.zeros(6), np.eye(6))
    np.testing.assert_allclose(y, 0.0)
    np.testing.assert_array_equal(used, [0, 1, 2])


def test_masks_select_components() -> None:
    mm = Omni3D()
    meas = Pose3DMeasurement(mm, mask=[True, True, False, False, False, True])
    x = _state(mm, 5)
    z, R = _z(meas, 6)
    y, H, Ru, used = meas.linearize(x, z, R)
    np.testing.assert_array_equal(used, [0, 1, 5])
    assert y.shape == (3,) and H.shape == (3, 15) and Ru.shape == (3, 3)
    full = Pose3DMeasurement(mm).linearize(x, z, R)
    np.testing.assert_allclose(y, full[0][[0, 1, 5]])
    # the message's mask is combined with the model's
    _, _, _, used = meas.linearize(x, z, R, mask=0b000011)
    np.testing.assert_array_equal(used, [0, 1])
    assert mask_bits([True, False, True], 3) == 0b101
    assert mask_bits(None, 6) == 0b111111


def test_nan_components_are_dropped() -> None:
    mm = Omni3D()
    meas = Twist3DMeasurement(mm)
    x = _state(mm, 7)
    z = np.array([1.0, np.nan, 0.5, np.inf, 0.1, 0.2])
    R = np.eye(6)
    R[4, 4] = np.nan
    y, H, Ru, used = meas.linearize(x, z, R)
    np.testing.assert_array_equal(used, [0, 2, 5])
    full = meas.linearize(x, np.nan_to_num(z), np.eye(6))
    np.testing.assert_allclose(y, full[0][[0, 2, 5]])
    np.testing.assert_allclose(H, full[1][[0, 2, 5]])
    np.testing.assert_allclose(Ru, np.eye(3))
    # a NaN anywhere in the quaternion drops the three orientation components
    pose = Pose3DMeasurement(mm)
    zp = np.array([1.0, 2.0, 3.0, np.nan, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(pose.used_components(zp, np.eye(6)), [0, 1, 2])


def test_linear_measurement() -> None:
    meas = LinearMeasurement(Cv2D(), np.eye(6)[[0, 1]])
    y, H, _, _ = meas.linearize(np.arange(6.0), [1.0, 5.0], np.eye(2))
    np.testing.assert_allclose(y, [1.0, 4.0])
    np.testing.assert_allclose(H, np.eye(6)[[0, 1]])


def test_unavailable_components_are_refused() -> None:
    with pytest.raises(EstimationError, match=r"cannot predict roll_rate, pitch_rate, yaw_rate"):
        Twist3DMeasurement(PlanarImu(), mask=0b111111)
    with pytest.raises(EstimationError, match="cannot predict ax, ay, az"):
        Accel3DMeasurement(Cv2D(), mask=0b111)
    with pytest.raises(EstimationError, match="lever arm t_body_sensor needs the angular velocity"):
        Twist3DMeasurement(PlanarImu(), mask=0b11, t_body_sensor=[1.0, 0.0, 0.0])
    # without an explicit mask the model uses what the motion model can predict
    assert Twist3DMeasurement(PlanarImu()).mask == 0b111
    assert Accel3DMeasurement(Omni3D()).mask == 0b111


def test_bad_arguments() -> None:
    mm = Omni3D()
    with pytest.raises(EstimationError, match="expected a 3x3 rotation matrix"):
        Pose3DMeasurement(mm, R_body_sensor=np.ones((3, 3)))
    with pytest.raises(EstimationError, match="expected z with 7 values, got 6"):
        Pose3DMeasurement(mm).linearize(np.zeros(15), np.zeros(6), np.eye(6))
    with pytest.raises(EstimationError, match=r"expected R of shape \(6, 6\)"):
        Pose3DMeasurement(mm).linearize(np.zeros(15), np.zeros(7), np.eye(3))
    with pytest.raises(EstimationError, match="expected 6 booleans, got 2"):
        Pose3DMeasurement(mm, mask=[True, False])


def test_registry_by_message_name() -> None:
    mm = Omni3D()
    assert isinstance(measurement_model_from_name("vind.v1.Pose3D", mm), Pose3DMeasurement)
    assert isinstance(measurement_model_from_name("twist2d", mm, mask=0b011), Twist2DMeasurement)
    with pytest.raises(EstimationError, match="unknown measurement model 'Imu'"):
        measurement_model_from_name("Imu", mm)


def test_range_scale_and_bias_states() -> None:
    """h = s d + c with s, c read from the state; fixed values reproduce the plain model."""
    aug = Augmented(Cv2D(), _CAL, [0.0, 0.0], [1.0, 0.0])
    est = RangeMeasurement(aug, [3.0, 4.0, 0.0], scale_state=_CAL[0], bias_state=_CAL[1])
    x = np.array([0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 1.05, 0.3])
    y, H, _, _ = est.linearize(x, [5.0], [[0.01]])
    assert y[0] == pytest.approx(5.0 - (1.05 * 5.0 + 0.3))
    assert H[0, 6] == pytest.approx(5.0) and H[0, 7] == 1.0  # ∂h/∂s = d, ∂h/∂c = 1
    np.testing.assert_allclose(H[0, :2], -1.05 * np.array([3.0, 4.0]) / 5.0)
    # fixed scale 1 and bias 0: exactly the plain range model (same bits)
    lever = [0.3, -0.2, 0.0]
    plain = RangeMeasurement(Cv2D(), [3.0, 4.0, 0.0], lever)
    same = RangeMeasurement(aug, [3.0, 4.0, 0.0], lever)
    assert not plain.models_scale_and_bias and not same.models_scale_and_bias
    assert est.models_scale_and_bias
    xb = x[:6]
    yp, Hp, _, _ = plain.linearize(xb, [5.0], [[0.01]])
    ys, Hs, _, _ = same.linearize(np.r_[xb, 1.3, 0.7], [5.0], [[0.01]])
    assert np.array_equal(yp, ys) and np.array_equal(Hp, Hs[:, :6]) and not Hs[:, 6:].any()
    # the fixed affine model: h = 1.1 d − 0.4
    fixed = RangeMeasurement(Cv2D(), [3.0, 4.0, 0.0], scale=1.1, bias_m=-0.4)
    assert fixed.linearize(xb, [5.0], [[0.01]])[0][0] == pytest.approx(5.0 - (5.5 - 0.4))


def test_range_state_errors() -> None:
    aug = Augmented(Cv2D(), _CAL, [0.0, 0.0])
    with pytest.raises(EstimationError, match="no state 'radio.scale'"):
        RangeMeasurement(aug, [0.0, 0.0, 0.0], scale_state="radio.scale")
    with pytest.raises(EstimationError, match="two states"):
        RangeMeasurement(aug, [0.0, 0.0, 0.0], scale_state=_CAL[0], bias_state=_CAL[0])
    with pytest.raises(EstimationError, match="scale: expected a value > 0"):
        RangeMeasurement(aug, [0.0, 0.0, 0.0], scale=0.0)
    with pytest.raises(EstimationError, match="bias_m: expected a finite value"):
        RangeMeasurement(aug, [0.0, 0.0, 0.0], bias_m=float("nan"))


def test_a_heading_offset_turns_the_predicted_orientation_about_the_world_z() -> None:
    mm = Omni3D()
    x = _state(mm, 5)
    plain = Pose3DMeasurement(mm)
    off = 1.9
    turned = Pose3DMeasurement(mm, yaw_offset_rad=off)
    z_plain, R = _z(plain, 3)
    y0 = plain.linearize(x, z_plain, R)[0]
    # the same reading taken against a reference turned by −off: the same residual
    q_turn = geo.quat_from_matrix(
        geo.matrix_from_euler_zyx(-off, 0.0, 0.0) @ geo.matrix_from_quat(z_plain[3:7])
    )
    y1 = turned.linearize(x, np.concatenate([z_plain[:3], q_turn]), R)[0]
    np.testing.assert_allclose(y1, y0, atol=1e-12)
    with pytest.raises(EstimationError, match="has no state 'imu.yaw_offset'"):
        Pose3DMeasurement(mm, yaw_offset_state="imu.yaw_offset")
