"""Every measurement model's analytic Jacobian against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from vind.calibration.bspline import UniformGrid
from vind.calibration.models import ModelInput, evaluate_model
from vind.calibration.series import Modality
from vind.calibration.trajectory import SplineTrajectory
from vind.geometry import so3_exp

# the compiled kernels compile once per machine: keep these tests on one xdist worker
pytestmark = pytest.mark.xdist_group("calibration")

FloatArray = np.ndarray


def _random_trajectory(rng: np.random.Generator, order: int) -> SplineTrajectory:
    grid = UniformGrid(0.0, 0.1, 40, order)
    n = grid.n_control
    R = so3_exp(np.cumsum(rng.normal(0.0, 0.25, (n, 3)), axis=0))
    p = np.cumsum(rng.normal(0.0, 0.2, (n, 3)), axis=0)
    return SplineTrajectory(grid, R, p)


def _input(modality: Modality, rng: np.random.Generator, n: int) -> ModelInput:
    if modality is Modality.POSE3D:
        return ModelInput(modality, rng.normal(size=(n, 3)), so3_exp(rng.normal(0, 0.5, (n, 3))))
    return ModelInput(modality, rng.normal(size=(n, modality.dim)))


CASES = [(m, False) for m in Modality] + [(Modality.POSE3D, True), (Modality.POSITION, True)]


@pytest.mark.parametrize("order", [3, 4, 5])
@pytest.mark.parametrize(("modality", "own_world"), CASES)
def test_model_jacobians_match_finite_differences(
    modality: Modality, own_world: bool, order: int
) -> None:
    rng = np.random.default_rng(7)
    traj = _random_trajectory(rng, order)
    # one sample in every order-th segment: their control points are disjoint, so one
    # perturbation of "control point m of each sample" perturbs every sample independently
    segs = np.arange(0, 40, order)
    n = segs.size
    t = 0.1 * (segs + rng.uniform(0.05, 0.95, n))
    inp = _input(modality, rng, n)
    R_e = so3_exp(rng.normal(0, 0.7, 3))
    t_e = rng.normal(0, 0.3, 3)
    bsize = {Modality.GYRO: 3, Modality.ACCEL: 3, Modality.TWIST: 6}.get(modality, 0)
    bias = rng.normal(0, 0.1, bsize) if bsize else None
    R_g = so3_exp(rng.normal(0, 0.3, 3))
    g = 9.81
    world = (so3_exp(rng.normal(0, 0.8, 3)), rng.normal(0, 1.0, 3)) if own_world else None

    def res(
        traj: SplineTrajectory = traj,
        t: FloatArray = t,
        R_e: FloatArray = R_e,
        t_e: FloatArray = t_e,
        bias: FloatArray | None = bias,
        R_g: FloatArray = R_g,
        world: tuple[FloatArray, FloatArray] | None = world,
    ) -> FloatArray:
        return evaluate_model(inp, traj, t, R_e, t_e, bias, R_g, g, jac=False, world=world).r

    lin = evaluate_model(inp, traj, t, R_e, t_e, bias, R_g, g, jac=True, world=world)
    assert lin.J_spline is not None
    np.testing.assert_allclose(lin.r, res(), atol=1e-12)
    h = 1e-6

    # spline: perturb each of the k control points of each sample's segment
    k = order
    J_num = np.zeros_like(lin.J_spline)
    for m in range(k):
        for c in range(6):
            for sign in (1.0, -1.0):
                d = np.zeros((traj.grid.n_control, 6))
                d[lin.seg + m, c] = sign * h
                J_num[:, :, 6 * m + c] += sign * res(traj=traj.retract(d.ravel())) / (2 * h)
    np.testing.assert_allclose(lin.J_spline, J_num, rtol=1e-5, atol=1e-6)

    def check(J: FloatArray | None, f: object, size: int) -> None:
        assert J is not None
        num = np.zeros_like(J)
        for c in range(size):
            e = np.zeros(size)
            e[c] = h
            num[:, :, c] = (f(e) - f(-e)) / (2 * h)  # type: ignore[operator]
        np.testing.assert_allclose(J, num, rtol=1e-5, atol=1e-6)

    if modality is not Modality.POSITION:
        check(lin.J_rot, lambda e: res(R_e=R_e @ so3_exp(e)), 3)
    if modality is not Modality.GYRO:
        check(lin.J_trans, lambda e: res(t_e=t_e + e), 3)
    else:
        assert lin.J_trans is None
    check(lin.J_offset, lambda e: res(t=t + e[0]), 1)
    if bias is not None:
        check(lin.J_bias, lambda e: res(bias=bias + e), bsize)
    if world is not None:
        R_a, t_a = world
        check(lin.J_world_rot, lambda e: res(world=(R_a @ so3_exp(e), t_a)), 3)
        check(lin.J_world_trans, lambda e: res(world=(R_a, t_a + e)), 3)
    else:
        assert lin.J_world_rot is None and lin.J_world_trans is None
    if modality is Modality.ACCEL:
        check(lin.J_gravity, lambda e: res(R_g=R_g @ so3_exp(np.array([e[0], e[1], 0.0]))), 2)
    else:
        assert lin.J_gravity is None
