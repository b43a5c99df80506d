"""``vind config explain``: a configuration shown as the filters will run it.

Joins three views of one file:

* the topology (:func:`vind.config.explain.topology_text` / ``topology_dot``);
* per filter, which states each sensor observes and which states the filter cannot observe
  with those sensors, computed from the models the filter is built with
  (:func:`vind.fusion.plan.build_fusion`, then :mod:`vind.fusion.observability` on the
  motion model's transition and each stream's measurement Jacobian);
* the effective value and origin of every option (:func:`vind.config.explain.option_origins`).

The observability warnings are therefore what the real models say, for any motion model and
message kind, including ones added through the registries.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from vind.config import VindConfig
from vind.config.explain import (
    OptionOrigin,
    format_origins,
    option_origins,
    read_document,
    topology_dot,
    topology_text,
)
from vind.config.loader import validate_document
from vind.config.source import config_error, sort_problems
from vind.errors import ConfigError, EstimationError
from vind.fusion.observability import ObservabilityResult, analyse_observability
from vind.models import MeasurementModel

__all__ = [
    "Explanation",
    "FilterExplanation",
    "explain_config",
    "explain_dot",
    "format_explanation",
]


@dataclass(frozen=True)
class FilterExplanation:
    """What one filter can observe.

    Attributes:
        name: the filter's name.
        model: its motion model's name.
        states: the motion model's error states.
        inputs: the input sensors (they drive the prediction, they are not measurements).
        rest: observability at rest (None if the filter could not be built).
        moving: observability at a generic moving state (None likewise).
        error: why the filter could not be built, if it could not.
        notes: what the analysis left out and why.
    """

    name: str
    model: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    rest: ObservabilityResult | None
    moving: ObservabilityResult | None
    error: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def unobservable(self) -> tuple[str, ...]:
        """States no motion makes observable with these sensors."""
        if self.rest is None or self.moving is None:
            return ()
        return tuple(s for s in self.moving.undetermined)

    @property
    def only_while_moving(self) -> tuple[str, ...]:
        """States observable while the robot moves but not at rest."""
        if self.rest is None or self.moving is None:
            return ()
        return tuple(s for s in self.rest.undetermined if s not in self.moving.undetermined)

    def observed_by(self) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
        """(sensor, components used, states its measurement depends on) per stream, the
        union over both linearisation points."""
        if self.rest is None or self.moving is None:
            return []
        out: dict[tuple[str, str], tuple[list[str], set[str]]] = {}
        for result in (self.rest, self.moving):
            for j in result.sensors:
                comps, seen = out.setdefault((j.sensor, j.stream), ([], set()))
                comps.extend(c for c in j.components if c not in comps)
                seen.update(j.observed_states(result.states))
        return [
            (
                sensor if stream in (sensor, "") else f"{sensor} ({stream})",
                tuple(comps),
                tuple(s for s in self.states if s in seen),
            )
            for (sensor, stream), (comps, seen) in out.items()
        ]

    def warnings(self) -> list[str]:
        """The problems a user should know of before running this filter."""
        if self.error is not None:
            return [f"filter {self.name}: cannot be built: {self.error}"]
        out: list[str] = []
        if self.moving is not None and self.unobservable:
            dirs = "; ".join(str(d) for d in self.moving.directions)
            out.append(
                f"filter {self.name}: cannot observe {', '.join(self.unobservable)} with its "
                f"sensors, even while moving (unobservable directions: {dirs}); these states "
                "drift with the process noise or stay at their initial values"
            )
        if self.only_while_moving:
            out.append(
                f"filter {self.name}: {', '.join(self.only_while_moving)} observable only while "
                "the robot moves: at rest no sensor constrains "
                f"{'it' if len(self.only_while_moving) == 1 else 'them'}"
            )
        return out


@dataclass(frozen=True)
class Explanation:
    """Everything ``vind config explain`` shows of one file."""

    path: str
    config: VindConfig
    files: tuple[str, ...]
    origins: tuple[OptionOrigin, ...]
    filters: tuple[FilterExplanation, ...] = field(default=())

    def warnings(self) -> list[str]:
        """Every filter's warnings, in filter order."""
        return [w for f in self.filters for w in f.warnings()]


