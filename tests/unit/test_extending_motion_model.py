"""docs/extending.md, "Add a motion model", followed with a toy constant-position model."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from vind.errors import EstimationError
from vind.filters import ExtendedKalmanFilter, KalmanFilter, belief_from
from vind.models import (
    MOTION_MODEL_REGISTRY,
    LinearMeasurement,
    LinearMotionModel,
    ModelParameter,
    motion_model_from_name,
    motion_model_spec,
    register_motion_model,
)


# step 1: the class, on the linear kernel
class ConstantPosition(LinearMotionModel):
    """Constant position in the plane: x' = x, a random walk of sigma_m per step."""

    name = "constant_position"

    def __init__(self, sigma_m: float = 0.1) -> None:
        super().__init__(np.eye(2), np.eye(2) * sigma_m**2, state_names=("x", "y"))


@pytest.fixture
def registered() -> Iterator[None]:
    # step 2: register it in the process
    register_motion_model(ConstantPosition)
    yield
    MOTION_MODEL_REGISTRY.unregister("constant_position")


def test_the_recipe_registers_and_runs_the_model(registered: None) -> None:
    spec = motion_model_spec("constant_position")
    assert spec.kernel_id == LinearMotionModel.kernel_id and spec.layout is None
    assert spec.parameters == (ModelParameter("sigma_m", "float", 0.1, False),)
    assert spec.doc == "Constant position in the plane: x' = x, a random walk of sigma_m per step."
    # step 3: use it by name, through the filters
    model = motion_model_from_name("constant_position", sigma_m=0.5)
    assert isinstance(model, ConstantPosition) and model.state_names == ("x", "y")
    gps = LinearMeasurement(model, np.eye(2))
    z, R = np.array([2.0, -1.0]), np.eye(2) * 0.25
    for filt in (ExtendedKalmanFilter(), KalmanFilter()):
        belief = belief_from(model, np.zeros(2), np.eye(2))
        predicted = filt.predict(belief, model, None, 1.0)
        np.testing.assert_allclose(predicted.x, [0.0, 0.0])
        np.testing.assert_allclose(predicted.P, np.eye(2) * 1.25)  # P + Q
        result = filt.update(predicted, gps, z, R)
        k = 1.25 / (1.25 + 0.25)  # the Kalman gain of each axis
        np.testing.assert_allclose(result.belief.x, k * z)
        np.testing.assert_allclose(result.belief.P, np.eye(2) * (1 - k) * 1.25)


def test_an_unregistered_model_is_unknown() -> None:
    with pytest.raises(EstimationError, match="unknown motion model 'constant_position'"):
        motion_model_from_name("constant_position")
