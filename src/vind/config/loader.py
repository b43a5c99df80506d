"""Loading: YAML file -> merged data -> validated, cross-checked :class:`VindConfig`.

Every problem of a file is collected before anything is raised, and each names the file, line,
column and key path, and says what was expected and what came::

    robot.yaml:14:12: parameters.sensors.imu0.rate_hz: expected a positive number, got -100

Problems in a base file (``extends``) point into that base file.
"""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

from pydantic import BaseModel, TypeAdapter, ValidationError

from vind.config.checks import Parts, cross_check
from vind.config.fields import PATTERN_TEXT, QUATERNION_NORMALISE_TOL, QUATERNION_REJECT_TOL
from vind.config.options import annotation_at, type_text, unwrap_annotation
from vind.config.schema import (
    FilterParams,
    FilterTopology,
    SensorParams,
    SensorTopology,
    VindConfig,
)
from vind.config.source import (
    Document,
    Mark,
    NotUtf8Error,
    Problem,
    child,
    config_error,
    load_document,
    read_config_text,
    sort_problems,
)
from vind.config.system import SecurityConfig, TransportConfig
from vind.config.text import EXPECTED_OF_ERROR_TYPE, KeyPath, one_of, show, suggest, suggestion

__all__ = [
    "check_config",
    "config_document",
    "load_config",
    "load_config_text",
    "resolve_config",
    "try_load_config",
    "validate_document",
]

log = logging.getLogger("vind.config")

_CHECKED = {"vind.config.checked": True}


def load_config(path: str | Path) -> VindConfig:
    """Load, merge (``extends``), validate and cross-check the configuration file ``path``.

    Raises:
        ConfigError: with one line per problem in ``problems``, all problems of the file(s).
    """
    config, problems = _load_path(path)
    if config is None:
        raise config_error(problems)
    return config


def load_config_text(
    text: str, name: str = "<string>", *, base_dir: str | Path | None = None
) -> VindConfig:
    """Like :func:`load_config` for YAML text; ``name`` stands for the file in messages.

    Args:
        text: the YAML text.
        name: file name used in problem messages.
        base_dir: directory relative ``extends`` are resolved against (default: the current
            directory).

    Raises:
        ConfigError: with one line per problem.
    """
    doc, problems = load_document(text, name, Path(base_dir) if base_dir is not None else Path())
    config, more = validate_document(doc)
    problems = sort_problems(doc, [*problems, *more])
    if config is None or problems:
        raise config_error([str(p) for p in problems])
    return _anchored(config, Path(base_dir) if base_dir is not None else Path())


def check_config(path: str | Path) -> list[str]:
    """Every problem of the configuration file ``path`` as a line; empty when it is valid."""
    _, problems = _load_path(path)
    return problems


def try_load_config(path: str | Path) -> tuple[VindConfig | None, list[str]]:
    """(config, []) for a valid file, (None, every problem as a line) otherwise."""
    return _load_path(path)


def config_document(path: str | Path) -> Document:
    """The merged YAML document of ``path`` (its bases merged in), with the position of every
    key and value: for problems found after loading (``vind config check``'s driver and device
    checks) to point at their file:line:col."""
    return _read(path)[0]


def resolve_config(path: str | Path) -> tuple[VindConfig, tuple[str, ...]]:
    """The configuration of ``path`` and the files merged into it (``path`` first, then bases).

    Raises:
        ConfigError: with one line per problem.
    """
    doc, problems = _read(path)
    config, more = validate_document(doc)
    lines = [str(p) for p in sort_problems(doc, [*problems, *more])]
    if config is None or lines:
        raise config_error(lines)
    return _anchored(config, Path(path).parent), tuple(doc.files)


# ---------------------------------------------------------------------------------------------


def _anchored(config: VindConfig, base_dir: Path) -> VindConfig:
    """``security.keys_dir`` resolved against the configuration file's folder, as documented:
    a node started from another working directory must find the same keys."""
    keys = Path(config.security.keys_dir)
    if keys.is_absolute():
        return config
    security = config.security.model_copy(update={"keys_dir": str((base_dir / keys).absolute())})
    return config.model_copy(update={"security": security})


