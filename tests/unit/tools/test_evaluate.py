"""vind.tools.evaluate: the pipeline's summary."""

from __future__ import annotations

import json

import pytest

from vind.tools import (
    Alignment,
    evaluate,
)

from ._helpers import estimate_of, helix


def test_evaluation_summary_is_json() -> None:
    ref = helix()
    ev = evaluate(estimate_of(ref).renamed("ekf"), ref, rpe_delta=2.0, rpe_unit="s")
    d = ev.as_dict()
    text = json.dumps(d)
    assert '"name": "ekf"' in text
    assert d["mse_m2"] == pytest.approx(0.0, abs=1e-20)
    assert isinstance(ev.alignment, Alignment)
    assert ev.reference is ev.association.reference
