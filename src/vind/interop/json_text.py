"""JSON that every reader takes: Python's ``json`` writes NaN and infinities as bare ``NaN`` /
``Infinity``, which the JSON standard has not, and which jq, browsers and MATLAB's jsondecode
refuse; Vind's files and ``--json`` outputs write them as ``null``."""

from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["dumps", "json_safe"]


def json_safe(obj: Any) -> Any:
    """``obj`` with every non-finite float (nested in dicts, lists and tuples) as None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj


def dumps(obj: Any, *, indent: int | None = 2) -> str:
    """Standard JSON text of ``obj``: non-finite numbers as null (numpy scalars as floats)."""
    return json.dumps(json_safe(_plain(obj)), indent=indent, allow_nan=False)


def _plain(obj: Any) -> Any:
    # numpy scalars (np.float64 is a float already; np.int64 and np.float32 are not)
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    item = getattr(obj, "item", None)
    if callable(item) and not isinstance(obj, int | float | str | bool):
        return item()
    return obj
