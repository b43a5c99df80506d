"""Ground-truth trajectories: exact derivatives, non-holonomy, excitation, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from vind.geometry import matrix_from_quat, vee
from vind.sim import (
    Composite,
    EulerTrajectory,
    Harmonics,
    SmoothRamp,
    Trajectory,
    drone_path_3d,
    pioneer_lab_path,
)
from vind.sim.trajectory import GRAVITY_W_M_S2

FloatArray = NDArray[np.float64]


def _fd(f: FloatArray, h: float) -> FloatArray:
    """Central difference of samples spaced h apart (drops the two ends)."""
    return np.asarray((f[2:] - f[:-2]) / (2.0 * h))


# --- signals ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "signal",
    [
        Harmonics(0.3, 0.7, (1.0, 0.2), (1.3, 4.1), (0.2, -1.0)),
        SmoothRamp(1.0, 9.0, 2.0),
        Composite(Harmonics(0.0, 1.0, (0.5,), (2.0,), (0.3,)), SmoothRamp(0.0, 10.0, 3.0)),
    ],
    ids=["harmonics", "ramp", "composite"],
)
def test_signal_derivatives_match_finite_differences(signal: Harmonics) -> None:
    h = 1e-4
    x = np.arange(-1.0, 12.0, h)
    d = signal.derivatives(x)
    for k in range(3):
        np.testing.assert_allclose(_fd(d[k], h), d[k + 1][1:-1], atol=2e-4 * max(1, k * 10))


def test_smooth_ramp_starts_and_stops_at_rest() -> None:
    r = SmoothRamp(0.0, 10.0, 2.0)
    d = r.derivatives(np.array([-1.0, 0.0, 2.0, 5.0, 8.0, 10.0, 11.0]))
    np.testing.assert_allclose(d[1], [0, 0, 1, 1, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(d[2:], 0.0, atol=1e-12)  # τ̈, τ⃛ vanish at the junctions
    assert d[0, 0] == d[0, 1] == 0.0
    assert d[0, 6] == pytest.approx(10.0 - 2.0)  # total progress: duration − ramp


def test_smooth_ramp_rejects_overlapping_ramps() -> None:
    with pytest.raises(ValueError, match=r"end_s - start_s ≥ 2 ramp_s"):
        SmoothRamp(0.0, 3.0, 2.0)
    with pytest.raises(ValueError, match="ramp_s: expected > 0"):
        SmoothRamp(0.0, 3.0, 0.0)


def test_harmonics_rejects_mismatched_lengths() -> None:
    with pytest.raises(ValueError, match="as many amplitudes"):
        Harmonics(0.0, 0.0, (1.0,), (1.0, 2.0), (0.0,))


# --- trajectories ----------------------------------------------------------------------------


def _check_derivatives(traj: Trajectory, t0: float, t1: float) -> None:
    h = 1e-4
    t = np.arange(t0, t1, h)
    st = traj.evaluate(t)
    vel_scale = max(1.0, float(np.abs(st.velocity_m_s).max()))
    np.testing.assert_allclose(_fd(st.position_m, h), st.velocity_m_s[1:-1], atol=1e-6 * vel_scale)
    np.testing.assert_allclose(_fd(st.velocity_m_s, h), st.accel_m_s2[1:-1], atol=1e-5 * vel_scale)
    R = matrix_from_quat(st.q_wxyz)
    # [ω]× = Rᵀ Ṙ
    omega_fd = vee(np.einsum("nji,njk->nik", R[1:-1], _fd(R, h)))
    np.testing.assert_allclose(omega_fd, st.omega_rad_s[1:-1], atol=1e-6)
    np.testing.assert_allclose(_fd(st.omega_rad_s, h), st.alpha_rad_s2[1:-1], atol=1e-5)


@pytest.mark.parametrize("t0", [0.0, 1.7, 20.0, 58.5])
def test_pioneer_derivatives_are_exact(t0: float) -> None:
    # windows at the start ramp, in cruise and at the stop ramp
    _check_derivatives(pioneer_lab_path(60.0, seed=3), t0 - 0.2, t0 + 1.0)


@pytest.mark.parametrize("t0", [0.5, 2.0, 11.0])
def test_drone_derivatives_are_exact(t0: float) -> None:
    _check_derivatives(drone_path_3d(20.0, seed=5), t0 - 0.2, t0 + 1.0)


@pytest.mark.parametrize("seed", range(6))
def test_pioneer_is_planar_non_holonomic_and_lab_sized(seed: int) -> None:
    traj = pioneer_lab_path(120.0, seed)
    st = traj.sample(50.0)
    np.testing.assert_allclose(st.velocity_body_m_s[:, 1:], 0.0, atol=1e-12)  # no slip, no z
    np.testing.assert_allclose(st.position_m[:, 2], 0.0)
    np.testing.assert_allclose(st.q_wxyz[:, 1:3], 0.0)  # roll = pitch = 0
    np.testing.assert_allclose(st.omega_rad_s[:, :2], 0.0)
    assert (st.velocity_body_m_s[:, 0] >= 0.0).all()  # always forward
    cruise = (st.t_s > 3.0) & (st.t_s < 117.0)
    speed = np.linalg.norm(st.velocity_m_s, axis=1)[cruise]
    assert speed.min() > 0.28 and speed.max() < 0.52
    assert 0.35 < speed.mean() < 0.43
    extent = st.position_m.max(axis=0) - st.position_m.min(axis=0)
    assert 5.4 < extent[0] < 6.8 and 3.4 < extent[1] < 4.8
    assert np.abs(st.position_m[:, :2]).max() < 3.6
    # at rest at both ends
    np.testing.assert_allclose(st.velocity_m_s[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(st.omega_rad_s[[0, -1]], 0.0, atol=1e-12)


def test_pioneer_specific_force_is_gravity_at_rest() -> None:
    st = pioneer_lab_path(30.0, 0).evaluate([-1.0, 0.0, 30.0])
    np.testing.assert_allclose(st.specific_force_m_s2, np.tile(-GRAVITY_W_M_S2, (3, 1)), atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_drone_path_excites_every_axis(seed: int) -> None:
    st = drone_path_3d(30.0, seed).sample(200.0)
    assert (np.abs(st.omega_rad_s).max(axis=0) > 2.0).all()
    assert (np.abs(st.accel_m_s2).max(axis=0) > 2.0).all()
    assert (np.abs(st.accel_m_s2).max(axis=0) < 10.0).all()
    euler_pitch = np.arcsin(np.clip(-matrix_from_quat(st.q_wxyz)[:, 2, 0], -1, 1))
    assert np.abs(euler_pitch).max() < 1.0  # far from gimbal lock


def test_same_seed_same_path_and_different_seed_different_path() -> None:
    t = np.linspace(0.0, 30.0, 301)
    for make in (pioneer_lab_path, drone_path_3d):
        a, b, c = make(30.0, 7).evaluate(t), make(30.0, 7).evaluate(t), make(30.0, 8).evaluate(t)
        assert np.array_equal(a.position_m, b.position_m)
        assert np.array_equal(a.q_wxyz, b.q_wxyz)
        assert not np.allclose(a.position_m, c.position_m)


def test_evaluate_ns_matches_evaluate_and_rejects_floats() -> None:
    traj = drone_path_3d(10.0, 1)
    a = traj.evaluate_ns(np.array([1_500_000_000, 2_000_000_001]))
    b = traj.evaluate([1.5, 2.000000001])
    np.testing.assert_allclose(a.position_m, b.position_m, rtol=0, atol=1e-12)
    with pytest.raises(TypeError, match="integer nanoseconds"):
        traj.evaluate_ns(np.array([1.5]))


def test_scalar_evaluation_and_sampling_grid() -> None:
    traj = pioneer_lab_path(10.0, 0)
    assert len(traj.evaluate(3.0)) == 1
    st = traj.sample(100.0)
    assert len(st) == 1001 and st.t_s[0] == 0.0 and st.t_s[-1] == pytest.approx(10.0)
    assert traj.duration_s == 10.0
    assert not st.position_m.flags.writeable


def test_point_kinematics_of_a_spinning_body() -> None:
    # yaw = 2 t about a fixed origin: a point at r = (0.5, 0, 0) moves on a circle
    zero = Harmonics()
    traj = EulerTrajectory(zero, zero, zero, Harmonics(0.0, 2.0), zero, zero, 0.0, 1.0)
    st = traj.evaluate([0.0])
    p, v, a = st.point([0.5, 0.0, 0.0])
    np.testing.assert_allclose(p, [[0.5, 0.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(v, [[0.0, 1.0, 0.0]], atol=1e-15)  # ω r
    np.testing.assert_allclose(a, [[-2.0, 0.0, 0.0]], atol=1e-15)  # −ω² r


def test_duration_must_be_positive() -> None:
    with pytest.raises(ValueError, match="duration_s: expected > 0"):
        pioneer_lab_path(0.0)
