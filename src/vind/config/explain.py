"""What a configuration says, shown: the topology as a diagram, and where each option came from.

The pieces of ``vind config explain`` that need nothing but the configuration itself:

* :func:`topology_text` and :func:`topology_dot`: the sensors, the filters and the roles that
  connect them, with hosts and nodes, as a text diagram and as Graphviz ``dot``;
* :func:`option_origins`: the effective value of every option of a file, each with where it
  came from: ``file:line`` in the file itself, in a base (``extends``), or the schema's
  default.

The observability of each filter needs the motion and measurement models and is computed by
:mod:`vind.apps.explain`, which combines both.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vind.config.frozen import thaw
from vind.config.options import inline_yaml
from vind.config.schema import VindConfig
from vind.config.source import (
    Document,
    Mark,
    NotUtf8Error,
    config_error,
    load_document,
    read_config_text,
)
from vind.config.text import KeyPath, dotted
from vind.config.views import Sensor

__all__ = [
    "OptionOrigin",
    "format_origins",
    "option_origins",
    "read_document",
    "sensor_summary",
    "topology_dot",
    "topology_text",
]


@dataclass(frozen=True, slots=True)
class OptionOrigin:
    """One option's effective value and where it was set.

    Attributes:
        path: the option's key path.
        value: its effective value (plain data).
        mark: where it was written (None: the schema's default).
        via_extends: it was written in a base file, not in the file explained.
    """

    path: KeyPath
    value: Any
    mark: Mark | None
    via_extends: bool

    @property
    def key(self) -> str:
        """The dotted key path."""
        return dotted(self.path)

    @property
    def origin(self) -> str:
        """``file:line`` (``, extends`` for a base), or ``default``."""
        if self.mark is None:
            return "default"
        where = f"{self.mark.file}:{self.mark.line}"
        return f"{where} (extends)" if self.via_extends else where


def read_document(path: str | Path) -> Document:
    """The merged document of ``path`` (its bases merged under it), with every position.

    Raises:
        ConfigError: the file or a base cannot be read or parsed.
    """
    name = str(path)
    file = Path(path)
    try:
        # read as the loader (vind config check) reads: the size limit, and a file that is not
        # UTF-8 is a reading problem (ValueError), not a traceback
        text = read_config_text(file)
    except (OSError, ValueError) as err:
        line, col = (err.line, err.col) if isinstance(err, NotUtf8Error) else (1, 1)
        raise config_error(
            [f"{name}:{line}:{col}: expected a readable configuration file: {err}"]
        ) from err
    doc, problems = load_document(text, name, file.parent, path=file.resolve())
    if problems:
        raise config_error([str(p) for p in problems])
    return doc


def _leaves(data: Any, prefix: KeyPath) -> list[tuple[KeyPath, Any]]:
    """Leaf options of plain data: mappings are walked, everything else (lists too) is a leaf."""
    if isinstance(data, Mapping) and data:
        out: list[tuple[KeyPath, Any]] = []
        for key, value in data.items():
            out.extend(_leaves(value, (*prefix, str(key))))
        return out
    return [(prefix, data)]


def option_origins(config: VindConfig, doc: Document) -> list[OptionOrigin]:
    """Every option of the resolved ``config`` with the position it was set at in ``doc``.

    A value written in the file (or in a base) points at its position; an option the file
    does not mention at its default. A list written in the file counts as written (lists are
    replaced whole under ``extends``, never merged).
    """
    top = doc.files[0] if doc.files else doc.root.file
    data = thaw(config.model_dump(mode="json", exclude={"extends"}))
    out: list[OptionOrigin] = []
    for path, value in _leaves(data, ()):
        mark = _written_at(doc, path)
        out.append(OptionOrigin(path, value, mark, mark is not None and mark.file != top))
    return out


def _written_at(doc: Document, path: KeyPath) -> Mark | None:
    """Where the value at ``path`` was written (None: not written, the default applies)."""
    return doc.values.get(path)


def sensor_summary(sensor: Sensor) -> str:
    """One line naming a sensor's message, topics, rate, producer, flags and used components."""
    rate = f"{sensor.params.rate_hz:g} Hz"
    comps = ", ".join(sensor.components)
    producer = f", producer {sensor.producer}" if sensor.producer != "none" else ""
    flags = "".join(
        f", {flag}" for flag in ("differential", "relative") if getattr(sensor.params, flag)
    )
    where = ", ".join(sensor.topics)
    return f"{sensor.name} ({sensor.message} on {where}, {rate}{producer}{flags}): {comps}"


def topology_text(config: VindConfig) -> str:
    """The topology as a text diagram: per host, its nodes; per filter, the sensors feeding it."""
    lines: list[str] = [f"system {config.system.name}"]
    nodes = config.nodes()
    hosts: dict[str, list[str]] = {}
    for node in nodes.values():
        hosts.setdefault(node.host, []).append(node.name)
    lines.append("hosts and nodes:")
    for host, names in hosts.items():
        address = config.host_address(host)
        lines.append(f"  {host} ({address})")
        for name in names:
            spec = nodes[name]
            runs = [*(f"sensor {s}" for s in spec.sensors), *(f"filter {f}" for f in spec.filters)]
            lines.append(f"    node {name}: {', '.join(runs)}")
    lines.append("data flow:")
    for f in config.filters():
        p = f.params
        two_d = ", two_d" if p.two_d else ""
        lines.append(
            f"  [{f.name}] {p.type} · {p.motion_model}{two_d} · {p.output_rate_hz:g} Hz "
            f"──▶ topic {f.topic} (frames {p.frames.world} → {p.frames.body})"
        )
        for role, feeding in (("input", f.inputs), ("measurement", f.measurements)):
            for sensor_name in feeding:
                lines.append(f"      ◀── {role:<11} {sensor_summary(config.sensor(sensor_name))}")
        if not f.inputs and not f.measurements:
            lines.append("      (no sensor feeds this filter)")
    unused = [s.name for s in config.sensors() if not s.consumers]
    if unused:
        lines.append(f"  sensors no filter consumes: {', '.join(unused)}")
    return "\n".join(lines)


def _q(text: str) -> str:
    """A dot identifier or label, quoted (json's escaping is dot's)."""
    return json.dumps(text, ensure_ascii=False)


def topology_dot(config: VindConfig) -> str:
    """The topology as a Graphviz digraph: one cluster per host, sensors as boxes, filters as
    ellipses, an edge per consumer labelled with its role (dashed for inputs)."""
    out = [
        f"digraph {_q(config.system.name)} {{",
        "  rankdir=LR;",
        '  node [fontname="Helvetica", fontsize=10];',
        '  edge [fontname="Helvetica", fontsize=9];',
    ]
    by_host: dict[str, list[str]] = {}
    for s in config.sensors():
        label = f"{s.name}\n{s.message} {s.params.rate_hz:g} Hz\n{', '.join(s.components)}"
        by_host.setdefault(s.host, []).append(
            f"    {_q('sensor:' + s.name)} [shape=box, label={_q(label)}];"
        )
    for f in config.filters():
        label = f"{f.name}\n{f.params.type} {f.params.motion_model}\n→ {f.topic}"
        by_host.setdefault(f.host, []).append(
            f"    {_q('filter:' + f.name)} [shape=ellipse, style=bold, label={_q(label)}];"
        )
    for i, (host, items) in enumerate(by_host.items()):
        out.append(f"  subgraph cluster_{i} {{")
        out.append(f"    label={_q(f'{host} ({config.host_address(host)})')};")
        out.extend(items)
        out.append("  }")
    for s in config.sensors():
        for filter_name, role in s.consumers.items():
            style = ", style=dashed" if role == "input" else ""
            out.append(
                f"  {_q('sensor:' + s.name)} -> {_q('filter:' + filter_name)} "
                f"[label={_q(role)}{style}];"
            )
    out.append("}")
    return "\n".join(out) + "\n"


def format_origins(origins: list[OptionOrigin]) -> list[str]:
    """``key.path = value    origin`` lines, aligned."""
    rows = [(o.key, inline_yaml(o.value), o.origin) for o in origins]
    # align the origins on the common lines; a long matrix pushes its own origin right only
    width = min(max((len(k) + len(v) + 3 for k, v, _ in rows), default=0), 72)
    return [f"{f'{k} = {v}':<{width}}  {o}" for k, v, o in rows]
