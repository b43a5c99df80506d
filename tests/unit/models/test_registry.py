"""The motion-model registry: specs, registration and third-party models by entry point."""

from __future__ import annotations

import importlib
import sys
import textwrap
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest

from vind.errors import EstimationError
from vind.filters import ExtendedKalmanFilter, belief_from
from vind.layouts import MOTION_LAYOUTS
from vind.models import (
    MOTION_MODEL_REGISTRY,
    Cv2D,
    LinearMeasurement,
    LinearMotionModel,
    ModelParameter,
    MotionModelRegistry,
    MotionModelSpec,
    motion_model_from_name,
    motion_model_spec,
)

TOY_MODULE = '''
"""A third-party motion model: constant position in the plane (on the linear kernel)."""

import numpy as np

from vind.models import LinearMotionModel


class ConstantPosition(LinearMotionModel):
    """Constant position: x' = x, random-walk noise of sigma_m per step."""

    name = "constant_position"

    def __init__(self, sigma_m: float = 0.1) -> None:
        super().__init__(np.eye(2), np.eye(2) * sigma_m**2, state_names=("x", "y"))
'''


@pytest.fixture
def toy_distribution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A real installed distribution: a dist-info folder with METADATA and entry_points.txt and
    its module, on sys.path (importlib.metadata finds it as it finds any installed package)."""
    info = tmp_path / "toy_models-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-models\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[vind.motion_models]\nconstant_position = toy_models:ConstantPosition\n"
        "broken = toy_models:not_there\n"
    )
    (tmp_path / "toy_models.py").write_text(textwrap.dedent(TOY_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()
    MOTION_MODEL_REGISTRY.reload_entry_points()
    yield tmp_path
    for name in ("constant_position", "broken"):
        if name in MOTION_MODEL_REGISTRY._specs:
            MOTION_MODEL_REGISTRY.unregister(name)
    sys.modules.pop("toy_models", None)
    MOTION_MODEL_REGISTRY.reload_entry_points()


def test_builtin_specs_come_from_the_table() -> None:
    for name, layout in MOTION_LAYOUTS.items():
        spec = motion_model_spec(name)
        assert (spec.name, spec.kernel_id, spec.layout) == (name, layout.kernel_id, layout)
        assert spec.doc
    assert motion_model_spec("linear").layout is None
    assert motion_model_spec("omni3d").parameters == (
        ModelParameter("Qc", "ArrayLike | None", None, False),
        ModelParameter("two_d", "bool", False, False),
    )
    assert [p.name for p in motion_model_spec("linear").parameters if p.required] == ["F", "Q"]


def test_build_checks_the_parameters() -> None:
    assert isinstance(motion_model_from_name("cv2d"), Cv2D)
    with pytest.raises(EstimationError, match=r"motion model 'cv2d': unknown parameter\(s\) bogus"):
        motion_model_from_name("cv2d", bogus=1)
    with pytest.raises(
        EstimationError, match=r"motion model 'linear': missing parameter\(s\) F, Q"
    ):
        motion_model_from_name("linear")


def test_register_and_refuse_a_taken_name() -> None:
    registry = MotionModelRegistry(group=None)

    class Still(LinearMotionModel):
        """Still."""

        name = "still"

        def __init__(self) -> None:
            super().__init__(np.eye(1), np.eye(1))

    spec = registry.register(Still)
    assert registry.get("still") is spec and "still" in registry and len(registry) == 1
    other = MotionModelSpec("still", 0, None, (), Still, "another")
    with pytest.raises(ValueError, match="a motion model named 'still' is registered already"):
        registry.register(other)
    registry.register(other, replace=True)
    assert registry.get("still").doc == "another"
    with pytest.raises(TypeError, match="expected a MotionModel subclass"):
        MotionModelSpec.of(int)  # type: ignore[arg-type]
    with pytest.raises(EstimationError, match="unknown motion model 'nope'; expected one of still"):
        registry.get("nope")


def test_a_third_party_model_is_found_through_its_entry_point(toy_distribution: Path) -> None:
    assert "toy_models" not in sys.modules
    found = {ep.name for ep in entry_points(group="vind.motion_models")}
    assert {"constant_position", "broken"} <= found
    registry = MotionModelRegistry()  # the default group
    # a lookup that the built-in models answer does not load third-party code
    registry.register(Cv2D)
    registry.get("cv2d")
    assert "toy_models" not in sys.modules
    # the first miss reads the group; a plug-in that does not load fails its own lookups only
    spec = registry.get("constant_position")
    assert "toy_models" in sys.modules
    assert spec.name == "constant_position" and spec.layout is None
    with pytest.raises(
        EstimationError,
        match=r"motion model 'broken' \(entry point 'toy_models:not_there' of "
        r"vind.motion_models\): cannot load: AttributeError",
    ):
        registry.get("broken")
    assert "broken" not in registry.names()


def test_the_global_registry_runs_a_third_party_model(toy_distribution: Path) -> None:
    model = motion_model_from_name("constant_position", sigma_m=0.5)
    spec = motion_model_spec("constant_position")
    assert spec.kernel_id == LinearMotionModel.kernel_id
    assert spec.parameters == (ModelParameter("sigma_m", "float", 0.1, False),)
    assert "constant_position" in MOTION_MODEL_REGISTRY.names()
    # through an EKF: predict grows P by Q, an update pulls x to z
    ekf = ExtendedKalmanFilter()
    belief = belief_from(model, np.zeros(2), np.eye(2))
    belief = ekf.predict(belief, model, None, 1.0)
    np.testing.assert_allclose(belief.P, np.eye(2) * 1.25)
    meas = LinearMeasurement(model, np.eye(2))
    result = ekf.update(belief, meas, [1.0, -1.0], np.eye(2) * 1.25)
    np.testing.assert_allclose(result.belief.x, [0.5, -0.5])
