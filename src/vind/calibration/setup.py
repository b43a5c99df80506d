"""The calibration configuration of ``vind calibrate``: a human-readable YAML file → a problem.

A file names the sensors, each bound to a recording stream, the reference sensor, what to
estimate or keep fixed, initial guesses, noise and solver options (docs/calibration.md, "Using
vind calibrate")::

    version: 1
    reference: imu0
    window_s: [0.0, 60.0]          # optional: seconds from the reference's first sample
    sensors:
      imu0:
        modality: imu              # imu0#gyro + imu0#accel
        noise: {sensor_yaml: imu0/sensor.yaml}
      vicon0:
        modality: pose3d           # vicon0#pose
        noise: {std: [0.001, 0.001, 0.001, 0.0017, 0.0017, 0.0017]}
        estimate: [rotation, translation, time_offset]
        initial: {time_offset_s: 0.0, time_offset_search_s: 1.0}
    options: {knot_spacings_s: [0.2, 0.1, 0.05]}

:func:`load_setup` reads and validates a file with the machinery of :mod:`vind.config.source`:
every problem at once, each ``file:line:col: key.path: expected ..., got ...``, in a
:class:`~vind.errors.ConfigError`. :func:`bind_setup` then binds it to a recording (streams,
noise from the recording or a sensor.yaml, the time window) and builds the
:class:`~vind.calibration.CalibrationProblem`; problems found there (an unknown stream, a
missing sensor.yaml, a stream without covariances) point into the file too.
:func:`apply_offset_shifts` turns a result of the shifted problem back into stamps of the
recording (see ``initial.time_offset_search_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import numpy as np
from annotated_types import Ge, Gt, Le
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from vind.calibration.problem import (
    CalibrationOptions,
    CalibrationProblem,
    InitialGuess,
    SensorSpec,
)
from vind.calibration.result import CalibrationResult, CrossValidationPoint
from vind.calibration.series import Modality, SensorSeries, series_from_batch
from vind.config.source import Document, Problem, child, config_error, load_document, sort_problems
from vind.config.text import EXPECTED_OF_ERROR_TYPE, KeyPath, one_of, show, suggestion
from vind.errors import CalibrationError, ConfigError
from vind.geometry import quat_from_euler_zyx
from vind.msg import MessageBatch

__all__ = [
    "BoundSetup",
    "CalibrationSetup",
    "LoadedSetup",
    "SensorSetup",
    "apply_offset_shifts",
    "bind_setup",
    "load_setup",
    "load_setup_text",
]

# --- the schema -------------------------------------------------------------------------------

Number = Annotated[float, Field(strict=True)]
PositiveNumber = Annotated[float, Field(strict=True), Gt(0)]
NonNegativeNumber = Annotated[float, Field(strict=True), Ge(0)]
PositiveInt = Annotated[int, Field(strict=True), Gt(0)]
Bool = Annotated[bool, Field(strict=True)]
Text = Annotated[str, Field(strict=True)]

ModalityName = Literal["imu", "gyro", "accel", "pose3d", "position", "twist"]
Quantity = Literal["rotation", "translation", "time_offset", "bias", "world_frame"]

#: Stream suffix each modality reads (an imu reads two).
STREAM_PARTS: dict[str, tuple[str, ...]] = {
    "imu": ("gyro", "accel"),
    "gyro": ("gyro",),
    "accel": ("accel",),
    "pose3d": ("pose",),
    "position": ("pose",),
    "twist": ("twist",),
}


def _length(n: int) -> AfterValidator:
    def check(value: tuple[float, ...]) -> tuple[float, ...]:
        if len(value) != n:
            raise ValueError(f"expected a list of {n} numbers, got {show(list(value))}")
        return value

    return AfterValidator(check)


def _non_empty(value: tuple[Any, ...]) -> tuple[Any, ...]:
    if not value:
        raise ValueError("expected a non-empty list, got []")
    return value


def _unit_quaternion(value: tuple[float, ...]) -> tuple[float, ...]:
    norm = math.sqrt(sum(c * c for c in value))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(
            f"expected a unit quaternion [w, x, y, z] (norm within 0.001 of 1), got "
            f"{show(list(value))} of norm {norm:.6g}"
        )
    return tuple(c / norm for c in value)


def _window(value: tuple[float, ...]) -> tuple[float, ...]:
    if len(value) != 2 or not value[0] < value[1]:
        raise ValueError(f"expected [start, end] with start < end (s), got {show(list(value))}")
    return value


Vector3 = Annotated[tuple[Number, ...], _length(3)]
Quaternion = Annotated[tuple[Number, ...], _length(4), AfterValidator(_unit_quaternion)]
PositiveVector = Annotated[tuple[PositiveNumber, ...], AfterValidator(_non_empty)]
Window = Annotated[tuple[NonNegativeNumber, ...], AfterValidator(_window)]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


class NoiseSetup(_Model):
    """Measurement noise of a sensor, in one of these forms (exactly one)."""

    from_recording: Bool | None = Field(
        default=None,
        description="true: each message's own covariance (an ASL IMU's comes from its "
        "sensor.yaml); the default when no other form is given.",
    )
    std: PositiveVector | None = Field(
        default=None,
        description="Standard deviation per residual component: pose3d x y z (m) then rotation "
        "x y z (rad, sensor frame); position x y z; twist vx vy vz wx wy wz; gyro, accel: 3.",
    )
    gyro_std_rad_s: PositiveVector | None = Field(
        default=None, description="imu: gyro std per sample and axis (rad/s), with accel_std_m_s2."
    )
    accel_std_m_s2: PositiveVector | None = Field(
        default=None, description="imu: accel std per sample and axis (m/s²), with gyro_std_rad_s."
    )
    gyro_noise_density: PositiveNumber | None = Field(
        default=None,
        description="imu/gyro: white-noise density (rad/s/√Hz); std = density·√rate.",
    )
    accel_noise_density: PositiveNumber | None = Field(
        default=None, description="imu/accel: white-noise density (m/s²/√Hz)."
    )
    rate_hz: PositiveNumber | None = Field(
        default=None,
        description="Rate for the noise densities (Hz); null = measured from the stamps.",
    )
    sensor_yaml: Text | None = Field(
        default=None,
        description="imu/gyro/accel: an ASL sensor.yaml with rate_hz and the noise densities; "
        "relative to the recording folder (or to this file).",
    )


class InitialSetup(_Model):
    """Initial guesses (fixed values for quantities not estimated)."""

    translation: Vector3 | None = Field(
        default=None, description="Lever arm t of T_body_sensor (m); null = 0."
    )
    rotation_wxyz: Quaternion | None = Field(
        default=None, description="Rotation of T_body_sensor (w, x, y, z); null = from the data."
    )
    rotation_euler_zyx_deg: Vector3 | None = Field(
        default=None, description="The rotation as [yaw, pitch, roll] (deg), R = Rz Ry Rx."
    )
    time_offset_s: Number | None = Field(
        default=None,
        description="Added to the sensor's stamps to put them on the reference clock (s).",
    )
    time_offset_search_s: NonNegativeNumber | None = Field(
        default=None,
        description="Cross-correlate the clocks within time_offset_s ± this (s); 0 = start at "
        "time_offset_s. Default 5 s without time_offset_s, 0 with it. The widest window of all "
        "sensors applies to every searched sensor.",
    )
    gyro_bias_rad_s: Vector3 | None = Field(default=None, description="imu/gyro bias (rad/s).")
    accel_bias_m_s2: Vector3 | None = Field(default=None, description="imu/accel bias (m/s²).")
    twist_bias: Annotated[tuple[Number, ...], _length(6)] | None = Field(
        default=None, description="twist bias: vx vy vz (m/s), wx wy wz (rad/s)."
    )
    world_translation: Vector3 | None = Field(
        default=None, description="world_frame: T_world_sensorframe translation (m)."
    )
    world_rotation_wxyz: Quaternion | None = Field(
        default=None, description="world_frame: T_world_sensorframe rotation (w, x, y, z)."
    )


class SensorSetup(_Model):
    """One sensor to calibrate."""

    modality: ModalityName = Field(
        description="What it measures: imu (gyro + accel, one frame and clock), gyro, accel, "
        "pose3d, position or twist."
    )
    stream: Text | None = Field(
        default=None,
        description="Recording stream: '<source>' (the part follows from the modality: "
        "#gyro/#accel, #pose, #twist) or '<source>#<part>'; null = the sensor's name.",
    )
    rigid_with: Text | None = Field(
        default=None, description="Another sensor whose frame and clock this one shares."
    )
    noise: NoiseSetup = Field(default=NoiseSetup(), description="Measurement noise.")
    estimate: tuple[Quantity, ...] | None = Field(
        default=None,
        description="What to estimate, of rotation, translation, time_offset, bias, world_frame; "
        "the others stay at their initial values. null = every observable quantity (not "
        "world_frame); the reference's extrinsic and clock are always fixed.",
    )
    initial: InitialSetup = Field(default=InitialSetup(), description="Initial guesses.")


class OptionsSetup(_Model):
    """Solver and model-selection options (see CalibrationOptions)."""

    knot_spacings_s: PositiveVector = Field(
        default=(0.2, 0.1, 0.05, 0.025),
        description="Candidate knot spacings (s) for cross-validation; one value skips it.",
    )
    spline_order: Annotated[int, Field(strict=True), Ge(3), Le(6)] = Field(
        default=4, description="B-spline order (4 = cubic)."
    )
    cv_block_s: PositiveNumber | None = Field(default=None, description="CV block length (s).")
    cv_rel_tol: NonNegativeNumber = Field(default=0.02, description="CV improvement needed.")
    cv_exhaustive: Bool = Field(default=False, description="Evaluate every candidate spacing.")
    max_iterations: PositiveInt = Field(default=30, description="LM iterations of the final fit.")
    cv_max_iterations: PositiveInt = Field(default=12, description="LM iterations per CV fit.")
    rel_tolerance: PositiveNumber = Field(default=1e-7, description="Relative cost decrease.")
    cv_rel_tolerance: PositiveNumber = Field(default=1e-5, description="The same for CV fits.")
    cal_step_tolerance: PositiveNumber = Field(default=1e-5, description="Calibration step.")
    gravity_m_s2: PositiveNumber = Field(default=9.80665, description="Gravity magnitude.")
    estimate_gravity: Bool = Field(default=True, description="Estimate gravity's direction.")
    xcorr_dt_s: PositiveNumber = Field(default=0.005, description="Cross-correlation grid (s).")
    threads: PositiveInt = Field(default=2, description="Threads evaluating the sensors.")
    warn_rotation_std_deg: PositiveNumber = Field(default=0.5, description="Warning limit.")
    warn_translation_std_m: PositiveNumber = Field(default=0.01, description="Warning limit.")
    warn_time_offset_std_s: PositiveNumber = Field(default=0.002, description="Warning limit.")
    warn_rotation_rate_rad_s: PositiveNumber = Field(default=0.1, description="Warning limit.")
    warn_gyro_bias_std_rad_s: PositiveNumber = Field(default=0.005, description="Warning limit.")
    warn_accel_bias_std_m_s2: PositiveNumber = Field(default=0.05, description="Warning limit.")


class ReportSetup(_Model):
    """What the report (--report) shows."""

    window_s: Window | None = Field(
        default=None,
        description="Time window of raw_vs_calibrated.png, s from the reference's first sample "
        "in the data used (the start of window_s); null = 5 s in the middle.",
    )


class CalibrationSetup(_Model):
    """A calibration configuration file (validated; positions are kept by load_setup)."""

    version: Literal[1] = Field(default=1, description="Schema version (only 1).")
    reference: Text = Field(
        description="The sensor that defines the body frame and the reference clock."
    )
    window_s: Window | None = Field(
        default=None,
        description="Part of the recording to use: [start, end], s from the reference's first "
        "sample; null = all of it.",
    )
    sensors: dict[Text, SensorSetup] = Field(description="The sensors, by name.")
    options: OptionsSetup = Field(default=OptionsSetup(), description="Solver options.")
    report: ReportSetup = Field(default=ReportSetup(), description="Report options.")


# --- loading ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LoadedSetup:
    """A validated setup with the positions of its file (for problems found when binding)."""

    setup: CalibrationSetup
    document: Document
    path: Path | None

    def problem(self, path: KeyPath, message: str) -> str:
        return str(self.document.problem(path, message))


def load_setup(path: str | Path) -> LoadedSetup:
    """Read and validate a calibration configuration file.

    Raises:
        ConfigError: every problem of the file, each ``file:line:col: key.path: ...``.
    """
    name = str(path)
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(
            f"{name}:1:1: expected an existing calibration configuration file, got {name!r}"
        ) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{name}:1:1: expected a readable file: {err}") from None
    return _load(text, name, file.parent, file.resolve())


def load_setup_text(
    text: str, name: str = "<string>", *, base_dir: str | Path | None = None
) -> LoadedSetup:
    """Like :func:`load_setup` for YAML text (``name`` stands for the file in messages)."""
    return _load(text, name, Path(base_dir) if base_dir is not None else Path(), None)


def _load(text: str, name: str, base_dir: Path, path: Path | None) -> LoadedSetup:
    doc, problems = load_document(text, name, base_dir, path=path, keep_extends=False)
    setup: CalibrationSetup | None = None
    if not doc.broken:
        try:
            setup = CalibrationSetup.model_validate(doc.data)
        except ValidationError as err:
            problems.extend(_from_validation(err, doc))
        problems.extend(_cross_check(doc))
    if problems or setup is None:
        lines = [str(p) for p in sort_problems(doc, problems)]
        raise config_error(lines, "calibration configuration")
    return LoadedSetup(setup, doc, path)


# --- pydantic errors → problems ---------------------------------------------------------------


def _unwrap(annotation: Any) -> Any:
    """Strip Annotated and Optional."""
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            annotation = get_args(annotation)[0]
            continue
        args = get_args(annotation)
        if args and type(None) in args and origin is not Literal:
            rest = [a for a in args if a is not type(None)]
            if len(rest) == 1:
                annotation = rest[0]
                continue
        return annotation


def _annotation_at(path: KeyPath) -> Any:
    """The (unwrapped) annotation of the value at ``path`` in the schema, or None."""
    node: Any = CalibrationSetup
    for part in path:
        node = _unwrap(node)
        if isinstance(node, type) and issubclass(node, BaseModel):
            if not isinstance(part, str) or part not in node.model_fields:
                return None
            node = node.model_fields[part].annotation
        elif get_origin(node) is dict:
            node = get_args(node)[1]
        elif get_origin(node) in (tuple, list):
            node = get_args(node)[0]
        else:
            return None
    return _unwrap(node)


def _from_validation(err: ValidationError, doc: Document) -> list[Problem]:
    out: list[Problem] = []
    for e in err.errors(include_url=False):
        path: list[str | int] = []
        at_key = False
        node: Any = doc.data
        for part in e["loc"]:
            found, item = child(node, part)
            if found:
                node = item
                path.append(part)
            elif part == "[key]":
                at_key = True
            elif e["type"] == "missing":
                path.append(part)
            # else: a validator tag (function-after, ...): not part of the data's path
        kp = tuple(path)
        if doc.is_invalid(kp):
            continue
        message = _message(e, kp)
        out.append(doc.problem(kp, message, at_key=at_key or e["type"] == "extra_forbidden"))
    return out


def _message(e: Any, path: KeyPath) -> str:
    kind: str = e["type"]
    value = e.get("input")
    ctx = e.get("ctx") or {}
    got = show(value)
    if kind == "missing":
        return "missing required option"
    if kind == "extra_forbidden":
        parent = _annotation_at(path[:-1])
        names = (
            list(parent.model_fields)
            if isinstance(parent, type) and issubclass(parent, BaseModel)
            else []
        )
        hint = suggestion(str(path[-1]), names)
        if hint:
            return f"unknown option{hint}"
        return f"unknown option, expected one of {', '.join(names)}" if names else "unknown option"
    if kind == "literal_error":
        annotation = _annotation_at(path)
        values: tuple[Any, ...] = get_args(annotation) if get_origin(annotation) is Literal else ()
        if not values:
            return f"expected {ctx.get('expected', 'another value')}, got {got}"
        hint = suggestion(value, [str(v) for v in values]) if isinstance(value, str) else ""
        return f"expected one of {one_of(values)}, got {got}{hint}"
    number = "integer" if _annotation_at(path) is int else "number"
    a_number = "an integer" if number == "integer" else "a number"
    if kind == "greater_than":
        if ctx.get("gt") == 0:
            return f"expected a positive {number}, got {got}"
        return f"expected {a_number} > {ctx.get('gt')}, got {got}"
    if kind == "greater_than_equal":
        if ctx.get("ge") == 0:
            return f"expected a non-negative {number}, got {got}"
        return f"expected {a_number} >= {ctx.get('ge')}, got {got}"
    if kind == "less_than_equal":
        return f"expected {a_number} <= {ctx.get('le')}, got {got}"
    if kind in {"value_error", "assertion_error"}:
        return str(e["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if kind in EXPECTED_OF_ERROR_TYPE:
        if kind in {"model_type", "dict_type", "model_attributes_type"} and value is None:
            return "expected a mapping, got null (an empty section: remove it or fill it in)"
        return f"expected {EXPECTED_OF_ERROR_TYPE[kind]}, got {got}"
    return f"{e['msg']}, got {got}"


# --- cross-checks -----------------------------------------------------------------------------

#: What each modality can estimate.
_OBSERVABLE: dict[str, frozenset[str]] = {
    "imu": frozenset({"rotation", "translation", "time_offset", "bias"}),
    "gyro": frozenset({"rotation", "time_offset", "bias"}),
    "accel": frozenset({"rotation", "translation", "time_offset", "bias"}),
    "pose3d": frozenset({"rotation", "translation", "time_offset", "world_frame"}),
    "position": frozenset({"translation", "time_offset", "world_frame"}),
    "twist": frozenset({"rotation", "translation", "time_offset", "bias"}),
}
_NOISE_FORMS = {
    "from_recording": ("from_recording",),
    "std": ("std",),
    "std per part": ("gyro_std_rad_s", "accel_std_m_s2"),
    "densities": ("gyro_noise_density", "accel_noise_density"),
    "sensor_yaml": ("sensor_yaml",),
}


def _dict(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else {}


def _cross_check(doc: Document) -> list[Problem]:
    """Checks between options (positions from ``doc``); only looks at well-typed values."""
    out: list[Problem] = []
    data = _dict(doc.data)
    sensors = _dict(data.get("sensors"))
    names = list(sensors)
    ref = data.get("reference")
    if isinstance(ref, str) and sensors and ref not in sensors:
        out.append(
            doc.problem(
                ("reference",),
                f"expected one of the sensors ({', '.join(names)}), got {ref!r}"
                + suggestion(ref, names),
            )
        )
    for name, raw in sensors.items():
        s = _dict(raw)
        base: KeyPath = ("sensors", name)
        modality = s.get("modality")
        mod = modality if modality in STREAM_PARTS else None
        rigid = s.get("rigid_with")
        if isinstance(rigid, str):
            if rigid == name:
                out.append(
                    doc.problem((*base, "rigid_with"), "expected another sensor, got itself")
                )
            elif rigid not in sensors:
                out.append(
                    doc.problem(
                        (*base, "rigid_with"),
                        f"expected one of the sensors ({', '.join(names)}), got {rigid!r}"
                        + suggestion(rigid, [n for n in names if n != name]),
                    )
                )
        est = s.get("estimate")
        if mod is not None and isinstance(est, list):
            for i, q in enumerate(est):
                if isinstance(q, str) and q in get_args(Quantity) and q not in _OBSERVABLE[mod]:
                    out.append(
                        doc.problem(
                            (*base, "estimate", i),
                            f"expected one of {one_of(sorted(_OBSERVABLE[mod]))} for a {mod} "
                            f"sensor (a {mod} sensor cannot observe its {q.replace('_', ' ')}), "
                            f"got {q!r}",
                        )
                    )
                if name == ref and q in ("rotation", "translation", "time_offset"):
                    out.append(
                        doc.problem(
                            (*base, "estimate", i),
                            "expected no rotation, translation or time_offset for the reference "
                            f"(it defines the body frame and the clock), got {q!r}",
                        )
                    )
        noise = _dict(s.get("noise"))
        given = [k for k, v in noise.items() if v is not None and k != "rate_hz"]
        forms = [f for f, keys in _NOISE_FORMS.items() if any(k in given for k in keys)]
        npath: KeyPath = (*base, "noise")
        if len(forms) > 1:
            out.append(
                doc.problem(
                    npath,
                    f"expected one form of noise (from_recording, std, gyro_std_rad_s + "
                    f"accel_std_m_s2, gyro_noise_density + accel_noise_density, or "
                    f"sensor_yaml), got {' and '.join(given)}",
                )
            )
        elif forms and mod is not None:
            form = forms[0]
            dim = Modality(mod).dim if mod != "imu" else 0
            if form == "std" and mod == "imu":
                out.append(
                    doc.problem(
                        (*npath, "std"),
                        "expected gyro_std_rad_s and accel_std_m_s2 (or noise densities) for an "
                        "imu, got std",
                    )
                )
            elif form == "std" and isinstance(noise.get("std"), list) and len(noise["std"]) != dim:
                out.append(
                    doc.problem(
                        (*npath, "std"),
                        f"expected {dim} standard deviations for a {mod} sensor, got "
                        f"{len(noise['std'])}",
                    )
                )
            elif form in ("std per part", "densities", "sensor_yaml") and mod not in (
                "imu",
                "gyro",
                "accel",
            ):
                out.append(
                    doc.problem(
                        (*npath, given[0]),
                        f"expected std or from_recording for a {mod} sensor, got {given[0]}",
                    )
                )
            elif form in ("std per part", "densities"):
                keys = dict(zip(("gyro", "accel"), _NOISE_FORMS[form], strict=True))
                wanted = ["gyro", "accel"] if mod == "imu" else [mod]
                for part in ("gyro", "accel"):
                    k = keys[part]
                    if part in wanted and noise.get(k) is None:
                        out.append(doc.problem(npath, f"missing {k} (expected with {given[0]})"))
                    if part not in wanted and noise.get(k) is not None:
                        out.append(
                            doc.problem((*npath, k), f"expected no {k} for a {mod} sensor, got one")
                        )
                for part in wanted:
                    v = noise.get(keys[part])
                    if form == "std per part" and isinstance(v, list) and len(v) != 3:
                        out.append(
                            doc.problem(
                                (*npath, keys[part]),
                                f"expected 3 standard deviations (x, y, z), got {len(v)}",
                            )
                        )
        ini = _dict(s.get("initial"))
        ipath: KeyPath = (*base, "initial")
        if ini.get("rotation_wxyz") is not None and ini.get("rotation_euler_zyx_deg") is not None:
            out.append(
                doc.problem(
                    (*ipath, "rotation_euler_zyx_deg"),
                    "expected at most one of rotation_wxyz, rotation_euler_zyx_deg, got both",
                )
            )
        if mod is not None:
            allowed = {
                "gyro_bias_rad_s": ("imu", "gyro"),
                "accel_bias_m_s2": ("imu", "accel"),
                "twist_bias": ("twist",),
                "world_translation": ("pose3d", "position"),
                "world_rotation_wxyz": ("pose3d", "position"),
            }
            for key, mods in allowed.items():
                if ini.get(key) is not None and mod not in mods:
                    out.append(
                        doc.problem(
                            (*ipath, key),
                            f"expected no {key} for a {mod} sensor (only {', '.join(mods)}), "
                            "got one",
                        )
                    )
        if isinstance(rigid, str) and rigid in sensors and name == ref:
            out.append(
                doc.problem(
                    (*base, "rigid_with"),
                    "expected no rigid_with for the reference (it defines the frame), got one",
                )
            )
    # rigid_with cycles
    for name in names:
        seen = [name]
        cur = name
        while True:
            nxt = _dict(sensors.get(cur)).get("rigid_with")
            if not isinstance(nxt, str) or nxt not in sensors or nxt == cur:
                break
            if nxt in seen:
                if nxt == name:
                    out.append(
                        doc.problem(
                            ("sensors", name, "rigid_with"),
                            "expected no cycle of rigid_with, got " + " -> ".join([*seen, nxt]),
                        )
                    )
                break
            seen.append(nxt)
            cur = nxt
    # the reference must see rotation
    if isinstance(ref, str) and ref in sensors:
        mod = _dict(sensors[ref]).get("modality")
        if mod in ("accel", "position"):
            out.append(
                doc.problem(
                    ("sensors", ref, "modality"),
                    "expected a reference that sees rotation (imu, gyro, pose3d or twist), got "
                    f"{mod!r}",
                )
            )
    return out


# --- binding to a recording -------------------------------------------------------------------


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
        est = _OBSERVABLE[s.modality] - {"world_frame"}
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
