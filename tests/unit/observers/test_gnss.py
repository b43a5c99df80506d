"""Tests of vind.observers.gnss against known points and by round trips.

Reference ECEF values computed with PROJ 9.5.1 (pyproj 3.7.2, EPSG:4979 → EPSG:4978).
"""

from __future__ import annotations

import numpy as np
import pytest

from vind.errors import GeometryError
from vind.observers import (
    WGS84_A_M,
    WGS84_B_M,
    EnuDatum,
    covariance_ecef_from_enu,
    covariance_enu_from_ecef,
    covariance_enu_from_local_enu,
    ecef_from_enu,
    ecef_from_geodetic,
    enu_from_ecef,
    enu_from_geodetic,
    geodetic_from_ecef,
    geodetic_from_enu,
    rotation_enu_from_ecef,
)

# (lat_deg, lon_deg, alt_m, ECEF from PROJ)
PROJ_POINTS = [
    (52.5125, 13.327, 60.0, (3785148.9670384466, 896654.8934317058, 5037758.837565287)),
    (-33.8568, 151.2153, 5.0, (-4646972.276464276, 2553078.91952707, -3533269.9130859342)),
    (89.9, 45.0, 1000.0, (7899.18707909042, 7899.1870790904195, 6357742.565586227)),
    (0.0, 0.0, 0.0, (6378137.0, 0.0, 0.0)),
    (40.4433, -79.9436, 300.0, (848841.8941632436, -4786465.029506136, 4115764.823756)),
    (-89.5, -120.0, 20000.0, (-28010.398664678174, -48515.43362748205, -6376507.875884442)),
    (27.9881, 86.925, 8848.86, (302769.9342694975, 5636026.225470084, 2979493.4909365736)),
]


@pytest.mark.parametrize(("lat", "lon", "alt", "xyz"), PROJ_POINTS)
def test_known_points(lat: float, lon: float, alt: float, xyz: tuple[float, float, float]) -> None:
    np.testing.assert_allclose(ecef_from_geodetic(lat, lon, alt), xyz, rtol=0.0, atol=1e-6)
    lat_out, lon_out, alt_out = geodetic_from_ecef(xyz)
    assert float(lat_out) == pytest.approx(lat, abs=1e-11)
    assert float(lon_out) == pytest.approx(lon, abs=1e-11)
    assert float(alt_out) == pytest.approx(alt, abs=1e-6)


def test_axes_and_poles() -> None:
    np.testing.assert_allclose(ecef_from_geodetic(0.0, 90.0, 0.0), [0.0, WGS84_A_M, 0.0], atol=1e-9)
    np.testing.assert_allclose(ecef_from_geodetic(90.0, 0.0, 0.0), [0.0, 0.0, WGS84_B_M], atol=1e-9)
    lat, _, alt = geodetic_from_ecef([0.0, 0.0, -WGS84_B_M - 10.0])
    assert float(lat) == -90.0
    assert float(alt) == pytest.approx(10.0, abs=1e-8)


def test_round_trip_below_a_micrometre() -> None:
    rng = np.random.default_rng(31)
    n = 20000
    lat = rng.uniform(-90.0, 90.0, n)
    lon = rng.uniform(-180.0, 180.0, n)
    alt = rng.uniform(-1000.0, 1_000_000.0, n)
    xyz = ecef_from_geodetic(lat, lon, alt)
    lat2, lon2, alt2 = geodetic_from_ecef(xyz)
    np.testing.assert_allclose(ecef_from_geodetic(lat2, lon2, alt2), xyz, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(alt2, alt, rtol=0.0, atol=1e-6)


def test_enu_about_a_datum() -> None:
    datum = EnuDatum(52.5125, 13.327, 60.0)
    np.testing.assert_allclose(
        enu_from_geodetic(52.5125, 13.327, 160.0, datum), [0, 0, 100], atol=1e-8
    )
    # 1e-4 deg of latitude north ≈ 11.1 m north; of longitude ≈ 6.8 m east here
    north = enu_from_geodetic(52.5126, 13.327, 60.0, datum)
    east = enu_from_geodetic(52.5125, 13.3271, 60.0, datum)
    assert north[1] == pytest.approx(11.13, abs=0.01) and abs(north[0]) < 1e-9
    assert east[0] == pytest.approx(6.78, abs=0.01) and abs(east[1]) < 1e-3
    # round trips
    rng = np.random.default_rng(32)
    enu = rng.uniform(-5000.0, 5000.0, size=(1000, 3))
    np.testing.assert_allclose(enu_from_ecef(ecef_from_enu(enu, datum), datum), enu, atol=1e-8)
    lat, lon, alt = geodetic_from_enu(enu, datum)
    np.testing.assert_allclose(enu_from_geodetic(lat, lon, alt, datum), enu, atol=1e-6)
    assert EnuDatum.from_ecef(datum.ecef_m).lat_deg == pytest.approx(52.5125, abs=1e-12)


def test_rotation_and_covariances() -> None:
    R = rotation_enu_from_ecef(0.0, 0.0)
    # at (0°, 0°): east = ECEF y, north = ECEF z, up = ECEF x
    np.testing.assert_allclose(R, [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-15)
    datum = EnuDatum(0.0, 0.0, 0.0)
    P_ecef = np.diag([1.0, 4.0, 9.0])
    P_enu = covariance_enu_from_ecef(P_ecef, datum)
    np.testing.assert_allclose(P_enu, np.diag([4.0, 9.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(covariance_ecef_from_enu(P_enu, datum), P_ecef, atol=1e-12)
    Rs = rotation_enu_from_ecef(np.array([10.0, 50.0]), np.array([-20.0, 120.0]))
    np.testing.assert_allclose(
        Rs @ np.swapaxes(Rs, -1, -2), np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.det(Rs), 1.0, atol=1e-15)
    # a fix's local-ENU covariance seen from a far datum: same at the datum, rotated elsewhere
    P_local = np.diag([1.0, 2.0, 3.0])
    here = EnuDatum(45.0, 7.0, 0.0)
    np.testing.assert_allclose(
        covariance_enu_from_local_enu(P_local, 45.0, 7.0, here), P_local, atol=1e-12
    )
    far = covariance_enu_from_local_enu(P_local, 45.0, 97.0, here)
    np.testing.assert_allclose(np.trace(far), 6.0, atol=1e-12)
    assert not np.allclose(far, P_local)


def test_errors() -> None:
    with pytest.raises(GeometryError, match=r"lat_deg: expected a latitude in \[-90, 90\]"):
        ecef_from_geodetic(91.0, 0.0, 0.0)
    with pytest.raises(GeometryError, match=r"farther than 50 km from the Earth's centre"):
        geodetic_from_ecef([1000.0, 0.0, 0.0])
    with pytest.raises(GeometryError, match=r"EnuDatum.lat_deg: expected \[-90, 90\], got 100"):
        EnuDatum(100.0, 0.0)
    with pytest.raises(GeometryError, match=r"EnuDatum.alt_m: expected a finite number"):
        EnuDatum(0.0, 0.0, float("nan"))
    with pytest.raises(GeometryError, match=r"P_ecef_m2: expected a symmetric covariance"):
        covariance_enu_from_ecef(
            np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), EnuDatum(0.0, 0.0)
        )
    with pytest.raises(GeometryError, match=r"ecef_m: expected shape \(\.\.\., 3\)"):
        geodetic_from_ecef([1.0, 2.0])
