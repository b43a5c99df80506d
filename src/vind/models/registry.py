"""The motion-model registry: each model described by a spec, third-party models by entry point.

A :class:`MotionModelSpec` names a motion model, its kernel id, its layout (from
:mod:`vind.layouts`), the configuration parameters its constructor takes (with their types and
defaults, read from the constructor's signature) and the constructor itself.
:data:`MOTION_MODEL_REGISTRY` holds the built-in models; :func:`register_motion_model` adds one.

Models of other distributions register through the entry point group ``vind.motion_models``:
each entry point names a :class:`MotionModelSpec`, or a :class:`~vind.models.MotionModel`
subclass (its spec is then derived), under the model's name::

    [project.entry-points."vind.motion_models"]
    constant_position = "toy_models:ConstantPosition"

The group is read lazily, the first time a name is looked up that no registered model has (or
when every name is listed), so importing Vind never imports third-party code.
"""

from __future__ import annotations

import inspect
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final

from vind.errors import EstimationError
from vind.layouts import MOTION_LAYOUTS, MotionLayout
from vind.models.motion import (
    Cv2D,
    Imu3D,
    LinearMotionModel,
    MotionModel,
    Omni3D,
    PlanarImu,
    PointCa2D,
    PointCa3D,
    PointCv2D,
    PointCv3D,
    Unicycle2D,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "MOTION_MODEL_REGISTRY",
    "ModelParameter",
    "MotionModelRegistry",
    "MotionModelSpec",
    "motion_model_from_name",
    "motion_model_spec",
    "register_motion_model",
]

#: The entry point group third-party motion models register in.
ENTRY_POINT_GROUP: Final = "vind.motion_models"


@dataclass(frozen=True)
class ModelParameter:
    """One configuration parameter of a motion model's constructor.

    Attributes:
        name: keyword of the constructor.
        annotation: its type as written in the constructor (a string; ``""`` if unannotated).
        default: its default value; ``required`` tells whether there is none.
        required: True if the constructor has no default for it.
    """

    name: str
    annotation: str
    default: object
    required: bool


@dataclass(frozen=True)
class MotionModelSpec:
    """What the registry knows of a motion model.

    Attributes:
        name: the name a configuration uses.
        kernel_id: the ``MOTION_*`` id of the numba kernel it runs on.
        layout: its state layout from the table; None if it has no fixed layout (``linear``,
            whose states come with F, or a third-party model built on the linear kernel).
        parameters: the constructor's configuration parameters.
        constructor: builds the model from those parameters as keywords.
        doc: one-line description.
    """

    name: str
    kernel_id: int
    layout: MotionLayout | None
    parameters: tuple[ModelParameter, ...]
    constructor: Callable[..., MotionModel]
    doc: str = ""

    @staticmethod
    def of(
        model: type[MotionModel], name: str | None = None, doc: str | None = None
    ) -> MotionModelSpec:
        """The spec of a :class:`MotionModel` subclass: name, kernel id and layout from its class
        attributes, parameters from its constructor's signature, doc from its docstring."""
        if not (isinstance(model, type) and issubclass(model, MotionModel)):
            raise TypeError(f"expected a MotionModel subclass, got {model!r}")
        model_name = name or model.name
        if not model_name:
            raise ValueError(f"{model.__name__}: a motion model needs a name")
        if model.kernel_id < 0:
            raise ValueError(f"{model.__name__}: a motion model needs a kernel id (MOTION_*)")
        return MotionModelSpec(
            model_name,
            model.kernel_id,
            model.layout,
            _parameters(model),
            model,
            doc if doc is not None else _first_line(model.__doc__),
        )

    def build(self, **params: Any) -> MotionModel:
        """The model built from configuration parameters.

        Raises:
            EstimationError: a parameter the model does not take, or a missing one.
        """
        known = {p.name for p in self.parameters}
        unknown = sorted(set(params) - known)
        if unknown:
            raise EstimationError(
                f"motion model {self.name!r}: unknown parameter(s) {', '.join(unknown)}; "
                f"expected {', '.join(sorted(known)) or 'none'}"
            )
        missing = [p.name for p in self.parameters if p.required and p.name not in params]
        if missing:
            raise EstimationError(
                f"motion model {self.name!r}: missing parameter(s) {', '.join(missing)}"
            )
        return self.constructor(**params)


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().partition("\n")[0]


def _parameters(cls: type[MotionModel]) -> tuple[ModelParameter, ...]:
    out: list[ModelParameter] = []
    for p in inspect.signature(cls.__init__).parameters.values():
        if p.name == "self" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        annotation = (
            p.annotation
            if isinstance(p.annotation, str)
            else (
                ""
                if p.annotation is p.empty
                else getattr(p.annotation, "__name__", str(p.annotation))
            )
        )
        required = p.default is p.empty
        out.append(ModelParameter(p.name, annotation, None if required else p.default, required))
    return tuple(out)


