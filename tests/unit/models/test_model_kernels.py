"""The SO(3)/quaternion helpers inside the numba kernels against vind.geometry and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from vind import geometry as geo
from vind.models import kernels as k

FloatArray = NDArray[np.float64]


def _rotvecs(seed: int, n: int = 25) -> list[FloatArray]:
    rng = np.random.default_rng(seed)
    out = [rng.normal(size=3) * s for s in np.geomspace(1e-9, 3.0, n)]
    out.append(np.array([np.pi - 1e-9, 0.0, 0.0]))  # next to the cut at π
    out.append(np.zeros(3))
    return out


def test_so3_exp_and_log_match_geometry_and_scipy() -> None:
    for phi in _rotvecs(1):
        R = k.so3_exp(phi)
        np.testing.assert_allclose(R, geo.so3_exp(phi), atol=1e-12)
        np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)
        back = k.so3_log(R)
        np.testing.assert_allclose(k.so3_exp(back), R, atol=1e-12)
        if np.linalg.norm(phi) < np.pi - 1e-6:
            np.testing.assert_allclose(back, phi, atol=1e-9)


def test_quaternion_helpers_match_geometry() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        p = geo.quat_normalize(rng.normal(size=4))
        q = geo.quat_normalize(rng.normal(size=4))
        np.testing.assert_allclose(k.quat_mul(p, q), geo.quat_multiply(p, q), atol=1e-14)
        np.testing.assert_allclose(k.matrix_from_quat(p), geo.matrix_from_quat(p), atol=1e-14)
        qc = k.quat_from_matrix(geo.matrix_from_quat(p))
        np.testing.assert_allclose(qc, geo.quat_canonical(p), atol=1e-12)
        phi = rng.normal(size=3)
        np.testing.assert_allclose(k.quat_exp(phi), geo.quat_from_rotvec(phi), atol=1e-14)
        np.testing.assert_allclose(k.quat_log(p), geo.rotvec_from_quat(p), atol=1e-12)


def test_euler_helpers_match_geometry() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        r, p, y = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = k.matrix_from_rpy(r, p, y)
        np.testing.assert_allclose(R, geo.matrix_from_euler_zyx(y, p, r), atol=1e-14)
        np.testing.assert_allclose(k.rpy_from_matrix(R), [r, p, y], atol=1e-9)
        # E maps Euler-angle rates to body rates: R(rpy + ε e) ≈ R Exp(ε E e)
        E = k.euler_rate_to_body(r, p)
        np.testing.assert_allclose(k.body_to_euler_rate(r, p) @ E, np.eye(3), atol=1e-12)
        eps = 1e-7
        for j in range(3):
            d = np.zeros(3)
            d[j] = eps
            Rp = k.matrix_from_rpy(r + d[0], p + d[1], y + d[2])
            np.testing.assert_allclose(geo.so3_log(R.T @ Rp) / eps, E[:, j], atol=1e-6)


def test_jacobians_match_geometry() -> None:
    for phi in _rotvecs(4, 10)[:-2]:
        np.testing.assert_allclose(k.so3_jr(phi), geo.so3_right_jacobian(phi), atol=1e-10)
        np.testing.assert_allclose(k.so3_jl_inv(phi), geo.so3_left_jacobian_inverse(phi), atol=1e-9)


@pytest.mark.parametrize("a", [0.0, 1.0, -np.pi, np.pi, 7.0, -7.0, 1e-12])
def test_wrap_matches_geometry(a: float) -> None:
    assert k.wrap(a) == pytest.approx(geo.wrap_angle(a), abs=1e-15)
    assert -np.pi <= k.wrap(a) < np.pi
