"""Initial guesses without a prior: time offsets by cross-correlation, rotations by Kabsch.

- Time offset: angular-rate magnitudes ``|ω|`` are frame-independent, so the reference's and a
  sensor's can be compared before any rotation is known. Both are resampled on a common grid,
  smoothed, centred and cross-correlated (FFT); the lag of the peak of the overlap-normalised
  correlation, refined by a parabola, is the offset. Lags of several seconds are found as long
  as the search range allows them. Sensors without rotation use speeds or specific-force
  magnitudes the same way.
- Rotation: with the clocks aligned, ``ω_body = R_bs ω_sensor`` at every time; the best ``R_bs``
  in least squares is Kabsch/Wahba's SVD solution.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vind.errors import CalibrationError
from vind.geometry import so3_log

__all__ = [
    "angular_rate_from_poses",
    "cross_correlation_offset",
    "kabsch",
    "resample",
    "smooth",
]

FloatArray = NDArray[np.float64]


def angular_rate_from_poses(
    t_s: FloatArray, R: FloatArray, half_window_s: float = 0.02
) -> tuple[FloatArray, FloatArray]:
    """Body angular velocity from a sequence of orientations by central differences.

    ``ω_n ≈ log(R_{n-m}ᵀ R_{n+m}) / (t_{n+m} - t_{n-m})`` with ``m`` chosen so that the
    stencil spans about ``2·half_window_s`` (noise of differentiated poses falls as 1/m).

    Args:
        t_s: (N,) times (s), increasing.
        R: (N, 3, 3) orientations R_world_sensor.
        half_window_s: half-width of the difference stencil (s).

    Returns:
        ``(t (M,), ω (M, 3))`` in the sensor frame (rad/s).
    """
    n = t_s.shape[0]
    if n < 3:
        raise CalibrationError(f"angular rate from poses: expected ≥ 3 samples, got {n}")
    dt = float(np.median(np.diff(t_s)))
    m = max(1, round(half_window_s / dt))
    m = min(m, (n - 1) // 2)
    dR = np.swapaxes(R[: -2 * m], 1, 2) @ R[2 * m :]
    w = so3_log(dR, atol=None) / (t_s[2 * m :] - t_s[: -2 * m])[:, None]
    return t_s[m:-m], w


def resample(t_s: FloatArray, x: FloatArray, grid_s: FloatArray) -> FloatArray:
    """Linear interpolation of (N,) or (N, c) samples onto a grid; NaN outside [t₀, t_end]."""
    x2 = x.reshape(x.shape[0], -1)
    out = np.empty((grid_s.shape[0], x2.shape[1]))
    for c in range(x2.shape[1]):
        out[:, c] = np.interp(grid_s, t_s, x2[:, c], left=np.nan, right=np.nan)
    return out.reshape((grid_s.shape[0], *x.shape[1:]))


def smooth(x: FloatArray, width: int) -> FloatArray:
    """Centred moving average of (N,) samples over ``width`` samples (NaN-aware edges)."""
    if width <= 1:
        return x
    valid = np.isfinite(x)
    xv = np.where(valid, x, 0.0)
    kernel = np.ones(width)
    num = np.convolve(xv, kernel, mode="same")
    den = np.convolve(valid.astype(np.float64), kernel, mode="same")
    out = np.full_like(x, np.nan)
    ok = valid & (den > 0)
    out[ok] = num[ok] / den[ok]
    return out


def cross_correlation_offset(
    t_ref_s: FloatArray,
    s_ref: FloatArray,
    t_sen_s: FloatArray,
    s_sen: FloatArray,
    max_offset_s: float,
    dt_s: float = 0.005,
    smooth_s: float = 0.03,
    min_overlap: float = 0.3,
) -> tuple[float, float]:
    """Time offset τ with ``s_sen(t) ≈ s_ref(t + τ)``, by normalised cross-correlation.

    Args:
        t_ref_s, s_ref: reference signal (scalar, e.g. |ω|) and its times (s).
        t_sen_s, s_sen: sensor signal and its times on the sensor clock (s).
        max_offset_s: search |τ| ≤ this (s).
        dt_s: grid step (s).
        smooth_s: moving-average width applied to both signals (s).
        min_overlap: lags where the overlap is below this fraction of the shorter signal are
            ignored.

    Returns:
        ``(τ (s), peak correlation coefficient in [-1, 1])``.

    Raises:
        CalibrationError: the signals do not overlap within the search range.
    """
    lo = min(t_ref_s[0], t_sen_s[0])
    hi = max(t_ref_s[-1], t_sen_s[-1])
    grid = np.arange(lo, hi + dt_s, dt_s)
    width = max(1, round(smooth_s / dt_s))
    a = smooth(resample(t_ref_s, s_ref, grid), width)
    b = smooth(resample(t_sen_s, s_sen, grid), width)
    va, vb = np.isfinite(a), np.isfinite(b)
    a = np.where(va, a - np.nanmean(a), 0.0)
    b = np.where(vb, b - np.nanmean(b), 0.0)
    n = grid.shape[0]
    nfft = 1 << int(np.ceil(np.log2(2 * n)))

    def xcorr(x: FloatArray, y: FloatArray) -> FloatArray:
        # c[L] = Σ_i x[i + L] y[i] for L in -(n-1) … n-1
        c = np.fft.irfft(np.fft.rfft(x, nfft) * np.conj(np.fft.rfft(y, nfft)), nfft)
        return np.concatenate([c[-(n - 1) :], c[:n]])

    fa, fb = va.astype(np.float64), vb.astype(np.float64)
    num = xcorr(a, b)
    ea = xcorr(a * a, fb)  # energy of a over the overlap at each lag
    eb = xcorr(fa, b * b)
    overlap = xcorr(fa, fb)
    lags = np.arange(-(n - 1), n) * dt_s
    shortest = min(int(va.sum()), int(vb.sum()))
    ok = (np.abs(lags) <= max_offset_s) & (overlap >= min_overlap * shortest)
    den = np.sqrt(np.maximum(ea * eb, 1e-300))
    rho = np.where(ok, num / den, -np.inf)
    if not np.isfinite(rho).any():
        raise CalibrationError(
            f"time offset: the signals do not overlap within ±{max_offset_s:g} s"
        )
    i = int(np.argmax(rho))
    shift = 0.0
    if 0 < i < rho.shape[0] - 1 and np.isfinite(rho[i - 1]) and np.isfinite(rho[i + 1]):
        y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
        den2 = y0 - 2 * y1 + y2
        if den2 < 0:
            shift = float(np.clip(0.5 * (y0 - y2) / den2, -0.5, 0.5))
    return float(lags[i] + shift * dt_s), float(rho[i])


def kabsch(a: FloatArray, b: FloatArray) -> FloatArray:
    """Rotation R minimising ``Σ_i |R a_i - b_i|²`` (Kabsch / Wahba, SVD).

    Args:
        a, b: (N, 3) corresponding vectors.

    Returns:
        (3, 3) rotation matrix.
    """
    M = b.T @ a
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)) or 1.0)])
    R: FloatArray = U @ D @ Vt
    return R
