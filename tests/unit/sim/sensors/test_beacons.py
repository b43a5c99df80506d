"""The ultrasound beacon model and its trilateration."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from vind.errors import ConfigError
from vind.msg import MessageKind, to_proto, validate_proto
from vind.observers.trilateration import trilaterate as observers_trilaterate
from vind.sim import (
    LAB_RECEIVERS_M,
    Mounting,
    UltrasoundBeacons,
    hexamite_hx19r,
    pioneer_lab_path,
    trilaterate_batch,
)

B = np.array(LAB_RECEIVERS_M)


def _ranges(p: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(np.atleast_2d(p)[:, None, :] - B[None], axis=-1))


def test_exact_ranges_give_the_exact_position_in_2d_and_3d() -> None:
    rng = np.random.default_rng(0)
    p = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-2, 2, 50), np.full(50, 0.45)])
    r2 = trilaterate_batch(_ranges(p), B, range_sigma_m=0.01, height_m=0.45)
    assert r2.ok.all() and r2.covariance.shape == (50, 2, 2)
    np.testing.assert_allclose(r2.position_m, p, atol=1e-9)
    r3 = trilaterate_batch(_ranges(p), B, range_sigma_m=0.01)
    assert r3.ok.all() and r3.covariance.shape == (50, 3, 3)
    np.testing.assert_allclose(r3.position_m, p, atol=1e-8)


def test_noisy_ranges_recover_the_position_within_centimetres() -> None:
    rng = np.random.default_rng(1)
    n = 2000
    p = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), np.full(n, 0.45)])
    r = trilaterate_batch(
        _ranges(p) + rng.normal(0, 0.015, (n, 4)), B, range_sigma_m=0.015, height_m=0.45
    )
    err = np.linalg.norm(r.position_m[:, :2] - p[:, :2], axis=1)
    assert r.ok.mean() > 0.99
    assert np.median(err[r.ok]) < 0.02 and np.percentile(err[r.ok], 95) < 0.04
    # the reported covariance is consistent: mean NEES ≈ 2 for two coordinates
    e = (r.position_m[:, :2] - p[:, :2])[r.ok]
    nees = np.einsum("ni,nij,nj->n", e, np.linalg.inv(r.covariance[r.ok]), e)
    assert 1.8 < nees.mean() < 2.2


def test_one_outlier_is_rejected_and_too_few_ranges_fail() -> None:
    p = np.array([[1.0, -0.5, 0.45]])
    rho = _ranges(p)
    rho[0, 2] += 0.5  # a reflection
    r = trilaterate_batch(rho, B, range_sigma_m=0.015, height_m=0.45)
    assert r.ok[0] and not r.used[0, 2] and r.used[0, [0, 1, 3]].all()
    np.testing.assert_allclose(r.position_m[0], p[0], atol=1e-8)
    two = _ranges(p)
    two[0, :2] = np.nan
    assert not trilaterate_batch(two, B, range_sigma_m=0.015, height_m=0.45).ok[0]
    with pytest.raises(ValueError, match=r"expected ranges of shape \(N, 4\)"):
        trilaterate_batch(np.ones((3, 3)), B, range_sigma_m=0.015)


@pytest.mark.parametrize("height_m", [0.45, None], ids=["2d", "3d"])
def test_agrees_with_vind_observers_trilaterate(height_m: float | None) -> None:
    rng = np.random.default_rng(3)
    n = 20
    p = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), np.full(n, 0.45)])
    rho = _ranges(p) + rng.normal(0, 0.015, (n, 4))
    ours = trilaterate_batch(rho, B, range_sigma_m=0.015, height_m=height_m, iterations=20)
    d = 2 if height_m is not None else 3
    for i in range(n):
        # coplanar receivers: in 3D the observer needs a start below them to pick the side
        theirs = observers_trilaterate(
            B,
            rho[i],
            sigma_m=0.015,
            known_z_m=height_m,
            initial_guess_m=None if height_m is not None else (0.0, 0.0, 1.3),
            covariance_scaling="formal",
        )
        assert theirs.ok and ours.ok[i]
        np.testing.assert_allclose(ours.position_m[i], theirs.position_m, atol=1e-7)
        np.testing.assert_allclose(
            ours.covariance[i], theirs.covariance_m2[:d, :d], rtol=1e-5, atol=1e-12
        )


def test_simulated_ranges_statistics() -> None:
    traj = pioneer_lab_path(120.0, 0)
    hx = hexamite_hx19r()
    s = hx.sample(traj, 0.0, 120.0, np.random.default_rng(7))
    true = np.linalg.norm(s.emitter_m[:, None, :] - s.receivers_m[None], axis=-1)
    st = traj.evaluate(s.t_s)
    np.testing.assert_allclose(s.emitter_m, st.point(hx.mounting.t)[0])
    err = s.ranges_m - true
    clean = np.isfinite(err) & ~s.outlier
    assert err[clean].std() == pytest.approx(0.015, rel=0.05)
    assert (err[s.outlier] > 0.1 - 5 * 0.015).all()  # outliers are long (reflections)
    assert s.outlier.mean() == pytest.approx(0.02, abs=0.006)
    assert np.isnan(s.ranges_m).mean() == pytest.approx(0.03, abs=0.008)
    assert len(s) == pytest.approx(1200 * 0.99, abs=15)  # 1 % of samples lost


def test_hexamite_pose2d_messages_locate_the_emitter() -> None:
    traj = pioneer_lab_path(60.0, 2)
    hx = replace(hexamite_hx19r(mounting=Mounting((-0.05, 0.0, 0.45))), trilateration_height_m=0.45)
    s = hx.sample(traj, 0.0, 60.0, np.random.default_rng(0))
    msgs = hx.messages(s)
    assert len(msgs) > 0.95 * len(s)
    assert all(m.kind is MessageKind.POSE2D and m.mask == 0b011 for m in msgs)
    idx = np.searchsorted(s.stamps_ns, [m.stamp_ns for m in msgs])
    xy = np.array([m.values[:2] for m in msgs])
    err = np.linalg.norm(xy - s.emitter_m[idx, :2], axis=1)
    assert np.median(err) < 0.02 and np.percentile(err, 99) < 0.06
    assert np.isnan(msgs[0].values[2]) and msgs[0].covariance[2, 2] == 0.0
    for m in msgs[::25]:
        validate_proto(to_proto(m))


def test_invalid_configuration_is_named() -> None:
    with pytest.raises(ConfigError, match=r"hx\.receivers_m: expected at least 3"):
        UltrasoundBeacons(name="hx", rate_hz=10.0, receivers_m=((0.0, 0.0, 3.0),))
    with pytest.raises(ConfigError, match=r"hx\.outlier_probability: expected \[0, 1\)"):
        UltrasoundBeacons(name="hx", rate_hz=10.0, outlier_probability=1.5)


@pytest.mark.parametrize("beacon_position", [True, False])
def test_raw_ranges_as_range_messages(beacon_position: bool) -> None:
    sensor = hexamite_hx19r()
    samples = sensor.sample(pioneer_lab_path(), 0.0, 5.0, np.random.default_rng(3))
    msgs = sensor.range_messages(samples, beacon_position=beacon_position)
    heard = np.isfinite(samples.ranges_m)
    assert len(msgs) == int(heard.sum()) > 0
    assert all(m.kind is MessageKind.RANGE for m in msgs)
    stamps = [m.stamp_ns for m in msgs]
    assert stamps == sorted(stamps)
    rows, beacon = np.nonzero(heard)
    assert [m.beacon_id for m in msgs] == beacon.tolist()
    np.testing.assert_array_equal(
        [m.range_m for m in msgs], np.maximum(samples.ranges_m[rows, beacon], 0.0)
    )
    assert msgs[0].covariance[0, 0] == sensor.range_sigma_m**2
    first = msgs[0].beacon_world_m
    if beacon_position:
        assert first is not None
        np.testing.assert_array_equal(first, LAB_RECEIVERS_M[msgs[0].beacon_id])
    else:
        assert first is None
    for m in msgs[:20]:
        validate_proto(to_proto(m))  # what travels on the wire is valid
