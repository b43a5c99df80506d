"""Nodes: where messages meet sockets, timers and clocks.

The generic Node API (:class:`Node`, timers, clocks, status, the single-process
:class:`InprocSystem`) is exported here; its names load on first use so that the pure parts of
the package (``vind.node.fusion``) import without ZeroMQ.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vind.node.clock import Clock, ReplayClock, WallClock
    from vind.node.handles import NodeOptions, Subscription, Timer
    from vind.node.inproc import InprocSystem
    from vind.node.node import Node
    from vind.node.status import build_status, health_name

__all__ = [
    "Clock",
    "InprocSystem",
    "Node",
    "NodeOptions",
    "ReplayClock",
    "Subscription",
    "Timer",
    "WallClock",
    "build_status",
    "health_name",
]

_WHERE = {
    "Clock": "vind.node.clock",
    "ReplayClock": "vind.node.clock",
    "WallClock": "vind.node.clock",
    "InprocSystem": "vind.node.inproc",
    "Node": "vind.node.node",
    "NodeOptions": "vind.node.handles",
    "Subscription": "vind.node.handles",
    "Timer": "vind.node.handles",
    "build_status": "vind.node.status",
    "health_name": "vind.node.status",
}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'vind.node' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    return sorted(__all__)
