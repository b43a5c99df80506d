"""Component and state layouts; masks as bitfields."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vind.config.layouts import (
    IMU_STREAMS,
    MESSAGE_COMPONENTS,
    MESSAGE_DIM,
    MOTION_MODELS,
    components,
    mask_from_names,
    names_from_mask,
    position_components,
    state_layout,
)


def test_component_tables_follow_ros_covariance_order() -> None:
    assert components("Pose2D") == ("x", "y", "yaw")
    assert components("Twist2D") == ("vx", "vy", "yaw_rate")
    assert components("Accel2D") == ("ax", "ay", "yaw_accel")
    assert components("Pose3D") == ("x", "y", "z", "roll", "pitch", "yaw")
    assert components("Twist3D") == ("vx", "vy", "vz", "roll_rate", "pitch_rate", "yaw_rate")
    assert components("Accel3D") == ("ax", "ay", "az", "roll_accel", "pitch_accel", "yaw_accel")
    assert MESSAGE_DIM["Pose2D"] == 2
    assert MESSAGE_DIM["imu"] == 3


def test_imu_is_a_gyro_and_an_accel_stream() -> None:
    gyro, accel = IMU_STREAMS
    assert (gyro.suffix, gyro.message) == ("/gyro", "Twist3D")
    assert (accel.suffix, accel.message) == ("/accel", "Accel3D")
    assert gyro.components + accel.components == components("imu")
    for stream in IMU_STREAMS:
        assert set(stream.components) <= set(components(stream.message))


@pytest.mark.parametrize(
    ("model", "size", "dim", "imu_driven"),
    [
        ("planar_imu", 8, 2, True),
        ("imu3d", 15, 3, True),
        ("omni3d", 15, 3, False),
        ("cv2d", 6, 2, False),
        ("unicycle2d", 5, 2, False),
    ],
)
def test_motion_model_layouts(model: str, size: int, dim: int, imu_driven: bool) -> None:
    layout = state_layout(model)
    assert layout.size == size == len(set(layout.states))
    assert layout.dim == dim
    assert layout.imu_driven is imu_driven
    assert layout.doc


def test_named_states() -> None:
    assert MOTION_MODELS["planar_imu"].states == (
        "x", "y", "vx", "vy", "yaw", "b_accx", "b_accy", "b_r",
    )  # fmt: skip
    assert MOTION_MODELS["unicycle2d"].states == ("x", "y", "yaw", "v", "yaw_rate")
    # cv2d's velocities are in the body frame, so its transition depends on yaw: not linear;
    # the point-mass models are the linear ones (type: kf)
    assert not MOTION_MODELS["cv2d"].linear
    assert all(MOTION_MODELS[m].linear for m in ("point_cv2d", "point_ca2d", "point_cv3d"))
    assert MOTION_MODELS["omni3d"].states[6:9] == ("vx", "vy", "vz")


def test_mask_examples() -> None:
    assert mask_from_names("Pose2D", ["x", "y"]) == 0b011
    assert mask_from_names("Pose2D", None) == 0b111
    assert mask_from_names("Twist3D", ["yaw_rate"]) == 1 << 5
    assert names_from_mask("Pose3D", 0b100100) == ("z", "yaw")
    assert position_components("Pose3D") == ("x", "y", "z")


def test_mask_errors() -> None:
    with pytest.raises(ValueError, match=r"expected a component of Pose2D \(x, y, yaw\), got 'z'"):
        mask_from_names("Pose2D", ["z"])
    with pytest.raises(ValueError, match=r"expected a mask of 3 bits for Pose2D, got 0x8"):
        names_from_mask("Pose2D", 8)
    with pytest.raises(KeyError):
        mask_from_names("Odometry", None)
    with pytest.raises(ValueError, match="pose message"):
        position_components("Twist2D")


messages = st.sampled_from(sorted(MESSAGE_COMPONENTS))


@given(messages, st.data())
def test_mask_round_trip(message: str, data: st.DataObject) -> None:
    comps = MESSAGE_COMPONENTS[message]
    chosen = data.draw(st.lists(st.sampled_from(comps), unique=True))
    bits = mask_from_names(message, chosen)
    assert names_from_mask(message, bits) == tuple(c for c in comps if c in chosen)
    assert bits.bit_count() == len(chosen)
    assert mask_from_names(message, names_from_mask(message, bits)) == bits


def test_the_views_are_the_tables() -> None:
    # vind.config.layouts derives from vind.layouts: the same components, dims and states
    from vind.config.layouts import is_accel, is_pose, is_range, is_twist
    from vind.layouts import MESSAGE_LAYOUTS, MOTION_LAYOUTS, Quantity

    for kind, layout in MESSAGE_LAYOUTS.items():
        assert components(kind.value) == layout.components
        assert MESSAGE_DIM[kind.value] == (3 if layout.is_3d else 2)
        assert is_pose(kind.value) is (layout.quantity is Quantity.POSE)
        assert is_twist(kind.value) is (layout.quantity is Quantity.TWIST)
        assert is_accel(kind.value) is (layout.quantity is Quantity.ACCEL)
        assert is_range(kind.value) is (layout.quantity is Quantity.RANGE)
    assert not is_pose("imu") and not is_range("imu")
    assert components("Range") == ("range",)
    for name, m in MOTION_LAYOUTS.items():
        assert state_layout(name).states == m.configuration_states
    # the configuration names imu3d's attitude error theta_*, the filter's covariance r*
    assert state_layout("imu3d").states[6:9] == ("theta_x", "theta_y", "theta_z")
    assert MOTION_LAYOUTS["imu3d"].error_states[6:9] == ("rx", "ry", "rz")
