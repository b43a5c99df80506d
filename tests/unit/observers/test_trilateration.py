"""Tests of vind.observers.trilateration with known answers and a Monte Carlo check."""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import GeometryError
from vind.geometry.checks import FloatArray
from vind.observers import (
    RangeModel,
    TrilaterationStatus,
    trilaterate,
    trilaterate_linear,
)

BEACONS_2D = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 8.0], [0.0, 8.0]])
BEACONS_3D = np.array(
    [[0.0, 0.0, 0.0], [10.0, 0.0, 2.5], [10.0, 8.0, 0.3], [0.0, 8.0, 3.0], [5.0, 4.0, 4.0]]
)


def exact_ranges(beacons: FloatArray, p: FloatArray) -> FloatArray:
    out: FloatArray = np.linalg.norm(beacons - p, axis=1)
    return out


@pytest.mark.parametrize(
    ("beacons", "p"),
    [
        (BEACONS_2D, np.array([3.0, 5.0])),
        (BEACONS_2D[:3], np.array([7.5, 1.0])),
        (BEACONS_3D, np.array([4.0, 3.0, 1.2])),
        (BEACONS_3D[:4], np.array([6.0, 2.0, 1.0])),
    ],
)
def test_noise_free_exact(beacons: FloatArray, p: FloatArray) -> None:
    z = exact_ranges(beacons, p)
    np.testing.assert_allclose(trilaterate_linear(beacons, z), p, atol=1e-9)
    res = trilaterate(beacons, z, 0.05)
    assert res.status is TrilaterationStatus.OK and res.ok
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)
    np.testing.assert_allclose(res.residuals_m, 0.0, atol=1e-9)
    assert res.gdop < 5.0
    P = res.covariance_m2
    np.testing.assert_allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


def test_gauss_newton_from_a_bad_guess() -> None:
    p = np.array([3.0, 5.0])
    res = trilaterate(BEACONS_2D, exact_ranges(BEACONS_2D, p), initial_guess_m=[40.0, -30.0])
    assert res.ok
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)


def test_covariance_matches_monte_carlo() -> None:
    rng = np.random.default_rng(41)
    p = np.array([4.0, 3.0, 1.2])
    sigma = np.array([0.05, 0.05, 0.1, 0.1, 0.2])
    z0 = exact_ranges(BEACONS_3D, p)
    est, covs = [], []
    for _ in range(1000):
        res = trilaterate(
            BEACONS_3D, z0 + rng.normal(size=5) * sigma, sigma, covariance_scaling="formal"
        )
        assert res.ok
        est.append(res.position_m)
        covs.append(res.covariance_m2)
    err = np.array(est) - p
    P = np.mean(covs, axis=0)
    np.testing.assert_allclose(np.cov(err.T), P, rtol=0.15, atol=1e-4)
    nees = np.einsum("ni,ij,nj->n", err, np.linalg.inv(P), err)
    assert float(np.mean(nees)) == pytest.approx(3.0, rel=0.1)


def test_covariance_scaling_options() -> None:
    rng = np.random.default_rng(42)
    p = np.array([3.0, 5.0])
    z = exact_ranges(BEACONS_2D, p) + rng.normal(scale=0.3, size=4)  # noisier than claimed
    formal = trilaterate(BEACONS_2D, z, 0.05, covariance_scaling="formal")
    resid = trilaterate(BEACONS_2D, z, 0.05, covariance_scaling="residual")
    inflate = trilaterate(BEACONS_2D, z, 0.05)
    assert formal.sigma2_hat > 1.0
    np.testing.assert_allclose(resid.covariance_m2, formal.covariance_m2 * formal.sigma2_hat)
    np.testing.assert_allclose(inflate.covariance_m2, resid.covariance_m2)
    quiet = trilaterate(BEACONS_2D, exact_ranges(BEACONS_2D, p), 0.05)
    np.testing.assert_allclose(
        quiet.covariance_m2,
        trilaterate(
            BEACONS_2D, exact_ranges(BEACONS_2D, p), 0.05, covariance_scaling="formal"
        ).covariance_m2,
    )


