"""Text for problem messages: key paths, values as the user wrote them, suggestions.

Public: the configuration loader and the calibration setup both build their problem lines
with these, so that every file Vind reads reports problems in the same words.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = [
    "EXPECTED_OF_ERROR_TYPE",
    "KeyPath",
    "dotted",
    "one_of",
    "show",
    "suggest",
    "suggestion",
]

#: A path into the configuration tree: mapping keys (str) and sequence indices (int).
KeyPath = tuple[str | int, ...]

_PLAIN_KEY = re.compile(r"^[A-Za-z0-9_\-/]+$")


def dotted(path: KeyPath) -> str:
    """Key path as text: ``("parameters", "sensors", "imu0", "std", 2)`` -> ``...imu0.std[2]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        elif _PLAIN_KEY.match(part):
            out += f".{part}" if out else part
        else:
            out += f"[{part!r}]"
    return out


def show(value: Any, limit: int = 60) -> str:
    """A short YAML-like rendering of an input value for 'got ...' in messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return repr(value) if len(value) <= limit else repr(value[: limit - 3] + "...")
    if isinstance(value, Mapping):
        text = "{" + ", ".join(f"{k}: {show(v)}" for k, v in value.items()) + "}"
        return text if len(text) <= limit else f"a mapping with keys {', '.join(map(str, value))}"
    if isinstance(value, list | tuple):
        text = "[" + ", ".join(show(v) for v in value) + "]"
        return text if len(text) <= limit else f"a list of {len(value)} items"
    return repr(value)


def suggest(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate closest to ``word`` (case-insensitive), or ``None`` if none is close."""
    by_lower: dict[str, str] = {}
    for c in candidates:
        by_lower.setdefault(c.lower(), c)
    match = difflib.get_close_matches(word.lower(), list(by_lower), n=1, cutoff=0.6)
    return by_lower[match[0]] if match else None


def suggestion(word: str, candidates: Iterable[str]) -> str:
    """``", did you mean 'rate_hz'?"`` or ``""``."""
    best = suggest(word, candidates)
    return f", did you mean {best!r}?" if best is not None else ""


def one_of(values: Iterable[object]) -> str:
    """``'a', 'b' or 'c'``."""
    items = [repr(v) for v in values]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " or " + items[-1]


#: What a pydantic error type means the value should have been, in the problem lines' words.
EXPECTED_OF_ERROR_TYPE = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "tuple_type": "a list",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "finite_number": "a finite number",
    "none_required": "null",
}
