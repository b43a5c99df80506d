"""Documentation generated from the schema: option list, commented example, YAML output.

Nothing here is kept by hand: :func:`describe_options` walks the pydantic models of
:mod:`vind.config.schema` (field types, constraints, defaults and descriptions) and
:func:`example_yaml` writes a commented, complete and valid example from the same walk (using
the ``example`` values attached to the required fields).
"""

from __future__ import annotations

import json
import re
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from vind.config.fields import PATTERN_TEXT
from vind.config.frozen import FrozenDict, thaw
from vind.config.schema import CovarianceSpec, VindConfig
from vind.config.text import KeyPath

__all__ = [
    "OptionDoc",
    "annotation_at",
    "describe_options",
    "dump_yaml",
    "example_yaml",
    "flat_lines",
    "format_options",
    "inline_yaml",
    "type_text",
    "unwrap_annotation",
]


@dataclass(frozen=True, slots=True)
class OptionDoc:
    """One configuration option.

    Attributes:
        path: key path with placeholders for names, e.g. ``parameters.sensors.<sensor>.rate_hz``.
        type: human-readable type, e.g. ``number > 0`` or ``one of: tcp, ipc, inproc``.
        default: the default as YAML text, ``required``, or ``{...}`` for a section.
        doc: one-line description.
        required: the option must be given.
        section: the option is a mapping of further options (listed after it).
    """

    path: str
    type: str
    default: str
    doc: str
    required: bool
    section: bool


# ---------------------------------------------------------------------------------------------
# annotations


def unwrap_annotation(annotation: Any) -> tuple[Any, list[Any], bool]:
    """(base type, constraint metadata, nullable) of an annotation."""
    metadata: list[Any] = []
    nullable = False
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            args = get_args(annotation)
            annotation = args[0]
            metadata.extend(args[1:])
            continue
        if origin in (Union, types.UnionType):
            members = [a for a in get_args(annotation) if a is not type(None)]
            if len(members) < len(get_args(annotation)):
                nullable = True
            if len(members) == 1:
                annotation = members[0]
                continue
            annotation = Union[tuple(members)]  # noqa: UP007
        return annotation, metadata, nullable


def _model(annotation: Any) -> type[BaseModel] | None:
    return (
        annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
    )


def _mapping_value(annotation: Any) -> Any | None:
    origin = get_origin(annotation)
    if origin is FrozenDict or origin is dict:
        return get_args(annotation)[1]
    return None


def annotation_at(path: KeyPath) -> Any | None:
    """The annotation that validates the value at ``path``, or ``None`` if unknown."""
    current: Any = VindConfig
    for part in path:
        base, _, _ = unwrap_annotation(current)
        model = _model(base)
        if model is not None:
            if not isinstance(part, str) or part not in model.model_fields:
                return None
            field = model.model_fields[part]
            current = (
                Annotated[field.annotation, *field.metadata] if field.metadata else field.annotation
            )
            continue
        value = _mapping_value(base)
        if value is not None:
            current = value
            continue
        if get_origin(base) is tuple:
            args = get_args(base)
            current = args[0] if len(args) == 2 and args[1] is Ellipsis else Any
            continue
        return None
    return current


def _constraint_text(metadata: list[Any]) -> str:
    parts = []
    for m in metadata:
        if isinstance(m, Gt):
            parts.append(f"> {m.gt:g}" if isinstance(m.gt, int | float) else f"> {m.gt}")
        elif isinstance(m, Ge):
            parts.append(f">= {m.ge:g}" if isinstance(m.ge, int | float) else f">= {m.ge}")
        elif isinstance(m, Lt):
            parts.append(f"< {m.lt}")
        elif isinstance(m, Le):
            parts.append(f"<= {m.le:g}" if isinstance(m.le, int | float) else f"<= {m.le}")
    return " " + ", ".join(parts) if parts else ""


def _length_of(metadata: list[Any]) -> int | None:
    for m in metadata:
        n = getattr(getattr(m, "func", None), "vind_length", None)
        if isinstance(n, int):
            return n
    return None


def _pattern_of(metadata: list[Any]) -> str | None:
    for m in metadata:
        pattern = getattr(m, "pattern", None)
        if isinstance(pattern, str):
            return pattern
    return None


def type_text(annotation: Any, key: str | None = None) -> str:
    """Human-readable text of a field annotation (``number > 0``, ``list of 3 numbers``, ...)."""
    base, metadata, nullable = unwrap_annotation(annotation)
    text = _base_text(base, metadata, key)
    return f"{text} or null" if nullable else text


