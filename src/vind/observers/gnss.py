"""WGS-84 geodetic ↔ ECEF ↔ local East-North-Up, with covariances.

Geodetic coordinates are latitude and longitude in degrees (as GNSS receivers, NMEA and ROS
``NavSatFix`` report them) and ellipsoidal height in metres; ECEF and ENU are in metres. All
functions are vectorised over leading dimensions.

- geodetic → ECEF is the exact textbook formula with the prime-vertical radius ``N(φ)``;
- ECEF → geodetic is Vermeille's closed form (J. Geodesy 76, 2002; 85, 2011): exact, no
  iteration, accurate to ~1e-9 m for any point farther than 50 km from the Earth's centre;
- ENU about a datum: ``p_enu = R_enu_ecef (p_ecef - p_datum_ecef)``, and a covariance
  ``P_enu = R P_ecef Rᵀ``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from vind.errors import GeometryError
from vind.geometry.checks import FloatArray, as_float_array, as_vectors

__all__ = [
    "WGS84_A_M",
    "WGS84_B_M",
    "WGS84_E2",
    "WGS84_F",
    "EnuDatum",
    "covariance_ecef_from_enu",
    "covariance_enu_from_ecef",
    "covariance_enu_from_local_enu",
    "ecef_from_enu",
    "ecef_from_geodetic",
    "enu_from_ecef",
    "enu_from_geodetic",
    "geodetic_from_ecef",
    "geodetic_from_enu",
    "rotation_enu_from_ecef",
]

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis (m)."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening."""
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
"""WGS-84 semi-minor axis (m)."""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""WGS-84 first eccentricity squared."""

_MIN_RADIUS_M = 50_000.0


def _lat_lon(lat_deg: ArrayLike, lon_deg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    lat = as_float_array(lat_deg, "lat_deg")
    lon = as_float_array(lon_deg, "lon_deg")
    if np.any(np.abs(lat) > 90.0):
        raise GeometryError(
            f"lat_deg: expected a latitude in [-90, 90] degrees, got {float(np.max(np.abs(lat)))}"
        )
    return np.radians(lat), np.radians(lon)


def ecef_from_geodetic(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike) -> FloatArray:
    """ECEF position of WGS-84 geodetic coordinates.

    ``X = (N + h) cos φ cos λ``, ``Y = (N + h) cos φ sin λ``, ``Z = (N (1 - e²) + h) sin φ``
    with ``N = a / √(1 - e² sin² φ)``.

    Args:
        lat_deg: Geodetic latitude (deg), in [-90, 90]; the three arguments broadcast.
        lon_deg: Longitude (deg), east positive.
        alt_m: Height above the ellipsoid (m), not above the geoid / mean sea level.

    Returns:
        ECEF position(s) (m), shape ``(*broadcast_shape, 3)``.

    Raises:
        GeometryError: Non-finite values or a latitude outside [-90, 90].
    """
    lat, lon = _lat_lon(lat_deg, lon_deg)
    h = as_float_array(alt_m, "alt_m")
    s, c = np.sin(lat), np.cos(lat)
    N = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    return np.stack(
        np.broadcast_arrays(
            (N + h) * c * np.cos(lon), (N + h) * c * np.sin(lon), (N * (1.0 - WGS84_E2) + h) * s
        ),
        axis=-1,
    )


def geodetic_from_ecef(ecef_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """WGS-84 geodetic coordinates of an ECEF position (Vermeille's exact closed form).

    Args:
        ecef_m: ECEF position(s) (m), shape ``(..., 3)``, farther than 50 km from the Earth's
            centre.

    Returns:
        ``(lat_deg, lon_deg, alt_m)``, each of shape ``(...)``; longitude in (-180, 180],
        altitude above the ellipsoid.

    Raises:
        GeometryError: Wrong shape, non-finite values, or a point near the Earth's centre
            (where the closed form does not apply and no GNSS fix can be).
    """
    xyz = as_vectors(ecef_m, 3, "ecef_m")
    X, Y, Z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    if np.any(np.linalg.norm(xyz, axis=-1) < _MIN_RADIUS_M):
        raise GeometryError(
            f"ecef_m: expected a point farther than {_MIN_RADIUS_M / 1000:g} km from the "
            "Earth's centre, got one nearer"
        )
    a2 = WGS84_A_M * WGS84_A_M
    e2 = WGS84_E2
    e4 = e2 * e2
    rho2 = X * X + Y * Y
    rho = np.sqrt(rho2)
    p = rho2 / a2
    q = (1.0 - e2) / a2 * Z * Z
    r = (p + q - e4) / 6.0
    s = e4 * p * q / (4.0 * r**3)
    t = np.cbrt(1.0 + s + np.sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = np.sqrt(u * u + e4 * q)
    w = e2 * (u + v - q) / (2.0 * v)
    k = np.sqrt(u + v + w * w) - w
    D = k * rho / (k + e2)
    dz = np.hypot(D, Z)
    lat = 2.0 * np.arctan2(Z, D + dz)
    alt = (k + e2 - 1.0) / k * dz
    lon = np.arctan2(Y, X)
    return np.degrees(lat), np.degrees(lon), alt


def rotation_enu_from_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike) -> FloatArray:
    """Rotation ``R_enu_ecef`` taking ECEF vectors into the ENU frame at (lat, lon).

    Rows are the east, north and up unit vectors in ECEF.

    Args:
        lat_deg: Geodetic latitude (deg); broadcasts with ``lon_deg``.
        lon_deg: Longitude (deg).

    Returns:
        Rotation matrix(ces), shape ``(*broadcast_shape, 3, 3)``.

    Raises:
        GeometryError: Non-finite values or a latitude outside [-90, 90].
    """
    lat, lon = np.broadcast_arrays(*_lat_lon(lat_deg, lon_deg))
    sp, cp = np.sin(lat), np.cos(lat)
    sl, cl = np.sin(lon), np.cos(lon)
    zero = np.zeros_like(lat)
    R = np.stack(
        [-sl, cl, zero, -sp * cl, -sp * sl, cp, cp * cl, cp * sl, sp],
        axis=-1,
    )
    return R.reshape((*lat.shape, 3, 3))


@dataclass(frozen=True, slots=True)
class EnuDatum:
    """The origin of a local ENU frame, given by its WGS-84 geodetic coordinates.

    Attributes:
        lat_deg: Geodetic latitude (deg).
        lon_deg: Longitude (deg).
        alt_m: Height above the ellipsoid (m).
        ecef_m: The origin in ECEF (m), shape ``(3,)`` (derived).
        R_enu_ecef: Rotation from ECEF to this ENU frame, shape ``(3, 3)`` (derived).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    ecef_m: FloatArray = field(init=False, repr=False)
    R_enu_ecef: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise GeometryError(f"EnuDatum.{name}: expected a finite number, got {value!r}")
        if abs(self.lat_deg) > 90.0:
            raise GeometryError(f"EnuDatum.lat_deg: expected [-90, 90], got {self.lat_deg}")
        ecef = ecef_from_geodetic(self.lat_deg, self.lon_deg, self.alt_m)
        R = rotation_enu_from_ecef(self.lat_deg, self.lon_deg)
        ecef.flags.writeable = False
        R.flags.writeable = False
        object.__setattr__(self, "ecef_m", ecef)
        object.__setattr__(self, "R_enu_ecef", R)

    @classmethod
    def from_ecef(cls, ecef_m: ArrayLike) -> EnuDatum:
        """The datum at an ECEF point (m, shape (3,))."""
        lat, lon, alt = geodetic_from_ecef(ecef_m)
        if lat.shape != ():
            raise GeometryError(f"ecef_m: expected shape (3,), got {(*lat.shape, 3)}")
        return cls(float(lat), float(lon), float(alt))


def enu_from_ecef(ecef_m: ArrayLike, datum: EnuDatum) -> FloatArray:
    """ENU position(s) about ``datum`` of ECEF point(s).

    Args:
        ecef_m: ECEF position(s) (m), shape ``(..., 3)``.
        datum: Origin of the ENU frame.

    Returns:
        ENU position(s) (m), shape ``(..., 3)``.
    """
    xyz = as_vectors(ecef_m, 3, "ecef_m")
    out: FloatArray = (xyz - datum.ecef_m) @ datum.R_enu_ecef.T
    return out


def ecef_from_enu(enu_m: ArrayLike, datum: EnuDatum) -> FloatArray:
    """ECEF position(s) of ENU point(s) about ``datum``.

    Args:
        enu_m: ENU position(s) (m), shape ``(..., 3)``.
        datum: Origin of the ENU frame.

    Returns:
        ECEF position(s) (m), shape ``(..., 3)``.
    """
    enu = as_vectors(enu_m, 3, "enu_m")
    out: FloatArray = enu @ datum.R_enu_ecef + datum.ecef_m
    return out


def enu_from_geodetic(
    lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike, datum: EnuDatum
) -> FloatArray:
    """ENU position(s) about ``datum`` of WGS-84 geodetic coordinates.

    Args:
        lat_deg: Geodetic latitude (deg); the three arguments broadcast.
        lon_deg: Longitude (deg).
        alt_m: Height above the ellipsoid (m).
        datum: Origin of the ENU frame.

    Returns:
        ENU position(s) (m), shape ``(*broadcast_shape, 3)``.
    """
    return enu_from_ecef(ecef_from_geodetic(lat_deg, lon_deg, alt_m), datum)


def geodetic_from_enu(
    enu_m: ArrayLike, datum: EnuDatum
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """WGS-84 geodetic coordinates of ENU point(s) about ``datum``.

    Args:
        enu_m: ENU position(s) (m), shape ``(..., 3)``.
        datum: Origin of the ENU frame.

    Returns:
        ``(lat_deg, lon_deg, alt_m)``, each of shape ``(...)``.
    """
    return geodetic_from_ecef(ecef_from_enu(enu_m, datum))


def _as_covariance(P: ArrayLike, name: str) -> FloatArray:
    M = as_float_array(P, name)
    if M.ndim < 2 or M.shape[-2:] != (3, 3):
        raise GeometryError(f"{name}: expected shape (..., 3, 3), got {M.shape}")
    if not np.allclose(M, np.swapaxes(M, -1, -2), rtol=1e-9, atol=1e-12):
        raise GeometryError(f"{name}: expected a symmetric covariance, got an asymmetric one")
    return M


def covariance_enu_from_ecef(P_ecef_m2: ArrayLike, datum: EnuDatum) -> FloatArray:
    """Position covariance rotated from ECEF into ENU: ``P_enu = R P_ecef Rᵀ``.

    Args:
        P_ecef_m2: Covariance(s) in ECEF axes (m²), shape ``(..., 3, 3)``, symmetric.
        datum: The ENU frame.

    Returns:
        Covariance(s) in the datum's ENU axes (m²), shape ``(..., 3, 3)``.
    """
    P = _as_covariance(P_ecef_m2, "P_ecef_m2")
    R = datum.R_enu_ecef
    out: FloatArray = R @ P @ R.T
    return out


def covariance_ecef_from_enu(P_enu_m2: ArrayLike, datum: EnuDatum) -> FloatArray:
    """Position covariance rotated from ENU into ECEF: ``P_ecef = Rᵀ P_enu R``.

    Args:
        P_enu_m2: Covariance(s) in the datum's ENU axes (m²), shape ``(..., 3, 3)``.
        datum: The ENU frame.

    Returns:
        Covariance(s) in ECEF axes (m²), shape ``(..., 3, 3)``.
    """
    P = _as_covariance(P_enu_m2, "P_enu_m2")
    R = datum.R_enu_ecef
    out: FloatArray = R.T @ P @ R
    return out


def covariance_enu_from_local_enu(
    P_local_enu_m2: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, datum: EnuDatum
) -> FloatArray:
    """Rotates a covariance given in the ENU axes *at the fix* into the datum's ENU axes.

    Receivers (and ROS ``NavSatFix.position_covariance``) report the covariance in the local
    ENU frame of the fix; far from the datum those axes differ from the datum's:
    ``P = R_enu0_ecef R_enu1_ecefᵀ P_local (R_enu0_ecef R_enu1_ecefᵀ)ᵀ``.

    Args:
        P_local_enu_m2: Covariance(s) in the fix's ENU axes (m²), shape ``(..., 3, 3)``.
        lat_deg: Latitude of the fix (deg).
        lon_deg: Longitude of the fix (deg).
        datum: The target ENU frame.

    Returns:
        Covariance(s) in the datum's ENU axes (m²), shape ``(..., 3, 3)``.
    """
    P = _as_covariance(P_local_enu_m2, "P_local_enu_m2")
    R = datum.R_enu_ecef @ np.swapaxes(rotation_enu_from_ecef(lat_deg, lon_deg), -1, -2)
    out: FloatArray = R @ P @ np.swapaxes(R, -1, -2)
    return out
