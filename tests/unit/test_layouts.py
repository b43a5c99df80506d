"""The layout table, and every view derived from it equal to it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import vind.config.layouts as config_layouts
from vind import msg
from vind.layouts import (
    MESSAGE_LAYOUTS,
    MOTION_AUGMENTED_OFFSET,
    MOTION_LAYOUTS,
    MOTION_LINEAR_KERNEL_ID,
    Manifold,
    ManifoldBlock,
    MessageKind,
    MotionLayout,
    kind_from_name,
    message_layout,
)
from vind.models import MEASUREMENT_CLASSES, MOTION_MODEL_REGISTRY, LinearMotionModel
from vind.models import kernels as _k
from vind.models.kernels import motion as _k_motion
from vind.msg import proto, wire


def test_the_table_is_pure_data() -> None:
    # a fresh interpreter: importing the table loads neither protobuf, numpy nor numba
    code = (
        "import sys, vind.layouts; "
        "print(sorted(m for m in ('google.protobuf', 'numpy', 'numba') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_every_kind_has_a_layout_with_consistent_lengths() -> None:
    assert set(MESSAGE_LAYOUTS) == set(MessageKind)
    for kind, layout in MESSAGE_LAYOUTS.items():
        assert layout.kind is kind and kind.spec is layout
        assert len(set(layout.components)) == layout.dim == len(layout.units)
        assert len(set(layout.value_names)) == layout.value_size == len(layout.value_fields)
        assert layout.full_mask == (1 << layout.dim) - 1
        assert kind_from_name(kind.full_name) is kind is message_layout(kind.value).kind


def test_the_ros_orders() -> None:
    assert MessageKind.POSE3D.spec.components == ("x", "y", "z", "roll", "pitch", "yaw")
    assert MessageKind.POSE3D.spec.value_names == ("x", "y", "z", "qw", "qx", "qy", "qz")
    assert MessageKind.POSE2D.spec.components == ("x", "y", "yaw")
    assert MessageKind.RANGE.spec.components == ("range",)
    assert MessageKind.POSE3D.spec.component_fields == (
        *("position.x", "position.y", "position.z"),
        *("orientation",) * 3,
    )


def test_message_kind_has_one_definition() -> None:
    assert msg.MessageKind is MessageKind
    assert msg.KIND_SPECS is MESSAGE_LAYOUTS
    assert msg.kind_from_name is kind_from_name


def test_config_views_equal_the_table() -> None:
    for kind, layout in MESSAGE_LAYOUTS.items():
        assert config_layouts.MESSAGE_COMPONENTS[kind.value] == layout.components
        assert config_layouts.MESSAGE_DIM[kind.value] == (3 if layout.is_3d else 2)
        assert config_layouts.mask_from_names(kind.value) == layout.full_mask
    gyro, accel = config_layouts.IMU_STREAMS
    assert gyro.components == MessageKind.TWIST3D.spec.components[3:]
    assert accel.components == MessageKind.ACCEL3D.spec.components[:3]
    assert set(config_layouts.MOTION_MODELS) == set(MOTION_LAYOUTS)
    for name, m in MOTION_LAYOUTS.items():
        view = config_layouts.MOTION_MODELS[name]
        assert view.states == m.configuration_states
        assert (view.dim, view.imu_driven, view.linear, view.doc) == (
            m.dim,
            m.imu_driven,
            m.linear,
            m.doc,
        )


def test_measurement_views_equal_the_table() -> None:
    assert set(MEASUREMENT_CLASSES) == set(MessageKind)
    for kind, cls in MEASUREMENT_CLASSES.items():
        assert cls.message is kind
        assert cls.components == MESSAGE_LAYOUTS[kind].components
        # z is the message's values, except a range's: the range alone (the beacon is the
        # model's)
        expected = 1 if kind is MessageKind.RANGE else MESSAGE_LAYOUTS[kind].value_size
        assert cls.value_size == expected


def test_motion_views_equal_the_table() -> None:
    for name, layout in MOTION_LAYOUTS.items():
        spec = MOTION_MODEL_REGISTRY.get(name)
        assert spec.layout is layout and spec.kernel_id == layout.kernel_id
        cls = spec.constructor
        assert isinstance(cls, type)
        assert cls.state_names == layout.states  # type: ignore[attr-defined]
        assert cls.error_names == layout.error_states  # type: ignore[attr-defined]
        assert cls.angle_indices == layout.angle_indices  # type: ignore[attr-defined]
        assert cls.input_names == layout.inputs  # type: ignore[attr-defined]
        assert cls.kinematics == layout.kinematics  # type: ignore[attr-defined]
        assert tuple(_k_motion._wrap_indices(layout.kernel_id)) == layout.angle_range
    assert (_k.MOTION_PLANAR_IMU, _k.MOTION_IMU3D, _k.MOTION_OMNI3D) == (1, 2, 3)
    assert (_k.MOTION_CV2D, _k.MOTION_UNICYCLE2D, _k.MOTION_LINEAR) == (4, 5, 0)
    assert MOTION_LINEAR_KERNEL_ID == LinearMotionModel.kernel_id == 0
    assert MOTION_AUGMENTED_OFFSET == _k.MOTION_AUGMENTED


@pytest.mark.parametrize("name", sorted(MOTION_LAYOUTS))
def test_the_kernels_wrap_exactly_the_tables_angles(name: str) -> None:
    layout = MOTION_LAYOUTS[name]
    model = MOTION_MODEL_REGISTRY.get(name).build()
    x = model.initial_state()
    dx = np.full(model.dim_dx, 4.0)  # 4 rad wraps to 4 - 2π
    out = model.boxplus(x, dx)
    for block in layout.blocks:
        if block.manifold is Manifold.SO3:
            q = out[block.start : block.start + 4]
            assert np.linalg.norm(q) == pytest.approx(1.0)
            continue
        for i in range(block.start, block.stop):
            # in x, after an SO(3) block the state is one entry longer than δx
            shift = sum(1 for b in layout.blocks if b.manifold is Manifold.SO3 and b.stop <= i)
            expected = 4.0 - 2 * np.pi if block.manifold is Manifold.ANGLE else 4.0
            assert out[i + shift] == pytest.approx(expected), (name, i)


def test_protobuf_fields_are_the_tables() -> None:
    for kind, layout in MESSAGE_LAYOUTS.items():
        cls = proto.proto_class(kind)
        assert cls.DESCRIPTOR.name == kind.value
        for path in layout.value_fields:
            desc = cls.DESCRIPTOR
            *parents, leaf = path.split(".")
            for p in parents:
                sub = desc.fields_by_name[p].message_type
                assert sub is not None, (kind, path)
                desc = sub
            assert leaf in desc.fields_by_name, (kind, path)
        w = wire._WIRE[kind]
        assert (w.dim, w.size, w.full_mask) == (layout.dim, layout.dim**2, layout.full_mask)


def test_a_bad_layout_is_refused() -> None:
    with pytest.raises(ValueError, match="blocks cover 1 error states and 1 states, expected 2"):
        MotionLayout(
            "bad",
            9,
            ("a", "b"),
            ("a", "b"),
            (ManifoldBlock(Manifold.EUCLIDEAN, 0, 1),),
            (),
            frozenset(),
            2,
            False,
            True,
        )
    with pytest.raises(ValueError, match="kernel id"):
        MotionLayout(
            "bad",
            100,
            ("a",),
            ("a",),
            (ManifoldBlock(Manifold.EUCLIDEAN, 0, 1),),
            (),
            frozenset(),
            2,
            False,
            True,
        )


def test_every_built_in_model_with_a_position_names_its_position_states() -> None:
    for name, m in MOTION_LAYOUTS.items():
        if "position" in m.kinematics:
            assert len(m.position_states) == m.dim, name
            assert set(m.position_states) <= set(m.error_states), name
    assert MOTION_LAYOUTS["imu3d"].position_states == ("px", "py", "pz")
    assert MOTION_LAYOUTS["cv2d"].position_states == ("x", "y")
    with pytest.raises(ValueError, match="position_states must be 2 of the error states"):
        MotionLayout(
            "bad",
            9,
            ("a", "b"),
            ("a", "b"),
            (ManifoldBlock(Manifold.EUCLIDEAN, 0, 2),),
            (),
            frozenset({"position"}),
            2,
            False,
            True,
            position_states=("a", "c"),
        )
