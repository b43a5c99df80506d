"""Reading a calibration configuration file: YAML with positions, schema validation and the
cross-checks, every problem at once.

:func:`load_setup` reads and validates a file with the configuration loader's toolkit
(:mod:`vind.config.source`, :mod:`vind.config.text`): every problem at once, each
``file:line:col: key.path: expected ..., got ...``, in a :class:`~vind.errors.ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import BaseModel, ValidationError

from vind.calibration.io.schema import OBSERVABLE, STREAM_PARTS, CalibrationSetup, Quantity
from vind.calibration.series import Modality
from vind.config.source import Document, Problem, child, config_error, load_document, sort_problems
from vind.config.text import EXPECTED_OF_ERROR_TYPE, KeyPath, one_of, show, suggestion
from vind.errors import ConfigError

__all__ = ["LoadedSetup", "load_setup", "load_setup_text"]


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
                if isinstance(q, str) and q in get_args(Quantity) and q not in OBSERVABLE[mod]:
                    out.append(
                        doc.problem(
                            (*base, "estimate", i),
                            f"expected one of {one_of(sorted(OBSERVABLE[mod]))} for a {mod} "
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