def _read(path: str | Path) -> tuple[Document, list[Problem]]:
    name = str(path)
    file = Path(path)
    try:
        text = read_config_text(file)
    except FileNotFoundError:
        doc = Document({}, root=Mark(name, 1, 1), files=[name], broken=True)
        return doc, [doc.problem((), f"expected an existing configuration file, got {name!r}")]
    except (OSError, ValueError) as err:
        doc = Document({}, root=Mark(name, 1, 1), files=[name], broken=True)
        if isinstance(err, NotUtf8Error):
            at = Mark(name, err.line, err.col)
            return doc, [Problem(at, (), f"expected a readable configuration file: {err}")]
        return doc, [doc.problem((), f"expected a readable configuration file: {err}")]
    return load_document(text, name, file.parent, path=file.resolve())


def _load_path(path: str | Path) -> tuple[VindConfig | None, list[str]]:
    doc, problems = _read(path)
    config, more = validate_document(doc)
    lines = [str(p) for p in sort_problems(doc, [*problems, *more])]
    if config is None or lines:
        return None, lines
    return _anchored(config, Path(path).parent), lines


def validate_document(doc: Document) -> tuple[VindConfig | None, list[Problem]]:
    """Validate merged data: schema problems, then cross-check problems, all of them.

    A broken document (a file that could not be read or parsed) is not validated: the reading
    problems are the ones to fix first. Quaternions normalised on the way are logged as warnings
    on ``vind.config``.
    """
    problems: list[Problem] = []
    config: VindConfig | None = None
    if doc.broken:
        return None, problems
    try:
        config = VindConfig.model_validate(doc.data, context=_CHECKED)
    except ValidationError as err:
        problems.extend(_from_validation(err, doc, ()))
    if _skeleton_ok(doc):
        for finding in cross_check(_parts(doc)):
            problems.append(doc.problem(finding.path, finding.message, at_key=finding.at_key))
    if not problems:
        _warn_quaternions(doc)
    return (config if not problems else None), problems


def _skeleton_ok(doc: Document) -> bool:
    """Both parts are mappings of mappings: cross-checking them makes sense."""
    for part in ("topology", "parameters"):
        if not isinstance(doc.get((part,)), dict):
            return False
        for kind in ("sensors", "filters"):
            value = doc.get((part, kind), {})
            if not isinstance(value, dict):
                return False
    return True


def _section(doc: Document, path: KeyPath) -> dict[str, Any]:
    value = doc.get(path)
    return value if isinstance(value, dict) else {}


@functools.cache
def _field_adapter(model: type[BaseModel], name: str) -> TypeAdapter[Any]:
    info = model.model_fields[name]
    annotated: Any = Annotated[info.annotation, info]
    return TypeAdapter(annotated)


def _partial(model: type[BaseModel], raw: Any) -> tuple[BaseModel | None, frozenset[str]]:
    """``raw`` validated as ``model``, or field by field: (object, names of invalid fields).

    The object of a partly valid entry holds only its valid fields (and defaults); the
    cross-checks look only at fields not listed as invalid.
    """
    try:
        return model.model_validate(raw), frozenset()
    except ValidationError:
        pass
    if not isinstance(raw, dict):
        return None, frozenset()
    good: dict[str, Any] = {}
    bad: set[str] = set()
    for name, info in model.model_fields.items():
        if name not in raw:
            if info.is_required():
                bad.add(name)
            continue
        try:
            good[name] = _field_adapter(model, name).validate_python(raw[name])
        except ValidationError:
            bad.add(name)
    return model.model_construct(**good), frozenset(bad)


def _valid_items(
    doc: Document,
    path: KeyPath,
    model: type[BaseModel],
    section: str,
    invalid: dict[tuple[str, str], frozenset[str]],
) -> tuple[tuple[str, ...], dict[str, Any]]:
    raw = _section(doc, path)
    valid: dict[str, Any] = {}
    for name, value in raw.items():
        obj, bad = _partial(model, value)
        if obj is not None:
            valid[name] = obj
            if bad:
                invalid[(section, name)] = bad
    return tuple(raw), valid


