"""Attitude on BROAD: Vind's estimators against VQF and ahrs, same process, same samples.

BROAD — Berlin Robust Orientation Estimation Assessment Dataset (D. Laidig, M. Caruso,
A. Cereatti, T. Seel, Data 6(7), 2021), CC BY 4.0, read from ``../shared/data/broad`` beside the
project (the five trials there). Every estimator runs on each trial's full gyro, accelerometer
(and, 9D, magnetometer) samples at the trial's 285.7 Hz and is scored with BROAD's own error
definitions (:mod:`vind.observers.attitude_errors`: total, heading and inclination RMSE of
``q_est ⊗ q_ref⁻¹`` in the reference frame, over the samples of the ``movement`` mask that have
an optical reference).

6D estimators (no magnetometer) cannot know the heading: it starts at zero and is the gyro's
integral. They are scored on the inclination only; their total and heading errors against ENU
are not reported.

Estimators and their parameters:

- ``vind-attitude``: :class:`vind.observers.AttitudeFilter` with its defaults, which were tuned
  on trial 21 only (``TUNING_TRIAL``); the other four trials are held out;
- ``vind-mahony``: :func:`vind.observers.mahony_batch`, mode ``exact``, at BROAD's published
  Mahony gains (k_P = 0.74, k_I = 0.0012, the parameters best on average over BROAD's 39
  trials);
- ``vqf``: the ``vqf`` package's ``VQF`` (C++), its default parameters (tuned by its authors on
  BROAD);
- ``ahrs-mahony`` / ``ahrs-madgwick``: the ``ahrs`` package at BROAD's published gains (Mahony
  as above, Madgwick β = 0.12). ahrs' Madgwick works in a north-west-up frame: its result is
  turned into ENU by a 90° rotation about z (as BROAD's own scripts do).

Each starts from the first sample's accelerometer (and magnetometer) attitude where the library
takes one. Times are per sample over a whole trial (best of ``repeats`` for the compiled ones,
one run for ahrs, which is pure Python), plus the per-call time of
:meth:`vind.observers.AttitudeFilter.update`, the live path a producer takes.

Run: ``python benchmarks/bench_attitude.py`` (prints the tables of ``docs/results.md``) or
``python -m benchmarks attitude``.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vind.geometry import quat_multiply
from vind.observers import (
    AttitudeFilter,
    AttitudeFilterConfig,
    MahonyConfig,
    attitude_errors,
    attitude_filter_run,
    attitude_from_accel,
    attitude_from_accel_mag,
    mahony_batch,
)

FloatArray = NDArray[np.float64]

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "broad"
TRIALS = (
    "07_undisturbed_fast_rotation_B",
    "10_undisturbed_slow_translation_A",
    "15_undisturbed_fast_translation_A",
    "21_undisturbed_fast_combined",
    "30_disturbed_stationary_magnet_C",
)
#: The trial the defaults of :class:`AttitudeFilterConfig` were tuned on.
TUNING_TRIAL = "21_undisturbed_fast_combined"
#: BROAD's published parameters (``example_code/out/results_*_average_rmse.json``).
MAHONY_KP, MAHONY_KI = 0.74, 0.0012
MADGWICK_BETA = 0.12
#: ENU from ahrs Madgwick's north-west-up world frame: +90° about z.
Q_ENU_NWU = np.array([math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)])


@dataclass(frozen=True)
class Trial:
    name: str
    rate_hz: float
    gyr: FloatArray
    acc: FloatArray
    mag: FloatArray
    q_ref: FloatArray
    movement: NDArray[np.bool_]


def load_trial(name: str) -> Trial:
    """One BROAD trial from its HDF5 file (or its .mat file where only that one is there)."""
    h5 = DATA / f"{name}.hdf5"
    if h5.is_file():
        import h5py

        with h5py.File(h5) as f:
            raw = {k: np.asarray(f[k]) for k in f}
            rate = float(f.attrs["sampling_rate"])
    else:
        import scipy.io

        mat = scipy.io.loadmat(DATA / f"{name}.mat")
        raw = {k: np.asarray(v) for k, v in mat.items() if not k.startswith("__")}
        rate = float(raw["sampling_rate"].reshape(-1)[0])

    def arr(key: str) -> FloatArray:
        return np.ascontiguousarray(raw[key], dtype=np.float64)

    return Trial(
        name,
        rate,
        arr("imu_gyr"),
        arr("imu_acc"),
        arr("imu_mag"),
        arr("opt_quat"),
        np.asarray(raw["movement"]).reshape(-1).astype(bool),
    )


Estimator = Callable[[Trial, bool], FloatArray]


def _vind_attitude(t: Trial, use_mag: bool) -> FloatArray:
    mag = t.mag if use_mag else None
    return attitude_filter_run(t.gyr, t.acc, 1.0 / t.rate_hz, mag=mag).q_wxyz


def _vind_mahony(t: Trial, use_mag: bool) -> FloatArray:
    cfg = MahonyConfig(kp=MAHONY_KP, ki=MAHONY_KI)
    return mahony_batch(t.gyr, t.acc, 1.0 / t.rate_hz, mag=t.mag if use_mag else None, config=cfg)


def _vqf(t: Trial, use_mag: bool) -> FloatArray:
    from vqf import VQF

    out = VQF(1.0 / t.rate_hz).updateBatch(t.gyr, t.acc, t.mag if use_mag else None)
    return np.asarray(out["quat9D" if use_mag else "quat6D"], dtype=np.float64)


def _q0(t: Trial, use_mag: bool) -> FloatArray:
    q: FloatArray = (
        attitude_from_accel_mag(t.acc[0], t.mag[0]) if use_mag else attitude_from_accel(t.acc[0])
    )
    return q


def _ahrs_mahony(t: Trial, use_mag: bool) -> FloatArray:
    from ahrs.filters import Mahony

    f = Mahony(
        gyr=t.gyr,
        acc=t.acc,
        mag=t.mag if use_mag else None,
        frequency=t.rate_hz,
        k_P=MAHONY_KP,
        k_I=MAHONY_KI,
        q0=_q0(t, use_mag),
    )
    return np.asarray(f.Q, dtype=np.float64)


def _ahrs_madgwick(t: Trial, use_mag: bool) -> FloatArray:
    from ahrs.filters import Madgwick

    q0 = _q0(t, use_mag)
    if use_mag:  # ahrs' MARG Madgwick is north-west-up: start it in its own frame
        q0 = quat_multiply(Q_ENU_NWU * np.array([1.0, -1.0, -1.0, -1.0]), q0)
    f = Madgwick(
        gyr=t.gyr,
        acc=t.acc,
        mag=t.mag if use_mag else None,
        frequency=t.rate_hz,
        gain=MADGWICK_BETA,
        q0=q0,
    )
    q = np.asarray(f.Q, dtype=np.float64)
    out: FloatArray = quat_multiply(Q_ENU_NWU, q) if use_mag else q
    return out


ESTIMATORS: dict[str, tuple[Estimator, int]] = {
    # name: (estimator, timing repeats)
    "vind-attitude": (_vind_attitude, 3),
    "vind-mahony": (_vind_mahony, 3),
    "vqf": (_vqf, 3),
    "ahrs-mahony": (_ahrs_mahony, 1),
    "ahrs-madgwick": (_ahrs_madgwick, 1),
}


def _timed(fn: Estimator, t: Trial, use_mag: bool, repeats: int) -> tuple[float, FloatArray]:
    best = math.inf
    q = np.empty((0, 4))
    for _ in range(repeats):
        t0 = time.perf_counter()
        q = fn(t, use_mag)
        best = min(best, time.perf_counter() - t0)
    return best / len(t.gyr), q


def live_step_us(t: Trial, n: int = 20_000) -> float:
    """µs per :meth:`AttitudeFilter.update` call from Python (the live producer's path)."""
    f = AttitudeFilter(AttitudeFilterConfig(), use_mag=True)
    dt = 1.0 / t.rate_hz
    f.update(t.gyr[0], t.acc[0], dt, t.mag[0])
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        f.update(t.gyr[k], t.acc[k], dt, t.mag[k])
    return 1e6 * (time.perf_counter() - t0) / n


def evaluate(trials: tuple[str, ...] = TRIALS) -> dict[str, dict[str, dict[str, float]]]:
    """``{estimator: {trial: figures}}``: 9D total/heading/inclination, 6D inclination, µs."""
    loaded = [load_trial(n) for n in trials]
    # compile / warm the kernels outside the timings
    for fn, _ in (ESTIMATORS["vind-attitude"], ESTIMATORS["vind-mahony"]):
        t0 = loaded[0]
        short = Trial(
            "warm",
            t0.rate_hz,
            t0.gyr[:100],
            t0.acc[:100],
            t0.mag[:100],
            t0.q_ref[:100],
            t0.movement[:100],
        )
        fn(short, True)
        fn(short, False)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for name, (fn, repeats) in ESTIMATORS.items():
        out[name] = {}
        for t in loaded:
            s9, q9 = _timed(fn, t, True, repeats)
            s6, q6 = _timed(fn, t, False, repeats)
            e9 = attitude_errors(q9, t.q_ref, t.movement)
            e6 = attitude_errors(q6, t.q_ref, t.movement)
            out[name][t.name] = {
                "total9_deg": e9.total_deg,
                "heading9_deg": e9.heading_deg,
                "inclination9_deg": e9.inclination_deg,
                "inclination6_deg": e6.inclination_deg,
                "us9": 1e6 * s9,
                "us6": 1e6 * s6,
            }
    return out


def _mean(rows: dict[str, dict[str, float]], key: str, trials: list[str]) -> float:
    return float(np.mean([rows[t][key] for t in trials]))


def run() -> dict[str, float]:
    """Figures for ``python -m benchmarks``: per estimator, averages over all five trials and
    over the four held out from the tuning, and µs per sample."""
    if not DATA.is_dir():
        print(f"BROAD data not found at {DATA}: skipped")
        return {}
    res = evaluate()
    held = [t for t in TRIALS if t != TUNING_TRIAL]
    figures: dict[str, float] = {}
    for name, rows in res.items():
        for key in ("total9_deg", "inclination9_deg", "inclination6_deg", "us9", "us6"):
            figures[f"{name}_{key}_mean5"] = _mean(rows, key, list(TRIALS))
            figures[f"{name}_{key}_held4"] = _mean(rows, key, held)
    figures["vind-attitude_live_update_us"] = live_step_us(load_trial(TRIALS[0]))
    return figures


def markdown(res: dict[str, dict[str, dict[str, float]]], live_us: float) -> str:
    """The tables of ``docs/results.md``'s "Attitude (BROAD)" section."""
    held = [t for t in TRIALS if t != TUNING_TRIAL]
    short = {t: t[:2] for t in TRIALS}
    lines: list[str] = []
    head = " | ".join(f"{short[t]}{'*' if t == TUNING_TRIAL else ''}" for t in TRIALS)
    cols = "|---" * (len(TRIALS) + 3) + "|"
    for title, key in (
        ("9D total error, RMSE (°)", "total9_deg"),
        ("9D heading error, RMSE (°)", "heading9_deg"),
        ("9D inclination error, RMSE (°)", "inclination9_deg"),
        ("6D inclination error, RMSE (°)", "inclination6_deg"),
    ):
        lines += [f"**{title}**", "", f"| estimator | {head} | mean of 5 | mean of 4 held out |"]
        lines.append(cols)
        for name, rows in res.items():
            vals = " | ".join(f"{rows[t][key]:.2f}" for t in TRIALS)
            lines.append(
                f"| {name} | {vals} | {_mean(rows, key, list(TRIALS)):.2f} | "
                f"{_mean(rows, key, held):.2f} |"
            )
        lines.append("")
    lines += ["**Time per sample (µs), mean over the five trials**", ""]
    lines += ["| estimator | 9D | 6D | against VQF (9D) |", "|---|---|---|---|"]
    vqf9 = _mean(res["vqf"], "us9", list(TRIALS))
    for name, rows in res.items():
        u9, u6 = _mean(rows, "us9", list(TRIALS)), _mean(rows, "us6", list(TRIALS))
        lines.append(f"| {name} | {u9:.2f} | {u6:.2f} | {u9 / vqf9:.2f}× |")
    lines.append(
        f"| vind-attitude, one `AttitudeFilter.update` call from Python | {live_us:.1f} | | |"
    )
    return "\n".join(lines)


def plot(path: Path, trial: str = "15_undisturbed_fast_translation_A") -> None:
    """One held-out trial's 9D total error over time for each estimator (BROAD's definition),
    with the movement phases shaded, saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vind.observers.attitude_errors import attitude_error_angles

    t = load_trial(trial)
    time_s = np.arange(len(t.gyr)) / t.rate_hz
    fig, ax = plt.subplots(figsize=(10, 4.2), constrained_layout=True)
    for name, (fn, _) in ESTIMATORS.items():
        total, _heading, _incl = attitude_error_angles(fn(t, True), t.q_ref)
        moving = t.movement & np.isfinite(total)
        rmse = float(np.degrees(np.sqrt(np.mean(total[moving] ** 2))))
        ax.plot(time_s, np.degrees(total), lw=0.9, label=f"{name} (RMSE {rmse:.2f}°)")
    _lo, hi = ax.get_ylim()
    ax.fill_between(time_s, 0, hi, where=t.movement, color="0.9", step="mid", zorder=0)
    ax.set_ylim(0, min(hi, 20.0))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("total attitude error, 9D [°]")
    ax.set_title(f"BROAD trial {trial} (held out; grey: the movement phases scored)")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    """Prints the accuracy and time tables (markdown) and the machine; ``--plot FILE`` also
    draws one held-out trial's error over time."""
    import argparse

    parser = argparse.ArgumentParser(description="Attitude on BROAD against VQF and ahrs.")
    parser.add_argument("--plot", type=Path, help="write the error-over-time figure here")
    ns = parser.parse_args()
    if not DATA.is_dir():
        print(f"BROAD data not found at {DATA}")
        return 1
    if ns.plot is not None:
        plot(ns.plot)
    res = evaluate()
    live = live_step_us(load_trial(TRIALS[0]))
    print(markdown(res, live))
    print()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, {platform.platform()}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