class MotionModelRegistry:
    """Motion models by name: the built-in ones, those registered, then the entry points.

    Args:
        group: the entry point group read on the first miss (None: no entry points).
    """

    def __init__(self, group: str | None = ENTRY_POINT_GROUP) -> None:
        self._specs: dict[str, MotionModelSpec] = {}
        self._group = group
        self._loaded = group is None
        self._broken: dict[str, str] = {}  # entry points that did not load, and why
        self._lock = threading.Lock()

    def register(
        self, spec: MotionModelSpec | type[MotionModel], *, replace: bool = False
    ) -> MotionModelSpec:
        """Add a model (a spec, or a MotionModel subclass whose spec is derived).

        Raises:
            ValueError: the name is taken (unless ``replace``).
        """
        s = spec if isinstance(spec, MotionModelSpec) else MotionModelSpec.of(spec)
        with self._lock:
            if s.name in self._specs and not replace and self._specs[s.name] != s:
                raise ValueError(f"a motion model named {s.name!r} is registered already")
            self._specs[s.name] = s
        return s

    def unregister(self, name: str) -> None:
        """Remove a model (``KeyError`` if unknown)."""
        with self._lock:
            del self._specs[name]

    def _load_entry_points(self) -> None:
        with self._lock:
            if self._loaded:
                return
            self._loaded = True
            group = self._group
        assert group is not None
        from importlib.metadata import entry_points  # only when a plug-in may be needed

        for ep in entry_points(group=group):
            if ep.name in self._specs:
                continue  # a registered model wins over a distribution's
            where = f"motion model {ep.name!r} (entry point {ep.value!r} of {group})"
            try:
                obj = ep.load()
            except Exception as err:  # a broken plug-in fails its own lookups, not Vind's
                self._broken[ep.name] = f"{where}: cannot load: {type(err).__name__}: {err}"
                continue
            if isinstance(obj, MotionModelSpec):
                spec = (
                    obj
                    if obj.name == ep.name
                    else MotionModelSpec(
                        ep.name, obj.kernel_id, obj.layout, obj.parameters, obj.constructor, obj.doc
                    )
                )
            elif isinstance(obj, type) and issubclass(obj, MotionModel):
                spec = MotionModelSpec.of(obj, name=ep.name)
            else:
                self._broken[ep.name] = (
                    f"{where}: expected a MotionModelSpec or a MotionModel subclass, got "
                    f"{type(obj).__name__}"
                )
                continue
            self.register(spec)

    def reload_entry_points(self) -> None:
        """Read the entry point group again on the next miss (after installing a plug-in)."""
        with self._lock:
            self._loaded = self._group is None
            self._broken.clear()

    def get(self, name: str) -> MotionModelSpec:
        """The spec of a model by name.

        Raises:
            EstimationError: unknown name (listing the known ones).
        """
        spec = self._specs.get(name)
        if spec is None and not self._loaded:
            self._load_entry_points()
            spec = self._specs.get(name)
        if spec is None:
            if name in self._broken:
                raise EstimationError(self._broken[name])
            raise EstimationError(
                f"unknown motion model {name!r}; expected one of {', '.join(self.names())}"
            )
        return spec

    def names(self) -> tuple[str, ...]:
        """Every model's name, sorted (entry points included)."""
        self._load_entry_points()
        return tuple(sorted(self._specs))

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        try:
            self.get(name)
        except EstimationError:
            return False
        return True

    def __iter__(self) -> Iterator[MotionModelSpec]:
        return iter([self._specs[n] for n in self.names()])

    def __len__(self) -> int:
        return len(self.names())


#: The motion models: the built-in ones (the layout table's and ``linear``), then those of the
#: ``vind.motion_models`` entry points.
MOTION_MODEL_REGISTRY: Final = MotionModelRegistry()
for _cls in (
    PlanarImu,
    Imu3D,
    Omni3D,
    Cv2D,
    Unicycle2D,
    PointCv2D,
    PointCa2D,
    PointCv3D,
    PointCa3D,
    LinearMotionModel,
):
    MOTION_MODEL_REGISTRY.register(_cls)
assert {s.name for s in MOTION_MODEL_REGISTRY._specs.values() if s.layout} == set(MOTION_LAYOUTS)


def register_motion_model(
    spec: MotionModelSpec | type[MotionModel], *, replace: bool = False
) -> MotionModelSpec:
    """Register a motion model in :data:`MOTION_MODEL_REGISTRY` (see its ``register``)."""
    return MOTION_MODEL_REGISTRY.register(spec, replace=replace)


def motion_model_spec(name: str) -> MotionModelSpec:
    """The spec of a registered motion model (``EstimationError`` if unknown)."""
    return MOTION_MODEL_REGISTRY.get(name)


def motion_model_from_name(name: str, **params: Any) -> MotionModel:
    """A motion model by registry name, e.g. ``motion_model_from_name("omni3d", two_d=True)``.

    Raises:
        EstimationError: unknown name or parameters the model does not take.
    """
    spec = MOTION_MODEL_REGISTRY.get(name)
    try:
        return spec.build(**params)
    except TypeError as err:
        raise EstimationError(f"motion model {name!r}: {err}") from err