def test_range_bias_and_scale_are_corrected() -> None:
    p = np.array([4.0, 3.0, 1.2])
    model = RangeModel(bias_m=0.35, scale=1.02)
    z = 1.02 * exact_ranges(BEACONS_3D, p) + 0.35
    assert not np.allclose(trilaterate(BEACONS_3D, z).position_m, p, atol=1e-3)
    res = trilaterate(BEACONS_3D, z, range_model=model)
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)
    per_beacon = RangeModel(bias_m=(0.1, 0.2, 0.3, 0.4, 0.5))
    z = exact_ranges(BEACONS_3D, p) + np.array(per_beacon.bias_m)
    np.testing.assert_allclose(
        trilaterate(BEACONS_3D, z, range_model=per_beacon).position_m, p, atol=1e-9
    )


def test_coplanar_beacons_need_height_or_guess() -> None:
    beacons = np.column_stack([BEACONS_2D, np.full(4, 2.5)])  # anchors all at 2.5 m
    p = np.array([3.0, 5.0, 0.8])
    z = exact_ranges(beacons, p)
    res = trilaterate(beacons, z)
    assert res.status is TrilaterationStatus.DEGENERATE_GEOMETRY and not res.ok
    res = trilaterate(beacons, z, known_z_m=0.8)
    assert res.ok
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)
    assert res.covariance_m2[2, 2] == 0.0
    res = trilaterate(beacons[:3], z[:3], known_z_m=0.8)  # 3 ranges suffice with the height
    assert res.ok
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)
    res = trilaterate(beacons, z, initial_guess_m=[5.0, 5.0, 0.0])  # below the anchors
    assert res.ok
    np.testing.assert_allclose(res.position_m, p, atol=1e-8)


def test_degenerate_geometry_is_flagged() -> None:
    collinear = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [15.0, 0.0]])
    z = exact_ranges(collinear, np.array([4.0, 3.0]))
    res = trilaterate(collinear, z)
    assert res.status is TrilaterationStatus.DEGENERATE_GEOMETRY
    # far outside a small array: the fix is honest about its GDOP
    p = np.array([400.0, 300.0])
    res = trilaterate(BEACONS_2D, exact_ranges(BEACONS_2D, p), initial_guess_m=[390.0, 310.0])
    assert res.gdop > 10.0
    assert res.status is TrilaterationStatus.DEGENERATE_GEOMETRY
    assert trilaterate(
        BEACONS_2D, exact_ranges(BEACONS_2D, p), max_gdop=1e6, initial_guess_m=[390.0, 310.0]
    ).ok


def test_dropouts_and_too_few_ranges() -> None:
    p = np.array([3.0, 5.0])
    z = exact_ranges(BEACONS_2D, p)
    z[1] = np.nan
    res = trilaterate(BEACONS_2D, z)
    assert res.ok
    assert np.isnan(res.residuals_m[1]) and not res.used[1]
    np.testing.assert_allclose(res.position_m, p, atol=1e-9)
    z[2] = np.nan
    res = trilaterate(BEACONS_2D, z)
    assert res.status is TrilaterationStatus.TOO_FEW_RANGES
    assert np.all(np.isnan(res.position_m))


def test_errors() -> None:
    z = np.ones(4)
    with pytest.raises(
        GeometryError, match=r"beacons_m: expected shape \(N, 2\) or \(N, 3\), got \(4, 4\)"
    ):
        trilaterate(np.zeros((4, 4)), z)
    with pytest.raises(
        GeometryError, match=r"ranges_m: expected shape \(4,\) like beacons_m, got \(3,\)"
    ):
        trilaterate(BEACONS_2D, z[:3])
    with pytest.raises(GeometryError, match=r"sigma_m: expected positive standard deviations"):
        trilaterate(BEACONS_2D, z, 0.0)
    with pytest.raises(GeometryError, match=r"known_z_m: expected 3D beacons"):
        trilaterate(BEACONS_2D, z, known_z_m=1.0)
    with pytest.raises(GeometryError, match=r"RangeModel.scale: expected positive numbers"):
        RangeModel(scale=0.0)
    with pytest.raises(GeometryError, match=r"initial_guess_m: expected shape \(2,\), got \(3,\)"):
        trilaterate(BEACONS_2D, z + 5.0, initial_guess_m=[0.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match=r"beacons_m: expected finite values"):
        trilaterate(np.full((4, 2), np.nan), z)
