"""Binding a calibration configuration to a recording: streams, noise from the recording or a
sensor.yaml, the time window, and the :class:`~vind.calibration.CalibrationProblem`.

Problems found here (an unknown stream, a missing sensor.yaml, a stream without covariances)
point into the file, like the loader's. :func:`apply_offset_shifts` turns a result of the
shifted problem back into stamps of the recording (see ``initial.time_offset_search_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from vind.calibration.io.loading import LoadedSetup
from vind.calibration.io.messages import series_from_batch
from vind.calibration.io.schema import OBSERVABLE, STREAM_PARTS, CalibrationSetup, SensorSetup
from vind.calibration.problem import (
    CalibrationOptions,
    CalibrationProblem,
    InitialGuess,
    SensorSpec,
)
from vind.calibration.result import CalibrationResult, CrossValidationPoint
from vind.calibration.series import Modality, SensorSeries
from vind.config.source import config_error
from vind.config.text import show, suggestion
from vind.errors import CalibrationError, ConfigError
from vind.geometry import quat_from_euler_zyx
from vind.msg import MessageBatch

__all__ = ["BoundSetup", "apply_offset_shifts", "bind_setup"]


@dataclass(frozen=True, eq=False)
class BoundSetup:
    """A setup bound to a recording: the problem and series ``calibrate`` takes.

    Attributes:
        loaded: the setup.
        problem: the calibration problem (core sensor names: ``<sensor>`` or, for an imu,
            ``<sensor>.gyro`` and ``<sensor>.accel``).
        series: core sensor name → samples (window applied, stamps shifted by ``shifts``).
        parts: configured sensor → its core sensors (the first one carries frame and clock).
        streams: core sensor name → the recording stream it reads.
        shifts_s: core sensor → seconds added to its stamps before the calibration (the centre of
            its time-offset search); :func:`apply_offset_shifts` adds them back to the result.
        window_ns: the (start, end) stamps of the data used, on the reference clock.
        reference_start_ns: the reference stream's first stamp in the recording (the origin of
            ``window_s``).
        noise_notes: configured sensor → how its noise was set (for the report).
    """

    loaded: LoadedSetup
    problem: CalibrationProblem
    series: dict[str, SensorSeries]
    parts: dict[str, tuple[str, ...]]
    streams: dict[str, str]
    shifts_s: dict[str, float]
    window_ns: tuple[int, int]
    noise_notes: dict[str, str] = field(default_factory=dict)
    reference_start_ns: int = 0

    @property
    def setup(self) -> CalibrationSetup:
        return self.loaded.setup

    def core_of(self, name: str) -> str:
        """The core sensor carrying the frame and clock of configured sensor ``name``."""
        return self.parts[name][0]


def _core_names(name: str, modality: str) -> tuple[str, ...]:
    if modality == "imu":
        return (f"{name}.gyro", f"{name}.accel")
    return (name,)


def _stream_name(
    loaded: LoadedSetup, name: str, sensor: SensorSetup, part: str, available: list[str]
) -> tuple[str | None, str | None]:
    """(stream name, problem) for one part of a sensor."""
    raw = sensor.stream if sensor.stream is not None else name
    if "#" in raw:
        if sensor.modality == "imu":
            return None, loaded.problem(
                ("sensors", name, "stream"),
                f"expected the source of an imu (e.g. {raw.split('#')[0]!r}: its #gyro and "
                f"#accel streams), got {raw!r}",
            )
        stream = raw
    else:
        stream = f"{raw}#{part}"
    if stream in available:
        return stream, None
    sources = sorted({s.split("#")[0] for s in available})
    where = ("sensors", name, "stream") if sensor.stream is not None else ("sensors", name)
    hint = suggestion(stream, available) or suggestion(raw.split("#")[0], sources)
    return None, loaded.problem(
        where,
        f"expected a stream of the recording ({', '.join(sorted(available)) or 'none'}), got "
        f"{stream!r}{hint}",
    )


def _measured_rate_hz(batch: MessageBatch) -> float:
    dt = np.diff(batch.stamps_ns.astype(np.float64)) * 1e-9
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if dt.size else 1.0


def _sensor_yaml(
    loaded: LoadedSetup, name: str, rel: str, recording_dir: Path | None
) -> tuple[tuple[float, float, float] | None, str | None]:
    """(rate_hz, gyro density, accel density) from an ASL sensor.yaml, or a problem."""
    where = ("sensors", name, "noise", "sensor_yaml")
    candidates: list[Path] = []
    p = Path(rel)
    if p.is_absolute():
        candidates.append(p)
    else:
        if recording_dir is not None:
            candidates.append(recording_dir / p)
        if loaded.path is not None:
            candidates.append(loaded.path.parent / p)
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        looked = ", ".join(str(c) for c in candidates) or rel
        return None, loaded.problem(
            where, f"expected an existing sensor.yaml, got {rel!r} (looked at {looked})"
        )
    try:
        data = YAML(typ="safe").load(found.read_text(encoding="utf-8"))
        rate = float(data["rate_hz"])
        g = float(data["gyroscope_noise_density"])
        a = float(data["accelerometer_noise_density"])
    except (OSError, YAMLError, KeyError, TypeError, ValueError) as err:
        return None, loaded.problem(
            where,
            f"expected a sensor.yaml with rate_hz, gyroscope_noise_density and "
            f"accelerometer_noise_density, got {found} ({type(err).__name__}: {err})",
        )
    return (rate, g, a), None


def bind_setup(
    loaded: LoadedSetup, recording: Any, recording_path: str | Path | None = None
) -> BoundSetup:
    """Bind a setup to a recording (an :class:`~vind.interop.Recording`).

    Args:
        loaded: from :func:`load_setup`.
        recording: the recording (``streams``: name → MessageBatch).
        recording_path: its folder, against which a relative ``noise.sensor_yaml`` is resolved.

    Raises:
        ConfigError: every binding problem (unknown streams, missing sensor.yaml, streams
            without covariance, an empty window), each at its position in the file.
    """
    setup = loaded.setup
    rec_dir = Path(recording_path) if recording_path is not None else None
    if rec_dir is not None and not rec_dir.is_dir():
        rec_dir = rec_dir.parent
    available = sorted(recording.streams)
    problems: list[str] = []
    batches: dict[str, MessageBatch] = {}
    streams: dict[str, str] = {}
    parts: dict[str, tuple[str, ...]] = {}
    for name, s in setup.sensors.items():
        cores = _core_names(name, s.modality)
        parts[name] = cores
        for core, part in zip(cores, STREAM_PARTS[s.modality], strict=True):
            stream, problem = _stream_name(loaded, name, s, part, available)
            if problem is not None:
                if problem not in problems:
                    problems.append(problem)
                continue
            assert stream is not None
            batches[core] = recording.streams[stream]
            streams[core] = stream
    if problems:
        raise config_error(problems, "calibration configuration")

    # --- window on the reference clock ---
    ref_core = _core_names(setup.reference, setup.sensors[setup.reference].modality)[0]
    ref_t0 = int(batches[ref_core].stamps_ns[0])
    ref_t1 = int(batches[ref_core].stamps_ns[-1])
    lo_ns, hi_ns = ref_t0, ref_t1
    if setup.window_s is not None:
        lo_ns = ref_t0 + round(setup.window_s[0] * 1e9)
        hi_ns = min(ref_t1, ref_t0 + round(setup.window_s[1] * 1e9))
        if hi_ns - lo_ns < 1e9:
            raise config_error(
                [
                    loaded.problem(
                        ("window_s",),
                        f"expected a window within the reference's {1e-9 * (ref_t1 - ref_t0):.1f} "
                        f"s of data (at least 1 s of it), got {show(list(setup.window_s))}",
                    )
                ]
            )

    # --- time-offset search windows: shift the stamps by the search centre ---
    shifts: dict[str, float] = {}
    search_width = 0.0
    guesses: dict[str, float | None] = {}
    for name, s in setup.sensors.items():
        est = _estimated(s, name == setup.reference)
        ini = s.initial
        searched = False
        if name != setup.reference and s.rigid_with is None and "time_offset" in est:
            width = ini.time_offset_search_s
            if width is None:
                width = 5.0 if ini.time_offset_s is None else 0.0
            searched = width > 0
            search_width = max(search_width, width if searched else 0.0)
        centre = ini.time_offset_s or 0.0
        for core in parts[name]:
            shifts[core] = centre if searched else 0.0
        guesses[name] = None if searched else ini.time_offset_s
    # sensors rigid with another share its clock: its shift and guess
    for name in setup.sensors:
        leader = _leader(setup, name)
        if leader != name:
            for core in parts[name]:
                shifts[core] = shifts[parts[leader][0]]
            guesses[name] = guesses[leader]

    # --- series with noise ---
    series: dict[str, SensorSeries] = {}
    noise_std: dict[str, tuple[float, ...] | None] = {}
    notes: dict[str, str] = {}
    for name, s in setup.sensors.items():
        noise = s.noise
        densities: tuple[float, float, float] | None = None
        if noise.sensor_yaml is not None:
            densities, problem = _sensor_yaml(loaded, name, noise.sensor_yaml, rec_dir)
            if problem is not None:
                problems.append(problem)
                continue
            notes[name] = f"noise densities of {noise.sensor_yaml}"
        elif noise.gyro_noise_density is not None or noise.accel_noise_density is not None:
            rate = noise.rate_hz or _measured_rate_hz(batches[parts[name][0]])
            densities = (rate, noise.gyro_noise_density or 0.0, noise.accel_noise_density or 0.0)
            notes[name] = f"noise densities at {rate:g} Hz"
        for core in parts[name]:
            kind = Modality(core.rsplit(".", 1)[1]) if s.modality == "imu" else Modality(s.modality)
            std: tuple[float, ...] | None = None
            if densities is not None:
                rate, g, a = densities
                d = g if kind is Modality.GYRO else a
                std = (d * math.sqrt(rate),) * 3
            elif noise.std is not None:
                std = tuple(noise.std)
                notes[name] = "std from the configuration"
            elif noise.gyro_std_rad_s is not None and kind is Modality.GYRO:
                std = tuple(noise.gyro_std_rad_s)
                notes[name] = "std from the configuration"
            elif noise.accel_std_m_s2 is not None and kind is Modality.ACCEL:
                std = tuple(noise.accel_std_m_s2)
                notes[name] = "std from the configuration"
            try:
                full = series_from_batch(batches[core], kind)
            except CalibrationError as err:
                problems.append(
                    loaded.problem(
                        ("sensors", name, "modality"),
                        f"expected a modality the stream {streams[core]!r} can give: {err}",
                    )
                )
                continue
            t_ref = full.stamps_ns + round(shifts[core] * 1e9)
            if guesses[name] is not None:
                t_ref = t_ref + round((guesses[name] or 0.0) * 1e9)
            keep = (t_ref >= lo_ns) & (t_ref <= hi_ns)
            if keep.sum() < 10:
                problems.append(
                    loaded.problem(
                        ("sensors", name),
                        f"expected samples of stream {streams[core]!r} in the window, got "
                        f"{int(keep.sum())}",
                    )
                )
                continue
            mask = None if full.mask is None else full.mask[keep]
            shifted = full.stamps_ns[keep] + round(shifts[core] * 1e9)
            ser = SensorSeries.build(shifted, full.values[keep], full.covariance[keep], mask)
            if std is None:
                notes.setdefault(name, "each message's covariance")
                used = ser.mask if ser.mask is not None else np.ones((len(ser), kind.dim), bool)
                diag = np.diagonal(ser.covariance, axis1=1, axis2=2)
                if not np.all(diag[used] > 0):
                    problems.append(
                        loaded.problem(
                            ("sensors", name, "noise"),
                            f"expected covariances in the stream {streams[core]!r} (noise "
                            "from_recording), got zero variances: give noise.std (or noise "
                            "densities / sensor_yaml for an IMU)",
                        )
                    )
                    continue
            series[core] = ser
            noise_std[core] = std
    if problems:
        raise config_error(problems, "calibration configuration")

    specs: dict[str, SensorSpec] = {}
    for name, s in setup.sensors.items():
        est = _estimated(s, name == setup.reference)
        ini = s.initial
        rot = ini.rotation_wxyz
        if ini.rotation_euler_zyx_deg is not None:
            y, p, r = (math.radians(v) for v in ini.rotation_euler_zyx_deg)
            rot = tuple(float(c) for c in quat_from_euler_zyx(y, p, r))
        leader_rigid: str | None = None
        if s.rigid_with is not None:
            leader_rigid = parts[s.rigid_with][0]
        for i, core in enumerate(parts[name]):
            kind = Modality(core.rsplit(".", 1)[1]) if s.modality == "imu" else Modality(s.modality)
            bias: tuple[float, ...] | None = None
            if kind is Modality.GYRO and ini.gyro_bias_rad_s is not None:
                bias = tuple(ini.gyro_bias_rad_s)
            elif kind is Modality.ACCEL and ini.accel_bias_m_s2 is not None:
                bias = tuple(ini.accel_bias_m_s2)
            elif kind is Modality.TWIST and ini.twist_bias is not None:
                bias = tuple(ini.twist_bias)
            guess = InitialGuess(
                translation=_vec3(ini.translation),
                rotation_wxyz=_vec4(rot),
                time_offset_s=guesses[name] if guesses[name] is not None else None,
                bias=bias,
                world_translation=_vec3(ini.world_translation),
                world_rotation_wxyz=_vec4(ini.world_rotation_wxyz),
            )
            if name == setup.reference and guess.time_offset_s is None:
                guess = replace(guess, time_offset_s=0.0)
            has_time = "time_offset" in est
            if not has_time and guess.time_offset_s is None:
                guess = replace(guess, time_offset_s=0.0)
            walk: tuple[float, ...] | None = None
            if s.modality == "imu":
                density = (
                    s.gyro_bias_random_walk if kind is Modality.GYRO else s.accel_bias_random_walk
                )
                walk = None if density is None else (density,)
            elif s.bias_random_walk is not None:
                walk = tuple(s.bias_random_walk)
            specs[core] = SensorSpec(
                modality=kind,
                rigid_with=leader_rigid if i == 0 else parts[name][0],
                estimate_rotation="rotation" in est,
                estimate_translation="translation" in est,
                estimate_time_offset=has_time,
                estimate_bias=("bias" in est) if kind.value in ("gyro", "accel", "twist") else None,
                initial=guess,
                noise_std=noise_std[core],
                estimate_world_frame="world_frame" in est,
                bias_random_walk=walk,
                bias_knot_spacing_s=s.bias_knot_spacing_s,
                known_translation_axes=tuple("xyz".index(a) for a in s.known_translation),
            )
    o = setup.options
    options = CalibrationOptions(
        spline_order=o.spline_order,
        knot_spacings_s=tuple(o.knot_spacings_s),
        cv_block_s=o.cv_block_s,
        cv_rel_tol=o.cv_rel_tol,
        cv_exhaustive=o.cv_exhaustive,
        max_iterations=o.max_iterations,
        cv_max_iterations=o.cv_max_iterations,
        rel_tolerance=o.rel_tolerance,
        cv_rel_tolerance=o.cv_rel_tolerance,
        cal_step_tolerance=o.cal_step_tolerance,
        gravity_m_s2=o.gravity_m_s2,
        estimate_gravity=o.estimate_gravity,
        max_time_offset_s=search_width if search_width > 0 else 5.0,
        init_time_offsets=search_width > 0,
        xcorr_dt_s=o.xcorr_dt_s,
        warn_rotation_std_deg=o.warn_rotation_std_deg,
        warn_translation_std_m=o.warn_translation_std_m,
        warn_time_offset_std_s=o.warn_time_offset_std_s,
        warn_rotation_rate_rad_s=o.warn_rotation_rate_rad_s,
        warn_gyro_bias_std_rad_s=o.warn_gyro_bias_std_rad_s,
        warn_accel_bias_std_m_s2=o.warn_accel_bias_std_m_s2,
        threads=o.threads,
        uncertainty=o.uncertainty,
    )
    calib = CalibrationProblem(ref_core, specs, options)
    try:
        calib.validate()
    except CalibrationError as err:
        raise ConfigError(f"{loaded.document.root}: {err}") from None
    return BoundSetup(loaded, calib, series, parts, streams, shifts, (lo_ns, hi_ns), notes, ref_t0)


def _leader(setup: CalibrationSetup, name: str) -> str:
    """The sensor at the end of ``name``'s rigid_with chain (validated: no cycles)."""
    seen = {name}
    while (nxt := setup.sensors[name].rigid_with) is not None and nxt not in seen:
        seen.add(nxt)
        name = nxt
    return name


