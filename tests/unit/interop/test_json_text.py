"""vind.interop.json_text: standard JSON, non-finite numbers as null."""

from __future__ import annotations

import json
import math

import numpy as np

from vind.interop.json_text import dumps


def test_non_finite_numbers_are_null_and_numpy_scalars_plain() -> None:
    doc = {"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": (np.float32(0.5), np.int64(3))}
    text = dumps(doc)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": [0.5, 3]}
