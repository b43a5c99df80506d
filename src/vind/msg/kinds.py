"""The sensor message kinds and their component layouts, as ``vind.msg`` names them.

A view of the one layout table, :mod:`vind.layouts` (pure data, no protobuf): ``KIND_SPECS`` is
its ``MESSAGE_LAYOUTS`` and ``KindSpec`` its ``MessageLayout``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Final

from vind.layouts import MESSAGE_LAYOUTS, MessageKind, Quantity, kind_from_name
from vind.layouts import MessageLayout as KindSpec

__all__ = ["KIND_SPECS", "KindSpec", "MessageKind", "Quantity", "kind_from_name"]

#: Layout of every message kind (the table's ``MESSAGE_LAYOUTS``).
KIND_SPECS: Final[Mapping[MessageKind, KindSpec]] = MESSAGE_LAYOUTS