def _estimated(s: SensorSetup, is_reference: bool) -> frozenset[str]:
    est: frozenset[str]
    if s.estimate is not None:
        est = frozenset(s.estimate)
    else:
        est = OBSERVABLE[s.modality] - {"world_frame"}
    if is_reference:
        est = est - {"rotation", "translation", "time_offset"}
    return est


def _vec3(v: tuple[float, ...] | None) -> tuple[float, float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]), float(v[2]))


def _vec4(v: tuple[float, ...] | None) -> tuple[float, float, float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]), float(v[2]), float(v[3]))


def apply_offset_shifts(
    result: CalibrationResult, shifts_s: Mapping[str, float]
) -> CalibrationResult:
    """The result with each sensor's time offset relative to the recording's own stamps: the
    shift applied before the calibration (the centre of its search window) is added back."""
    if not any(shifts_s.values()):
        return result
    sensors = {
        n: replace(s, time_offset_s=s.time_offset_s + shifts_s.get(n, 0.0))
        for n, s in result.sensors.items()
    }
    points: list[CrossValidationPoint] = []
    for p in result.cross_validation:
        cal = {
            n: {**c, "time_offset_s": float(c["time_offset_s"]) + shifts_s.get(n, 0.0)}
            for n, c in p.calibration.items()
        }
        points.append(replace(p, calibration=cal))
    return replace(result, sensors=sensors, cross_validation=tuple(points))
