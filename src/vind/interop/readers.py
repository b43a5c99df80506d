"""The registry of recording readers, and :func:`open_recording`, which picks one by the path.

Readers come from three places, probed in this order:

1. the built-in formats, each described by its own module (:data:`READERS` of
   :mod:`vind.interop.rosbag`, :mod:`vind.interop.asl`, :mod:`vind.interop.ranges`), imported
   on first use;
2. readers registered in this process with :func:`register_reader`;
3. the Python entry point group ``vind.readers``: an installed distribution declares
   ``<name> = <module>:<ReaderSpec object>``, found in every process (also those ``vind run``
   starts).

Error texts and help list the formats from here (:func:`formats_text`), never from prose.
"""

from __future__ import annotations

import importlib
import logging
from importlib import metadata
from pathlib import Path

from vind.errors import InteropError
from vind.interop.reader_spec import ReaderSpec
from vind.interop.recording import Recording

__all__ = [
    "ENTRY_POINT_GROUP",
    "formats_text",
    "open_recording",
    "reader_specs",
    "refresh_entry_points",
    "register_reader",
]

log = logging.getLogger(__name__)

#: The entry point group third-party readers register in.
ENTRY_POINT_GROUP = "vind.readers"

# the modules of the built-in readers, in probing order; each has READERS: tuple[ReaderSpec, ...]
_BUILTIN_MODULES = (
    "vind.interop.rosbag",
    "vind.interop.asl",
    "vind.interop.ranges",
    "vind.interop.mcap_file",
    "vind.interop.matlab",
    "vind.interop.broad",
)

_REGISTERED: list[ReaderSpec] = []
_LOADED: dict[str, list[ReaderSpec]] = {}


def register_reader(spec: ReaderSpec) -> None:
    """Plug in a recording format in this process (probed after the built-in ones).

    For every process, declare it as an entry point of the group ``vind.readers`` instead.

    Raises:
        TypeError: ``spec`` is not a :class:`ReaderSpec`.
        ValueError: a reader of that name exists.
    """
    if not isinstance(spec, ReaderSpec):
        raise TypeError(f"register_reader: expected a ReaderSpec, got {type(spec).__name__}")
    if spec.name in {s.name for s in reader_specs()}:
        raise ValueError(f"register_reader: a reader named {spec.name!r} exists")
    _REGISTERED.append(spec)


def _builtin() -> list[ReaderSpec]:
    if "builtin" not in _LOADED:
        specs: list[ReaderSpec] = []
        for name in _BUILTIN_MODULES:
            specs += importlib.import_module(name).READERS
        _LOADED["builtin"] = specs
    return _LOADED["builtin"]


def _entry_points(taken: set[str]) -> list[ReaderSpec]:
    if "entry_points" not in _LOADED:
        specs: list[ReaderSpec] = []
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            where = f"entry point {ep.name} = {ep.value} (group {ENTRY_POINT_GROUP})"
            try:
                obj = ep.load()
            except Exception as err:  # a broken plugin must not stop every other format
                log.warning("%s: cannot load: %s", where, err)
                continue
            if not isinstance(obj, ReaderSpec) or obj.name != ep.name:
                log.warning("%s: expected a ReaderSpec named %r, got %r", where, ep.name, obj)
                continue
            if obj.name in taken or obj.name in {s.name for s in specs}:
                log.warning("%s: a reader named %r exists; ignored", where, obj.name)
                continue
            specs.append(obj)
        _LOADED["entry_points"] = specs
    return _LOADED["entry_points"]


def refresh_entry_points() -> None:
    """Look the entry point group up again on the next look-up (after a plugin was installed
    or its directory put on ``sys.path`` in a running process)."""
    _LOADED.pop("entry_points", None)


def reader_specs() -> list[ReaderSpec]:
    """Every reader known in this process, in probing order."""
    first = _builtin() + _REGISTERED
    return first + _entry_points({s.name for s in first})


def formats_text() -> str:
    """The readable formats, ``name: what it opens`` one after another, for help texts."""
    return "; ".join(f"{s.name}: {s.opens}" for s in reader_specs())


def open_recording(path: str | Path, *, reader: str | None = None) -> Recording:
    """Read a recording of any registered format.

    Args:
        path: the file or folder.
        reader: the reader's name (default: the first reader whose probe accepts ``path``).

    Raises:
        InteropError: no such path, no reader for it (the text lists the formats), an unknown
            ``reader``, or the reader's own error.
    """
    p = Path(path)
    if not p.exists():
        raise InteropError(f"{p}: no such file or folder")
    specs = reader_specs()
    if reader is not None:
        named = [s for s in specs if s.name == reader]
        if not named:
            raise InteropError(
                f"{p}: no reader {reader!r}; the readers: " + ", ".join(s.name for s in specs)
            )
        return named[0].read(p)
    for spec in specs:
        if spec.probe(p):
            return spec.read(p)
    raise InteropError(f"{p}: not a recording Vind can read; expected one of: {formats_text()}")
