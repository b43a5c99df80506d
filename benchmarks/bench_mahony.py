"""Vind's Mahony observer against ``ahrs.filters.Mahony`` on the same samples, in the same run.

Both run the same filter (Vind in its ``"ahrs"`` mode, which reproduces ahrs step for step),
over the same seeded gyro/accelerometer(/magnetometer) data, from the same initial attitude.
Times are the best of several repeats (``time.perf_counter``), after a numba warm-up; the
figures are per-sample times, Vind's time as a fraction of ahrs's (target ≤ 0.05) and the
largest absolute difference between the two results.

Run: ``.venv/bin/python benchmarks/bench_mahony.py`` (or ``python -m benchmarks mahony``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np
from ahrs.filters import Mahony
from numpy.typing import NDArray

from vind.observers import MahonyConfig, mahony_batch

FloatArray = NDArray[np.float64]

RATE_HZ = 200.0
KP, KI = 1.0, 0.3


def _data(n: int, seed: int = 2024) -> tuple[FloatArray, FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    gyr = rng.normal(scale=0.5, size=(n, 3))
    acc = rng.normal(scale=0.5, size=(n, 3)) + np.array([0.0, 0.0, 9.81])
    mag = rng.normal(scale=2.0, size=(n, 3)) + np.array([0.0, 20.0, -40.0])
    return gyr, acc, mag


def _best_of(
    fn: Callable[[], FloatArray], repeats: int, warm_up: bool = True
) -> tuple[float, FloatArray]:
    best = float("inf")
    out = fn() if warm_up else np.empty(0)
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run(n_samples: int = 20_000, repeats: int = 5, ahrs_repeats: int = 2) -> dict[str, float]:
    """Times both implementations on ``n_samples`` samples, IMU (gyro + accel) and MARG.

    Args:
        n_samples: Number of samples per run (≥ 10 000 for a stable figure).
        repeats: Repeats of Vind's run (best taken).
        ahrs_repeats: Repeats of ahrs's run (best taken; it is slow).

    Returns:
        Figures: per-sample seconds for each, the time ratio Vind/ahrs and the largest absolute
        quaternion difference, for ``imu`` and ``marg``; plus Vind's ``exact`` mode time.
    """
    gyr, acc, mag = _data(n_samples)
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    cfg = MahonyConfig(kp=KP, ki=KI, q0_wxyz=(1.0, 0.0, 0.0, 0.0), mode="ahrs")
    cfg_exact = MahonyConfig(kp=KP, ki=KI, q0_wxyz=(1.0, 0.0, 0.0, 0.0), mode="exact")
    dt = 1.0 / RATE_HZ
    # numba warm-up (compiles, or loads the on-disk cache)
    mahony_batch(gyr[:10], acc[:10], dt, config=cfg)
    mahony_batch(gyr[:10], acc[:10], dt, mag=mag[:10], config=cfg)

    figures: dict[str, float] = {"samples": float(n_samples)}
    mags: tuple[tuple[str, FloatArray | None], ...] = (("imu", None), ("marg", mag))
    for name, m in mags:

        def vind(m: FloatArray | None = m) -> FloatArray:
            return mahony_batch(gyr, acc, dt, mag=m, config=cfg)

        def vind_exact(m: FloatArray | None = m) -> FloatArray:
            return mahony_batch(gyr, acc, dt, mag=m, config=cfg_exact)

        def reference(m: FloatArray | None = m) -> FloatArray:
            f = Mahony(gyr=gyr, acc=acc, mag=m, frequency=RATE_HZ, k_P=KP, k_I=KI, q0=q0)
            return np.asarray(f.Q, dtype=np.float64)

        t_vind, q_vind = _best_of(vind, repeats)
        t_ahrs, q_ahrs = _best_of(reference, ahrs_repeats, warm_up=False)
        t_exact, _ = _best_of(vind_exact, repeats)
        figures[f"{name}_vind_us_per_sample"] = 1e6 * t_vind / n_samples
        figures[f"{name}_vind_exact_us_per_sample"] = 1e6 * t_exact / n_samples
        figures[f"{name}_ahrs_us_per_sample"] = 1e6 * t_ahrs / n_samples
        figures[f"{name}_time_ratio_vind_over_ahrs"] = t_vind / t_ahrs
        figures[f"{name}_max_abs_diff"] = float(np.max(np.abs(q_vind - q_ahrs)))
    return figures


def main() -> int:
    """Prints the figures of :func:`run` and whether the 0.05× target is met."""
    figures = run()
    for key, value in figures.items():
        print(f"{key:40s} {value:14.6g}")
    ok = all(figures[f"{n}_time_ratio_vind_over_ahrs"] <= 0.05 for n in ("imu", "marg"))
    print(f"target Vind <= 0.05 x ahrs: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