def _filter_explanation(config: VindConfig, name: str) -> FilterExplanation:
    from vind.fusion.plan import build_fusion

    f = config.filter(name)
    states = f.layout.states
    try:
        plan = build_fusion(config, name)
    except (ConfigError, EstimationError, ValueError) as err:
        return FilterExplanation(
            name, f.params.motion_model, states, f.inputs, None, None, error=str(err)
        )
    core = plan.core
    streams: list[tuple[str, str, MeasurementModel]] = [
        (m.name, m.sensor, m.model) for m in core.measurements
    ]
    for r in core.ranges:
        streams.extend((f"{r.name}#{b}", r.sensor, model) for b, model in r.models.items())
    rest, moving = analyse_observability(core.motion_model, streams, f.params.gravity_m_s2)
    notes: list[str] = []
    if f.inputs:
        notes.append(
            f"input {', '.join(f.inputs)} drives the prediction (its readings enter through "
            "the motion model, not as measurements)"
        )
    return FilterExplanation(
        name,
        f.params.motion_model,
        tuple(core.motion_model.error_names),
        f.inputs,
        rest,
        moving,
        notes=tuple(notes),
    )


def explain_config(path: str | Path) -> Explanation:
    """Load ``path`` and explain it (topology, observability per filter, option origins).

    Raises:
        ConfigError: the file is not a valid configuration (every problem listed).
    """
    doc = read_document(path)
    config, problems = validate_document(doc)
    if config is None or problems:
        raise config_error([str(p) for p in sort_problems(doc, problems)])
    filters = tuple(_filter_explanation(config, name) for name in config.filter_names)
    return Explanation(
        str(path), config, tuple(doc.files), tuple(option_origins(config, doc)), filters
    )


def format_explanation(exp: Explanation, *, options: bool = True) -> str:
    """The explanation as text: topology, per-filter observability, warnings, options."""
    lines = [f"# {exp.path}" + (f" (extends {', '.join(exp.files[1:])})" if exp.files[1:] else "")]
    lines.append("")
    lines.append("## Topology")
    lines.append(topology_text(exp.config))
    for f in exp.filters:
        lines.append("")
        lines.append(f"## Filter {f.name} ({f.model}: {', '.join(f.states)})")
        if f.error is not None:
            lines.append(f"  cannot be built: {f.error}")
            continue
        for note in f.notes:
            lines.append(f"  {note}")
        for sensor, comps, seen in f.observed_by():
            observed = ", ".join(seen) or "nothing"
            lines.append(f"  {sensor}: measures {', '.join(comps)} -> observes {observed}")
        if f.moving is not None and f.moving.held:
            lines.append(f"  held by the model (two_d): {', '.join(f.moving.held)}")
        if f.rest is not None and f.moving is not None:
            n = len(f.states) - len(f.moving.held)
            lines.append(
                f"  observability rank: {f.rest.rank}/{n} at rest, {f.moving.rank}/{n} moving"
                + (" (held states left out)" if f.moving.held else "")
            )
        if not f.warnings():
            lines.append("  every state is observable while the robot moves")
    warnings = exp.warnings()
    lines.append("")
    lines.append("## Warnings")
    lines.extend(f"warning: {w}" for w in warnings) if warnings else lines.append("none")
    if options:
        lines.append("")
        lines.append("## Options (effective value, origin)")
        lines.extend(format_origins(list(exp.origins)))
    return "\n".join(lines) + "\n"


def explain_dot(exp: Explanation) -> str:
    """The topology of the explained file as Graphviz dot."""
    return topology_dot(exp.config)
