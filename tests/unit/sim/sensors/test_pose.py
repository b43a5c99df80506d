"""Simulated pose sensors: extrinsics, reference frames, delays, noise, planar view."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.geometry import Transform3D, angle_diff, quat_conjugate, quat_multiply, rotvec_from_quat
from vind.msg import MessageKind, to_proto, validate_proto
from vind.sim import (
    Mounting,
    PoseSensor,
    drone_path_3d,
    optitrack,
    optitrack_degraded,
    pioneer_lab_path,
)


def _exact(**kw: object) -> PoseSensor:
    return PoseSensor(
        name="pose",
        rate_hz=100.0,
        position_sigma_m=(0.0, 0.0, 0.0),
        rotation_sigma_rad=(0.0, 0.0, 0.0),
        **kw,  # type: ignore[arg-type]
    )


def test_extrinsic_and_reference_frame_known_answer() -> None:
    traj = drone_path_3d(10.0, 0)
    mount = Mounting.from_euler_zyx_deg((0.2, -0.1, 0.05), 40.0, 10.0, -20.0)
    ref = Mounting.from_euler_zyx_deg((1.0, 2.0, 0.5), -30.0)
    s = _exact(mounting=mount, reference=ref).sample(traj, 3.0, 3.1, np.random.default_rng(0))
    st = traj.evaluate(s.t_s)
    T_b_s = Transform3D.from_quat(mount.rotation_wxyz, mount.translation_m)
    T_w_r = Transform3D.from_quat(ref.rotation_wxyz, ref.translation_m)
    for i in range(len(s)):
        T_w_b = Transform3D.from_quat(st.q_wxyz[i], st.position_m[i])
        T_r_s = T_w_r.inverse() @ T_w_b @ T_b_s
        np.testing.assert_allclose(s.position_m[i], T_r_s.translation, atol=1e-12)
        np.testing.assert_allclose(np.abs(np.dot(s.q_wxyz[i], T_r_s.quat_wxyz)), 1.0, atol=1e-12)


def test_delay_known_answer() -> None:
    traj = drone_path_3d(10.0, 0)
    late = _exact(delay_s=0.025).sample(traj, 2.0, 2.5, np.random.default_rng(0))
    on_time = _exact(phase_s=-0.025).sample(traj, 2.0 - 0.025, 2.5, np.random.default_rng(0))
    # the late sensor's sample stamped S equals the on-time one stamped S − 25 ms
    np.testing.assert_allclose(late.position_m, on_time.position_m[: len(late)], atol=1e-12)
    np.testing.assert_array_equal(late.stamps_ns - 25_000_000, on_time.stamps_ns[: len(late)])


def test_noise_statistics() -> None:
    traj = drone_path_3d(60.0, 4)
    sensor = replace(
        optitrack(rate_hz=200.0),
        position_sigma_m=(0.001, 0.002, 0.003),
        rotation_sigma_rad=(0.01, 0.02, 0.005),
    )
    s = sensor.sample(traj, 0.0, 60.0, np.random.default_rng(5))
    p, q = sensor.ideal(traj, s.t_s)
    n = len(s)
    tol = 4.0 / np.sqrt(2 * n)
    np.testing.assert_allclose((s.position_m - p).std(axis=0), [0.001, 0.002, 0.003], rtol=tol)
    # orientation error in the sensor frame: R_true⁻¹ R_meas = exp(δθ)
    dtheta = rotvec_from_quat(quat_multiply(quat_conjugate(q), s.q_wxyz))
    np.testing.assert_allclose(dtheta.std(axis=0), [0.01, 0.02, 0.005], rtol=tol)


def test_planar_view_and_degraded_copy() -> None:
    traj = pioneer_lab_path(60.0, 1)
    exact = _exact(planar=True)
    msgs = exact.generate(traj, 0.0, 1.0, np.random.default_rng(0))
    st = traj.evaluate_ns(np.array([m.stamp_ns for m in msgs]))
    assert all(m.kind is MessageKind.POSE2D and m.mask == 0b111 for m in msgs)
    vals = np.array([m.values for m in msgs])
    np.testing.assert_allclose(vals[:, :2], st.position_m[:, :2], atol=1e-12)
    np.testing.assert_allclose(angle_diff(vals[:, 2], st.yaw_rad), 0.0, atol=1e-12)

    noisy = optitrack_degraded()
    assert noisy.kinds == (MessageKind.POSE2D,)
    s = noisy.sample(traj, 0.0, 60.0, np.random.default_rng(2))
    st = traj.evaluate(s.t_s)
    n = len(s)
    assert n == 7200  # same 120 Hz stamps as optitrack()
    np.testing.assert_array_equal(s.stamps_ns, optitrack().grid_ns(0.0, 60.0))
    err = s.position_m[:, :2] - st.position_m[:, :2]
    np.testing.assert_allclose(err.std(axis=0), 0.5, rtol=4.0 / np.sqrt(2 * n))
    yaw_err = angle_diff(s.yaw_rad, st.yaw_rad)
    np.testing.assert_allclose(yaw_err.std(), 0.1, rtol=4.0 / np.sqrt(2 * n))
    m = noisy.messages(s)[0]
    assert m.covariance[0, 0] == pytest.approx(0.25, rel=1e-5)
    assert m.covariance[2, 2] == pytest.approx(0.01, rel=1e-3)


def test_pose3d_messages() -> None:
    sensor = optitrack()
    msgs = sensor.generate(drone_path_3d(5.0, 0), 0.0, 0.5, np.random.default_rng(0))
    assert len(msgs) == 60 and sensor.rate_hz == 120.0
    m = msgs[0]
    assert m.kind is MessageKind.POSE3D and m.mask == 0b111111 and m.frame_id == "map"
    np.testing.assert_allclose(np.diag(m.covariance), [1e-6] * 3 + [4e-6] * 3)
    assert np.linalg.norm(m.q_wxyz) == pytest.approx(1.0)
    for m in msgs[::7]:
        validate_proto(to_proto(m))


def test_invalid_sigma_is_named() -> None:
    with pytest.raises(ConfigError, match=r"mocap\.position_sigma_m: expected σ ≥ 0"):
        PoseSensor(name="mocap", rate_hz=100.0, position_sigma_m=(-1.0, 0.0, 0.0))