def _valid_one(doc: Document, key: str, model: type[BaseModel]) -> Any:
    raw = doc.get((key,), {})
    try:
        return model.model_validate({} if raw is None else raw)
    except ValidationError:
        return None


def _parts(doc: Document) -> Parts:
    invalid: dict[tuple[str, str], frozenset[str]] = {}
    topo_sensors, sensor_topology = _valid_items(
        doc, ("topology", "sensors"), SensorTopology, "sensor_topology", invalid
    )
    param_sensors, sensor_params = _valid_items(
        doc, ("parameters", "sensors"), SensorParams, "sensor_params", invalid
    )
    topo_filters, filter_topology = _valid_items(
        doc, ("topology", "filters"), FilterTopology, "filter_topology", invalid
    )
    param_filters, filter_params = _valid_items(
        doc, ("parameters", "filters"), FilterParams, "filter_params", invalid
    )
    hosts = doc.get(("hosts",), {})
    return Parts(
        topology_sensor_names=topo_sensors,
        parameter_sensor_names=param_sensors,
        topology_filter_names=topo_filters,
        parameter_filter_names=param_filters,
        sensor_topology=sensor_topology,
        sensor_params=sensor_params,
        filter_topology=filter_topology,
        filter_params=filter_params,
        host_names=tuple(hosts) if isinstance(hosts, dict) else None if hosts else (),
        transport=_valid_one(doc, "transport", TransportConfig),
        security=_valid_one(doc, "security", SecurityConfig),
        invalid=invalid,
    )


def _warn_quaternions(doc: Document) -> None:
    sensors = _section(doc, ("parameters", "sensors"))
    for name in sensors:
        path: KeyPath = ("parameters", "sensors", name, "extrinsic", "rotation_wxyz")
        q = doc.get(path)
        if not isinstance(q, list) or not all(isinstance(c, int | float) for c in q):
            continue
        norm = math.sqrt(sum(float(c) ** 2 for c in q))
        if QUATERNION_NORMALISE_TOL < abs(norm - 1.0) <= QUATERNION_REJECT_TOL:
            log.warning(
                "%s: %s: quaternion of norm %.9g normalised to unit norm",
                doc.mark(path),
                ".".join(map(str, path)),
                norm,
            )


# ---------------------------------------------------------------------------------------------
# pydantic errors -> problems


def _split(
    loc: tuple[str | int, ...], data: Any, kind: str
) -> tuple[KeyPath, list[tuple[int, str]], bool]:
    """Key path in the data, union branch tags met (position, tag), and whether it is a key."""
    path: list[str | int] = []
    tags: list[tuple[int, str]] = []
    at_key = False
    node = data
    missing = object()
    for i, part in enumerate(loc):
        found, item = child(node, part) if node is not missing else (False, None)
        if found:
            path.append(part)
            node = item
        elif part == "[key]":
            at_key = True
        elif i == len(loc) - 1 and kind == "missing":
            path.append(part)
            node = missing
        elif isinstance(part, str) and node is not missing:
            tags.append((len(path), part))
        else:
            path.append(part)
            node = missing
    return tuple(path), tags, at_key


