"""TUM trajectory files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop import read_tum, write_tum


def test_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    t = np.array([1_432_235_498_025_043_042, 1_432_235_498_058_376_000], dtype=np.int64)
    p = rng.normal(size=(2, 3))
    q = rng.normal(size=(2, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    path = tmp_path / "traj.tum"
    write_tum(path, t, p, q)
    first = path.read_text().splitlines()[0].split()
    assert first[0] == "1432235498.025043042"
    assert float(first[7]) == pytest.approx(q[0, 0], abs=1e-8)  # qw last in TUM
    t2, p2, q2 = read_tum(path)
    assert t2.tolist() == t.tolist()
    assert np.allclose(p2, p, atol=1e-8) and np.allclose(q2, q, atol=1e-8)


def test_bad_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.tum"
    path.write_text("# comment\n1.0 2 3\n")
    with pytest.raises(InteropError, match=r"bad.tum:2: expected 8 columns"):
        read_tum(path)
