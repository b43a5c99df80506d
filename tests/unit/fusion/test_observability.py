"""The observability matrix of the real motion and measurement models."""

from __future__ import annotations

import numpy as np

from vind.fusion.observability import (
    analyse_observability,
    generic_state,
    measurement_jacobian,
    observability_at,
)
from vind.models import (
    Cv2D,
    Omni3D,
    Pose2DMeasurement,
    Pose3DMeasurement,
    Twist3DMeasurement,
)


def test_positions_alone_leave_the_attitude_to_the_motion() -> None:
    # at rest positions say nothing of how the body is turned; along a motion that turns and
    # accelerates they say almost all of it, not quite: one direction mixing roll with body
    # velocities and rates stays unobservable
    mm = Omni3D()
    gps = Pose3DMeasurement(mm, mask=[True, True, True, False, False, False])
    rest, moving = analyse_observability(mm, [("gps", "gps", gps)])
    assert {"roll", "pitch", "yaw"} <= set(rest.undetermined)
    assert {"x", "y", "z"}.isdisjoint(rest.undetermined)
    assert "yaw" not in moving.undetermined
    assert moving.rank == 14 and len(moving.directions) == 1


def test_positions_and_body_velocity_fix_the_heading_only_while_moving() -> None:
    mm = Omni3D()
    gps = Pose3DMeasurement(mm, mask=[True, True, True, False, False, False])
    odom = Twist3DMeasurement(mm, mask=[True, True, True, True, True, True])
    rest, moving = analyse_observability(mm, [("gps", "gps", gps), ("odom", "odom", odom)])
    assert "yaw" in rest.undetermined
    assert "yaw" not in moving.undetermined


def test_velocities_alone_leave_position_and_heading_unobservable() -> None:
    mm = Omni3D()
    odom = Twist3DMeasurement(mm, mask=[True, True, True, True, True, True])
    rest, moving = analyse_observability(mm, [("odom", "odom", odom)])
    assert set(moving.undetermined) == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert {str(d) for d in moving.directions} >= {"x", "y", "z"}
    assert rest.rank == moving.rank == 9


def test_two_d_states_are_held_not_unobservable() -> None:
    mm = Omni3D(two_d=True)
    pose = Pose3DMeasurement(mm, mask=[True, True, False, False, False, True])
    _, moving = analyse_observability(mm, [("p", "p", pose)])
    assert set(moving.held) == {"z", "roll", "pitch", "vz", "vroll", "vpitch", "az"}
    assert moving.undetermined == ()


def test_planar_sensors_leave_z_unobservable_in_a_free_3d_model() -> None:
    mm = Omni3D()
    pose = Pose3DMeasurement(mm, mask=[True, True, False, False, False, True])
    _, moving = analyse_observability(mm, [("p", "p", pose)])
    assert "z" in moving.undetermined
    assert not moving.held


def test_no_measurement_observes_nothing() -> None:
    mm = Cv2D()
    result = observability_at(mm, [], mm.initial_state(), None)
    assert result.rank == 0
    assert result.undetermined == mm.error_names


def test_jacobian_columns_name_the_observed_states() -> None:
    mm = Cv2D()
    pose = Pose2DMeasurement(mm, mask=[True, True, False])
    j = measurement_jacobian(pose, generic_state(mm), "p", "p")
    assert j.components == ("x", "y")
    assert j.observed_states(mm.error_names) == ("x", "y")
    assert j.H.shape == (2, 6)


def test_generic_state_is_reproducible_and_has_no_zero_entry() -> None:
    mm = Omni3D()
    a, b = generic_state(mm), generic_state(mm)
    assert np.array_equal(a, b)
    assert np.all(np.abs(a) > 0.1)