def _plural(text: str) -> str:
    head, sep, tail = text.partition(" ")
    if head.endswith("x"):
        head += "es"
    elif not head.endswith("s"):
        head += "s"
    return head + sep + tail


def _base_text(base: Any, metadata: list[Any], key: str | None) -> str:
    if base is Any:
        return "any value"
    if get_origin(base) is Literal:
        return "one of: " + ", ".join(str(v) for v in get_args(base))
    if get_origin(base) in (Union, types.UnionType):
        return " or ".join(type_text(a) for a in get_args(base))
    if base is bool:
        return "boolean"
    if base is int:
        return "integer" + _constraint_text(metadata)
    if base is float:
        return "number" + _constraint_text(metadata)
    if base is str:
        pattern = _pattern_of(metadata)
        if pattern is None:
            return "string"
        return PATTERN_TEXT.get(pattern, "string").split(":")[0].removeprefix("a ").split(" of ")[0]
    model = _model(base)
    if model is not None:
        return "mapping"
    value = _mapping_value(base)
    if value is not None:
        name = key or "name"
        vbase, _, _ = unwrap_annotation(value)
        inner = "{...}" if _model(vbase) is not None else type_text(value)
        return f"mapping <{name}> -> {inner}"
    if get_origin(base) is tuple:
        args = get_args(base)
        item = type_text(args[0]) if len(args) == 2 and args[1] is Ellipsis else "value"
        if get_origin(unwrap_annotation(args[0])[0]) is tuple:
            return "matrix (list of rows of numbers)"
        n = _length_of(metadata)
        return f"list of {n} {_plural(item)}" if n is not None else f"list of {_plural(item)}"
    return getattr(base, "__name__", str(base))


def _extra(info: FieldInfo) -> Mapping[str, Any]:
    extra = info.json_schema_extra
    return extra if isinstance(extra, dict) else {}


# ---------------------------------------------------------------------------------------------
# describe_options


def describe_options() -> list[OptionDoc]:
    """Every option of the schema, depth first in file order, with type, default and doc."""
    return list(_walk(VindConfig, ""))


def _walk(model: type[BaseModel], prefix: str) -> Iterator[OptionDoc]:
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        base, _, nullable = unwrap_annotation(info.annotation)
        extra = _extra(info)
        key = extra.get("key")
        key = key if isinstance(key, str) else None
        annotation = (
            Annotated[info.annotation, *info.metadata] if info.metadata else info.annotation
        )
        sub = _model(base)
        value_model = None
        value = _mapping_value(base)
        if value is not None:
            value_model = _model(unwrap_annotation(value)[0])
        section = sub is not None or value_model is not None
        if info.is_required():
            default = "required"
        elif sub is not None and not nullable:
            given = _plain(info.get_default(call_default_factory=True))
            default = inline_yaml(given) if given else "{...}"
        else:
            default = inline_yaml(thaw(_plain(info.get_default(call_default_factory=True))))
        yield OptionDoc(
            path=path,
            type=type_text(annotation, key),
            default=default,
            doc=info.description or "",
            required=info.is_required(),
            section=section,
        )
        if sub is not None:
            yield from _walk(sub, f"{path}.")
        elif value_model is not None:
            yield from _walk(value_model, f"{path}.<{key or 'name'}>.")


def _plain(value: Any) -> Any:
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json", exclude_defaults=True)
    return value


