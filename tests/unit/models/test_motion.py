"""Motion models: Jacobians against finite differences, noise, layouts, registry, behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from vind import geometry as geo
from vind.errors import EstimationError
from vind.models import (
    MOTION_MODEL_REGISTRY,
    Augmented,
    Cv2D,
    Imu3D,
    LinearMotionModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    Unicycle2D,
    motion_model_from_name,
)
from vind.models import kernels as _k

FloatArray = NDArray[np.float64]


def _random_state(model: MotionModel, rng: np.random.Generator) -> FloatArray:
    x = model.initial_state()
    dx = rng.normal(scale=0.5, size=model.dim_dx)
    if isinstance(model, Omni3D):
        dx[4] = rng.uniform(-1.0, 1.0)  # stay away from pitch = ±90°
    return model.boxplus(x, dx)


def _random_input(model: MotionModel, rng: np.random.Generator) -> FloatArray | None:
    if model.dim_u == 0:
        return None
    u = rng.normal(size=model.dim_u)
    if isinstance(model, Imu3D):
        u[2] += 9.8
    return u


def fd_jacobian(model: MotionModel, x: FloatArray, u: FloatArray | None, dt: float) -> FloatArray:
    """Central differences of δx ↦ f(x ⊞ δx) ⊟ f(x)."""
    f0 = model.f(x, u, dt)
    n = model.dim_dx
    J = np.zeros((n, n))
    eps = 1e-6
    for j in range(n):
        e = np.zeros(n)
        e[j] = eps
        fp = model.boxminus(model.f(model.boxplus(x, e), u, dt), f0)
        fm = model.boxminus(model.f(model.boxplus(x, -e), u, dt), f0)
        J[:, j] = (fp - fm) / (2 * eps)
    return J


BASES = [PlanarImu(), Imu3D(), Omni3D(), Omni3D(two_d=True), Cv2D(), Unicycle2D()]
_CAL = ("radio.range_scale", "radio.range_bias_m")
AUGMENTED = [Augmented(m, _CAL, [2e-3, 3e-2], [1.0, 0.0]) for m in BASES]
MODELS = BASES + AUGMENTED


def _id(m: MotionModel) -> str:
    two_d = "_2d" if getattr(m, "two_d", False) else ""
    return f"{'augmented_' if isinstance(m, Augmented) else ''}{m.name}{two_d}"


@pytest.mark.parametrize("model", MODELS, ids=_id)
def test_jacobian_matches_finite_differences(model: MotionModel) -> None:
    rng = np.random.default_rng(10)
    for _ in range(5):
        x = _random_state(model, rng)
        u = _random_input(model, rng)
        for dt in (0.01, 0.3):
            F = model.F(x, u, dt)
            np.testing.assert_allclose(F, fd_jacobian(model, x, u, dt), atol=2e-6, rtol=1e-5)


@pytest.mark.parametrize("model", MODELS, ids=_id)
def test_layout_and_noise(model: MotionModel) -> None:
    assert model.dim_x == len(model.state_names)
    assert model.dim_dx == len(model.error_names)
    for i in model.angle_indices:
        assert model.state_names[i] in {"yaw", "roll", "pitch"}
    rng = np.random.default_rng(11)
    x = _random_state(model, rng)
    Q = model.Q(x, _random_input(model, rng), 0.1)
    assert Q.shape == (model.dim_dx, model.dim_dx)
    np.testing.assert_allclose(Q, Q.T)
    assert np.linalg.eigvalsh(Q).min() > 0.0


@pytest.mark.parametrize("model", MODELS, ids=_id)
def test_boxplus_boxminus_round_trip(model: MotionModel) -> None:
    rng = np.random.default_rng(12)
    for _ in range(10):
        x = _random_state(model, rng)
        dx = rng.normal(scale=0.3, size=model.dim_dx)
        np.testing.assert_allclose(model.boxminus(model.boxplus(x, dx), x), dx, atol=1e-12)


def test_planar_imu_equations() -> None:
    m = PlanarImu()
    # heading 90°, body accel 1 m/s² forward, no rotation: world acceleration along +y
    x = np.array([1.0, 2.0, 0.0, 0.0, np.pi / 2, 0.0, 0.0, 0.0])
    xn = m.f(x, [1.0, 0.0, 0.0], 0.5)
    np.testing.assert_allclose(xn[:5], [1.0, 2.0 + 0.5 * 0.25, 0.0, 0.5, np.pi / 2], atol=1e-12)
    # biases are removed and the heading integrates ω_z − b_r
    x[5:8] = [1.0, 0.0, 0.1]
    xn = m.f(x, [1.0, 0.0, 0.3], 1.0)
    np.testing.assert_allclose(xn[2:5], [0.0, 0.0, np.pi / 2 + 0.2], atol=1e-12)
    np.testing.assert_allclose(m.Q(x, [0, 0, 0], 0.2), 0.2 * 1e-2 * np.eye(8))


def test_imu3d_at_rest_stays_put_and_rotates() -> None:
    m = Imu3D(gravity_m_s2=9.81)
    x = m.initial_state()
    q = geo.quat_from_euler_zyx(0.3, 0.2, -0.1)
    x[6:10] = q
    # at rest the accelerometer reads the specific force −R(q)ᵀ g_w
    f_body = geo.matrix_from_quat(q).T @ np.array([0.0, 0.0, 9.81])
    xn = m.f(x, np.concatenate([f_body, np.zeros(3)]), 1.0)
    np.testing.assert_allclose(xn, x, atol=1e-12)
    # a constant body rate integrates to q ⊗ Exp(ω dt)
    w = np.array([0.1, -0.2, 0.3])
    xn = m.f(x, np.concatenate([f_body, w]), 2.0)
    np.testing.assert_allclose(
        xn[6:10], geo.quat_multiply(q, geo.quat_from_rotvec(2.0 * w)), atol=1e-12
    )


def test_imu3d_noise_from_densities() -> None:
    m = Imu3D(
        accel_noise_density=0.1,
        gyro_noise_density=0.01,
        accel_bias_random_walk=1e-3,
        gyro_bias_random_walk=1e-4,
    )
    Q = m.Q(m.initial_state(), np.zeros(6), 0.5)
    assert Q[3, 3] == pytest.approx(0.01 * 0.5)
    assert Q[0, 0] == pytest.approx(0.01 * 0.5**3 / 3)
    assert Q[0, 3] == pytest.approx(0.01 * 0.5**2 / 2)
    assert Q[6, 6] == pytest.approx(1e-4 * 0.5)
    assert Q[9, 9] == pytest.approx(1e-6 * 0.5)
    assert Q[12, 12] == pytest.approx(1e-8 * 0.5)


def test_omni3d_matches_robot_localization_transfer_function() -> None:
    m = Omni3D()
    x = np.zeros(15)
    x[3:6] = [0.1, -0.2, 0.7]
    x[6:9] = [1.0, 0.2, -0.1]
    x[9:12] = [0.05, 0.02, 0.3]
    x[12:15] = [0.3, 0.1, 0.0]
    dt = 0.1
    R = geo.matrix_from_euler_zyx(0.7, -0.2, 0.1)
    xn = m.f(x, None, dt)
    np.testing.assert_allclose(xn[0:3], R @ (x[6:9] * dt + 0.5 * dt * dt * x[12:15]), atol=1e-14)
    np.testing.assert_allclose(xn[6:9], x[6:9] + x[12:15] * dt, atol=1e-14)
    # Euler rates from body rates (robot_localization's transfer function rows)
    cr, sr, cp, tp = np.cos(0.1), np.sin(0.1), np.cos(-0.2), np.tan(-0.2)
    wr, wp, wy = x[9:12]
    np.testing.assert_allclose(
        xn[3:6] - x[3:6],
        dt
        * np.array([wr + sr * tp * wp + cr * tp * wy, cr * wp - sr * wy, (sr * wp + cr * wy) / cp]),
        atol=1e-14,
    )


def test_omni3d_two_d_holds_3d_states_at_zero() -> None:
    m = Omni3D(two_d=True)
    x = np.arange(15, dtype=float) * 0.1
    xn = m.f(x, None, 0.1)
    for i in (2, 3, 4, 8, 9, 10, 14):
        assert xn[i] == 0.0
    F = m.F(x, None, 0.1)
    assert not F[[2, 3, 4, 8, 9, 10, 14]].any()
    Q = m.Q(x, None, 0.1)
    assert Q[2, 2] == pytest.approx(1e-9)


def test_unicycle_and_cv2d_straight_line() -> None:
    xn = Unicycle2D().f([0.0, 0.0, np.pi / 2, 2.0, 0.0], None, 0.5)
    np.testing.assert_allclose(xn, [0.0, 1.0, np.pi / 2, 2.0, 0.0], atol=1e-12)
    xn = Cv2D().f([0.0, 0.0, np.pi / 2, 2.0, 1.0, 0.0], None, 0.5)
    np.testing.assert_allclose(xn, [-0.5, 1.0, np.pi / 2, 2.0, 1.0, 0.0], atol=1e-12)


def test_angles_wrap() -> None:
    xn = Cv2D().f([0.0, 0.0, 3.1, 0.0, 0.0, 1.0], None, 0.1)
    assert xn[2] == pytest.approx(3.2 - 2 * np.pi)


def test_linear_model() -> None:
    F = np.array([[1.0, 0.1], [0.0, 1.0]])
    m = LinearMotionModel(F, Q=np.eye(2) * 0.01, B=[[0.005], [0.1]])
    np.testing.assert_allclose(
        m.f([1.0, 2.0], [3.0], 0.1), F @ [1.0, 2.0] + np.array([0.005, 0.1]) * 3.0
    )
    np.testing.assert_allclose(m.F([1.0, 2.0], [3.0], 0.1), F)
    np.testing.assert_allclose(m.Q([1.0, 2.0], [3.0], 123.0), np.eye(2) * 0.01)


def test_registry() -> None:
    builtin = {"planar_imu", "imu3d", "omni3d", "cv2d", "unicycle2d", "linear"}
    assert set(MOTION_MODEL_REGISTRY.names()) >= builtin
    m = motion_model_from_name("omni3d", two_d=True)
    assert isinstance(m, Omni3D) and m.two_d
    assert motion_model_from_name("planar_imu").state_names[4] == "yaw"
    with pytest.raises(EstimationError, match="unknown motion model 'nope'; expected one of"):
        motion_model_from_name("nope")
    with pytest.raises(EstimationError, match="motion model 'cv2d'"):
        motion_model_from_name("cv2d", bogus=1)


def test_errors_name_the_problem() -> None:
    with pytest.raises(EstimationError, match=r"planar_imu.Qc: expected 8 diagonal values, got 3"):
        PlanarImu(Qc=[1.0, 2.0, 3.0])
    with pytest.raises(
        EstimationError, match=r"planar_imu: expected u with 3 entries \[a_x, a_y, omega_z\], got 2"
    ):
        PlanarImu().f(np.zeros(8), [1.0, 2.0], 0.1)
    with pytest.raises(EstimationError, match="needs an input"):
        Imu3D().f(Imu3D().initial_state(), None, 0.1)
    with pytest.raises(EstimationError, match="no state named 'v'"):
        Cv2D().index("v")
    with pytest.raises(EstimationError, match="positive semi-definite"):
        Cv2D(Qc=-np.eye(6))


def test_body_kinematics() -> None:
    m = Cv2D()
    p, R, vb, wb, ab, J = m.body_kinematics([1.0, 2.0, np.pi / 2, 0.5, 0.1, 0.3])
    np.testing.assert_allclose(p, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(R, geo.matrix_from_euler_zyx(np.pi / 2, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(vb, [0.5, 0.1, 0.0])
    np.testing.assert_allclose(wb, [0.0, 0.0, 0.3])
    np.testing.assert_allclose(ab, 0.0)
    assert J.shape == (15, 6) and J[5, 2] == 1.0


@pytest.mark.parametrize(
    "aug",
    [*AUGMENTED, Augmented(LinearMotionModel(np.eye(2) * 0.9, np.eye(2) * 0.1), ("c",), [0.5])],
    ids=_id,
)
def test_augmented_model_is_the_base_plus_random_walks(aug: Augmented) -> None:
    """f, F, Q, ⊞, ⊟ and the kinematics of the augmented model against the base's, bit for bit
    on the head; the tail is a random walk (x' = x, F = I, Q = σ² dt)."""
    base = aug.base
    nb, nbd, k = base.dim_x, base.dim_dx, len(aug.extra_names)
    assert aug.state_names == base.state_names + aug.extra_names
    assert aug.error_names == base.error_names + aug.extra_names
    assert aug.kernel_id == base.kernel_id + _k.MOTION_AUGMENTED
    assert (aug.input_names, aug.kinematics, aug.angle_indices) == (
        base.input_names, base.kinematics, base.angle_indices,
    )  # fmt: skip
    assert aug.two_d == getattr(base, "two_d", False)
    x0 = aug.initial_state()
    assert np.array_equal(x0[:nb], base.initial_state())
    np.testing.assert_array_equal(x0[nb:], aug.extra_initial)
    rng = np.random.default_rng(5)
    for _ in range(4):
        x = _random_state(aug, rng)
        u = _random_input(aug, rng)
        dt = 0.05
        xn, F, Q = aug.transition(x, u, dt)
        xb, Fb, Qb = base.transition(x[:nb], u, dt)
        assert np.array_equal(xn[:nb], xb) and np.array_equal(xn[nb:], x[nb:])
        assert np.array_equal(F[:nbd, :nbd], Fb)
        assert np.array_equal(F[nbd:, nbd:], np.eye(k))
        assert not F[:nbd, nbd:].any() and not F[nbd:, :nbd].any()
        assert np.array_equal(Q[:nbd, :nbd], Qb)
        np.testing.assert_array_equal(np.diag(Q)[nbd:], aug.random_walk**2 * dt)
        assert not Q[:nbd, nbd:].any() and np.count_nonzero(Q[nbd:, nbd:]) <= k
        dx = rng.normal(scale=0.3, size=aug.dim_dx)
        xp = aug.boxplus(x, dx)
        assert np.array_equal(xp[:nb], base.boxplus(x[:nb], dx[:nbd]))
        assert np.array_equal(xp[nb:], x[nb:] + dx[nbd:])
        d = aug.boxminus(xp, x)
        assert np.array_equal(d[:nbd], base.boxminus(xp[:nb], x[:nb]))
        assert np.array_equal(d[nbd:], xp[nb:] - x[nb:])
        if isinstance(base, LinearMotionModel):
            continue
        ka = aug.body_kinematics(x)
        kb = base.body_kinematics(x[:nb])
        for a, b in zip(ka[:5], kb[:5], strict=True):
            assert np.array_equal(a, b)
        assert ka[5].shape == (_k.K_SIZE, aug.dim_dx)
        assert np.array_equal(ka[5][:, :nbd], kb[5]) and not ka[5][:, nbd:].any()


def test_augmented_errors() -> None:
    cv = Cv2D()
    with pytest.raises(EstimationError, match="repeated"):
        Augmented(cv, ("x",), [0.1])
    with pytest.raises(EstimationError, match="repeated"):
        Augmented(cv, ("c", "c"), [0.1, 0.1])
    with pytest.raises(EstimationError, match="at least one"):
        Augmented(cv, (), [])
    with pytest.raises(EstimationError, match="densities ≥ 0"):
        Augmented(cv, ("c",), [-1.0])
    with pytest.raises(EstimationError, match="expected 2 values"):
        Augmented(cv, ("c", "d"), [0.1])
    with pytest.raises(EstimationError, match="already augmented"):
        Augmented(Augmented(cv, ("c",), [0.1]), ("d",), [0.1])
    aug = Augmented(cv, ("c", "d"), [0.1, 0.2])
    assert aug.extra_index("d") == (7, 7)
    with pytest.raises(EstimationError, match="no extra state 'e'"):
        aug.extra_index("e")


def test_error_state_reset_of_the_quaternion_model() -> None:
    """P ← G P Gᵀ, G = I − ½[δθ̂×] on imu3d's orientation block (also augmented); other models'
    covariances are returned untouched (the same object)."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(15, 15))
    P = A @ A.T + np.eye(15)
    dx = rng.normal(scale=0.05, size=15)
    G = np.eye(15)
    G[6:9, 6:9] -= 0.5 * geo.skew(dx[6:9])
    expected = G @ P @ G.T
    got = _k.reset_covariance(Imu3D().kernel_id, dx, P)
    np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-13)
    assert np.array_equal(got, got.T)
    aug = Augmented(Imu3D(), ["c"], [0.0])
    P16 = np.eye(16)
    P16[:15, :15] = P
    dx16 = np.append(dx, 0.3)
    got16 = _k.reset_covariance(aug.kernel_id, dx16, P16)
    np.testing.assert_allclose(got16[:15, :15], expected, rtol=1e-13, atol=1e-13)
    assert got16[15, 15] == 1.0 and not np.any(got16[15, :15])
    for model in (PlanarImu(), Omni3D(), Cv2D()):
        Pm = np.eye(model.dim_dx)
        assert _k.reset_covariance(model.kernel_id, np.ones(model.dim_dx), Pm) is Pm