def _from_validation(err: ValidationError, doc: Document, prefix: KeyPath) -> list[Problem]:
    entries = []
    for e in err.errors(include_url=False):
        path, tags, at_key = _split((*prefix, *e["loc"]), doc.data, e["type"])
        if doc.is_invalid(path):
            continue  # the value could not be read: already reported
        entries.append((e, path, tags, at_key or e["type"] == "extra_forbidden"))

    # union branches: keep the branch that got furthest, or merge into one "expected a or b"
    out: list[Problem] = []
    groups: dict[KeyPath, list[tuple[Any, KeyPath, str]]] = {}
    for e, path, tags, at_key in entries:
        if not tags:
            key_problem = at_key and e["type"] != "extra_forbidden"
            out.append(doc.problem(path, _message(e, path, key_problem), at_key=at_key))
            continue
        where, tag = tags[0]
        groups.setdefault(path[:where], []).append((e, path, tag))
    for union_path, members in groups.items():
        depth: dict[str, int] = {}
        for _, path, tag in members:
            depth[tag] = max(depth.get(tag, 0), len(path) - len(union_path))
        best = max(depth.values())
        if best > 0:
            tag = next(t for t, d in depth.items() if d == best)
            for e, path, t in members:
                if t == tag:
                    out.append(doc.problem(path, _message(e, path, False)))
            continue
        wanted = []
        for e, _, _ in members:
            phrase = EXPECTED_OF_ERROR_TYPE.get(e["type"], "a valid value")
            if phrase not in wanted:
                wanted.append(phrase)
        got = show(members[0][0]["input"])
        out.append(doc.problem(union_path, f"expected {' or '.join(wanted)}, got {got}"))
    return out


def _is_int(path: KeyPath) -> bool:
    annotation = annotation_at(path)
    return annotation is not None and unwrap_annotation(annotation)[0] is int


def _message(e: Any, path: KeyPath, at_key: bool) -> str:
    kind: str = e["type"]
    value = e.get("input")
    ctx = e.get("ctx") or {}
    got = show(value)
    if at_key:
        key = path[-1] if path else value
        if kind == "string_pattern_mismatch":
            wanted = PATTERN_TEXT.get(ctx.get("pattern", ""), "a valid name")
            return f"expected {wanted}, got the key {show(key)}"
        return f"expected a valid key, got {show(key)}: {e['msg']}"
    if kind == "missing":
        annotation = annotation_at(path)
        text = type_text(annotation) if annotation is not None else "a value"
        return f"missing required option (expected: {text})"
    if kind == "extra_forbidden":
        parent = annotation_at(path[:-1])
        names: list[str] = []
        if parent is not None:
            base = unwrap_annotation(parent)[0]
            if isinstance(base, type) and issubclass(base, BaseModel):
                names = list(base.model_fields)
        key = str(path[-1])
        hint = suggestion(key, names)
        if hint:
            return f"unknown option{hint}"
        return f"unknown option, expected one of {', '.join(names)}" if names else "unknown option"
    if kind == "literal_error":
        annotation = annotation_at(path)
        values: tuple[Any, ...] = ()
        if annotation is not None:
            base = unwrap_annotation(annotation)[0]
            if get_origin(base) is Literal:
                values = get_args(base)
        if not values:
            return f"expected {ctx.get('expected', 'another value')}, got {got}"
        hint = ""
        if isinstance(value, str):
            best = suggest(value, [str(v) for v in values])
            hint = f", did you mean {best!r}?" if best is not None else ""
        return f"expected one of {one_of(values)}, got {got}{hint}"
    number = "integer" if _is_int(path) else "number"
    bound = {k: f"{v:g}" if isinstance(v, float) else str(v) for k, v in ctx.items()}
    if kind == "greater_than":
        if ctx.get("gt") == 0:
            return f"expected a positive {number}, got {got}"
        return f"expected a {number} > {bound['gt']}, got {got}"
    if kind == "greater_than_equal":
        if ctx.get("ge") == 0:
            return f"expected a non-negative {number}, got {got}"
        return f"expected a {number} >= {bound['ge']}, got {got}"
    if kind == "less_than":
        return f"expected a {number} < {bound['lt']}, got {got}"
    if kind == "less_than_equal":
        return f"expected a {number} <= {bound['le']}, got {got}"
    if kind == "string_pattern_mismatch":
        wanted = PATTERN_TEXT.get(ctx.get("pattern", ""), "a valid name")
        return f"expected {wanted}, got {got}"
    if kind in {"value_error", "assertion_error"}:
        return str(e["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if kind in EXPECTED_OF_ERROR_TYPE:
        if kind in {"model_type", "dict_type", "model_attributes_type"} and value is None:
            return "expected a mapping, got null (an empty section: remove it or fill it in)"
        return f"expected {EXPECTED_OF_ERROR_TYPE[kind]}, got {got}"
    return f"{e['msg']}, got {got}"
