"""Hypothesis strategies shared by the geometry tests."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from vind.geometry.checks import FloatArray

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quats(draw: st.DrawFn) -> FloatArray:
    """Unit quaternions (w, x, y, z), any sign, away from the zero vector."""
    q = np.array([draw(finite) for _ in range(4)])
    n = float(np.linalg.norm(q))
    if n < 1e-3:
        q = np.array([1.0, 0.0, 0.0, 0.0])
        n = 1.0
    return q / n


@st.composite
def rotvecs(draw: st.DrawFn, max_angle: float = math.pi - 1e-6) -> FloatArray:
    """Rotation vectors with angle in [0, max_angle], including exact zero and tiny angles."""
    axis = np.array([draw(finite) for _ in range(3)])
    n = float(np.linalg.norm(axis))
    axis = np.array([1.0, 0.0, 0.0]) if n < 1e-3 else axis / n
    kind = draw(st.sampled_from(["zero", "tiny", "any"]))
    if kind == "zero":
        return np.zeros(3)
    if kind == "tiny":
        return axis * draw(st.floats(1e-12, 1e-3))
    return axis * draw(st.floats(0.0, max_angle))


def vec3(bound: float = 10.0) -> st.SearchStrategy[FloatArray]:
    """3-vectors with components in [-bound, bound]."""
    c = st.floats(-bound, bound, allow_nan=False, allow_infinity=False)
    return st.tuples(c, c, c).map(lambda t: np.array(t, dtype=np.float64))