def format_options(options: list[OptionDoc] | None = None, *, markdown: bool = False) -> str:
    """The option list as text (one block per option) or as a markdown table."""
    options = describe_options() if options is None else options
    if markdown:
        lines = ["| option | type | default | description |", "|---|---|---|---|"]
        for o in options:
            cells = [f"`{o.path}`", o.type, f"`{o.default}`", o.doc]
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        return "\n".join(lines) + "\n"
    lines = []
    for o in options:
        default = "required" if o.required else f"default {o.default}"
        lines.append(f"{o.path}  ({o.type}; {default})")
        lines.append(f"    {o.doc}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# YAML output

_PLAIN = re.compile(r"^[A-Za-z_/][A-Za-z0-9_./\-]*$")
_RESERVED = {"true", "false", "null", "yes", "no", "on", "off", "y", "n", "~"}


def _scalar(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN.match(text) and text.lower() not in _RESERVED:
        return text
    return json.dumps(text, ensure_ascii=False)


def inline_yaml(value: Any) -> str:
    """``value`` as one line of flow-style YAML."""
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{_scalar(k)}: {inline_yaml(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(inline_yaml(v) for v in value) + "]"
    return _scalar(value)


def _is_matrix(value: Any) -> bool:
    return (
        isinstance(value, list)
        and len(value) > 1
        and all(isinstance(row, list) for row in value)
        and len(inline_yaml(value)) > 60
    )


def _flat(value: Mapping[str, Any]) -> bool:
    """A mapping of scalars and lists of scalars, short enough for one line."""
    for item in value.values():
        if isinstance(item, Mapping) or (
            isinstance(item, list | tuple)
            and any(isinstance(v, Mapping | list | tuple) for v in item)
        ):
            return False
    return len(inline_yaml(value)) <= 72


def _emit(value: Mapping[str, Any], indent: int, lines: list[str]) -> None:
    pad = " " * indent
    for key, item in value.items():
        if isinstance(item, Mapping) and item and indent >= 6 and _flat(item):
            lines.append(f"{pad}{_scalar(key)}: {inline_yaml(item)}")
        elif isinstance(item, Mapping) and item:
            lines.append(f"{pad}{_scalar(key)}:")
            _emit(item, indent + 2, lines)
        elif _is_matrix(item):
            lines.append(f"{pad}{_scalar(key)}:")
            lines.extend(f"{pad}  - {inline_yaml(row)}" for row in item)
        else:
            lines.append(f"{pad}{_scalar(key)}: {inline_yaml(item)}")


def flat_lines(data: Mapping[str, Any], prefix: str = "") -> list[str]:
    """``key.path: value`` lines of every leaf of ``data`` (empty mappings are leaves)."""
    lines: list[str] = []
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            lines.extend(flat_lines(value, f"{path}."))
        else:
            lines.append(f"{path}: {inline_yaml(thaw(value))}")
    return lines


def dump_yaml(data: Mapping[str, Any]) -> str:
    """Plain data (mappings, lists, scalars) as block-style YAML with flow-style lists."""
    lines: list[str] = []
    _emit(thaw(data), 0, lines)
    return "\n".join(lines) + "\n"


def example_yaml() -> str:
    """A commented example holding every option, valid as it stands."""
    lines = [
        "# Vind configuration: every option with its doc, default or an example value.",
        "# Generated from the schema (vind config show --format yaml).",
    ]
    _example(VindConfig, 0, lines, commented=False)
    return "\n".join(lines) + "\n"


def _example(model: type[BaseModel], indent: int, lines: list[str], *, commented: bool) -> None:
    pad = " " * indent
    hash_ = "# " if commented else ""
    for name, info in model.model_fields.items():
        base, _, nullable = unwrap_annotation(info.annotation)
        extra = _extra(info)
        annotation = (
            Annotated[info.annotation, *info.metadata] if info.metadata else info.annotation
        )
        key = extra.get("key")
        key = key if isinstance(key, str) else None
        kind = type_text(annotation, key)
        default = "required" if info.is_required() else None
        note = f"{kind}; {default}" if default else kind
        lines.append(f"{pad}# {info.description}  [{note}]")
        sub = _model(base)
        value = _mapping_value(base)
        value_model = _model(unwrap_annotation(value)[0]) if value is not None else None
        if sub is CovarianceSpec:
            lines.append(f"{pad}#   a covariance, given in one of four forms:")
            for form, form_info in CovarianceSpec.model_fields.items():
                form_type = type_text(form_info.annotation).removesuffix(" or null")
                lines.append(f"{pad}#     {form}: {form_info.description}  [{form_type}]")
            shown = inline_yaml(extra.get("example", _plain(info.get_default())))
            lines.append(f"{pad}{hash_}{name}: {shown}")
        elif "example" in extra:
            lines.append(f"{pad}{hash_}{name}: {inline_yaml(extra['example'])}")
        elif sub is not None:
            off = commented or nullable or bool(extra.get("example_commented"))
            lines.append(f"{pad}{'# ' if off else ''}{name}:")
            _example(sub, indent + 2, lines, commented=off)
        elif value_model is not None:
            example_key = extra.get("example_key", key or "name")
            lines.append(f"{pad}{hash_}{name}:")
            lines.append(f"{pad}  {hash_}{_scalar(example_key)}:")
            _example(value_model, indent + 4, lines, commented=commented)
        else:
            shown = inline_yaml(thaw(_plain(info.get_default(call_default_factory=True))))
            lines.append(f"{pad}{hash_}{name}: {shown}")
