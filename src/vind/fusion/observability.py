"""Which states a filter's sensors can observe: the local observability of the real models.

The question a configuration raises before any data is fused is whether the sensors it feeds a
filter determine the filter's state at all: an EKF given only positions cannot know how its body
is turned, a filter given only velocities cannot know where it is, a 3D model fed only planar
sensors cannot know its height. This module answers it with the models the filter runs: the
motion model's transition Jacobian F and each measurement model's Jacobian H, linearised along a
trajectory x₀, x₁, … of the model, stacked into the observability matrix

    O = [H₀; H₁ Φ₁; H₂ Φ₂; …]     Φₖ = Fₖ₋₁ ⋯ F₀,   Hₖ: every measurement's rows at xₖ

whose null space holds the error-state directions no sequence of measurements can tell apart
(the local observability of the nonlinear model along that trajectory). A state is
*determined* when its unit vector is orthogonal to that null space; otherwise it is unobservable
alone or only in a combination with others. States whose transition row is zero are held by the
model itself (``omni3d`` in ``two_d`` mode holds z, roll, pitch and their rates at zero) and
are reported as held, not as unobservable.

Observability of a nonlinear model depends on the motion, so two trajectories are analysed: at
rest (the neutral state, the accelerometer reading gravity only) and a generic motion (every
error state perturbed by a fixed pseudo-random vector, IMU readings varying every step). A state
unobservable at rest but observable in motion (the heading from positions and body velocities)
is reported as such.

Pure numpy: no configuration, no I/O; :mod:`vind.apps.explain` builds the models from a
configuration and renders the result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vind.layouts import MESSAGE_LAYOUTS
from vind.models import MeasurementModel, MotionModel

__all__ = [
    "NullDirection",
    "ObservabilityResult",
    "SensorJacobian",
    "analyse_observability",
    "generic_inputs",
    "generic_state",
    "held_states",
    "measurement_jacobian",
    "observability_along",
    "observability_at",
]

FloatArray = NDArray[np.float64]

#: Singular values below this fraction of the largest are taken as zero. The rows of O are
#: products of Jacobians of order one with dt ≤ 1, so a rank drop shows as values at round-off
#: level (≈1e-16 relative); 1e-9 leaves a wide margin on both sides.
_RANK_TOL = 1e-9
#: A state whose projection onto the null space exceeds this (of its unit length) is not
#: determined by the measurements.
_PROJECTION_TOL = 1e-6
#: Step of the linearised transition (s): the rank of O does not depend on it, the
#: conditioning does; 0.1 s is a typical filter step.
_DT_S = 0.1
#: Size of the perturbation of the generic moving state (error-state units: m, rad, m/s, ...).
_GENERIC_SCALE = 0.3
#: Components below this in a null direction are left out when it is described.
_SHOW_TOL = 0.05


@dataclass(frozen=True)
class SensorJacobian:
    """One measurement stream's Jacobian at a state.

    Attributes:
        stream: the stream's name.
        sensor: the sensor's name.
        H: (k, n) rows of the used components, H = ∂h/∂δx.
        components: the used components' names (rows of ``H``).
    """

    stream: str
    sensor: str
    H: FloatArray
    components: tuple[str, ...]

    def observed_states(self, names: Sequence[str], tol: float = 1e-9) -> tuple[str, ...]:
        """The error states this stream's measurement depends on (non-zero columns of H)."""
        cols = np.max(np.abs(self.H), axis=0) if self.H.size else np.zeros(len(names))
        return tuple(n for n, c in zip(names, cols, strict=True) if c > tol)


@dataclass(frozen=True)
class NullDirection:
    """One unobservable direction of the error state: state name -> weight (unit norm)."""

    weights: tuple[tuple[str, float], ...]

    def __str__(self) -> str:
        if len(self.weights) == 1:
            return self.weights[0][0]
        return " with ".join(name for name, _ in self.weights)


@dataclass(frozen=True)
class ObservabilityResult:
    """The observability of a filter's state at one linearisation point.

    Attributes:
        states: the error states' names (columns of O).
        rank: rank of O over the states not held (held states are known).
        undetermined: states whose value the measurements cannot fix, in state order.
        held: states the transition holds (zero row of F): constrained by the model.
        directions: a basis of the null space, each direction's significant entries.
        sensors: the Jacobian of every measurement stream.
    """

    states: tuple[str, ...]
    rank: int
    undetermined: tuple[str, ...]
    held: tuple[str, ...]
    directions: tuple[NullDirection, ...]
    sensors: tuple[SensorJacobian, ...]


def _probe_values(model: MeasurementModel) -> FloatArray:
    """A measurement value vector valid for the model's message: zeros, an identity
    quaternion for Pose3D (the residual's Jacobian is taken at a zero residual, so the value
    only has to be well-formed)."""
    z = np.zeros(model.value_size)
    kind = model.message
    if kind is not None and MESSAGE_LAYOUTS[kind].has_quaternion:
        z[MESSAGE_LAYOUTS[kind].value_names.index("qw")] = 1.0
    return z


def measurement_jacobian(
    model: MeasurementModel, x: FloatArray, stream: str = "", sensor: str = ""
) -> SensorJacobian:
    """H = ∂h/∂δx of ``model`` at state ``x``, over the components its mask uses."""
    z = _probe_values(model)
    R = np.eye(model.dim)
    _y, H, _R, used = model.linearize(x, z, R)
    names = tuple(model.components[int(i)] for i in used)
    # linearize returns H = -∂y/∂δx with y = z ⊟ h(x): that is ∂h/∂δx
    return SensorJacobian(stream, sensor, np.array(H, dtype=np.float64), names)


def generic_state(
    motion_model: MotionModel, scale: float = _GENERIC_SCALE, held: Sequence[str] = ()
) -> FloatArray:
    """A moving state with no special symmetry: the neutral state ⊞ a fixed pseudo-random δx.

    Fixed (seeded) so that the analysis is reproducible; generic so that no velocity, angle
    or bias is zero by accident (observability lost at a special point is not reported as a
    property of the configuration). States in ``held`` (those the model holds, see
    :func:`held_states`) keep their neutral value, as they do when the filter runs.
    """
    n = motion_model.dim_dx
    rng = np.random.default_rng(20261223)
    dx = scale * rng.uniform(0.5, 1.0, n) * rng.choice([-1.0, 1.0], n)
    for name in held:
        dx[motion_model.error_names.index(name)] = 0.0
    return np.asarray(motion_model.boxplus(motion_model.initial_state(), dx), dtype=np.float64)


def held_states(motion_model: MotionModel, x: FloatArray, u: FloatArray | None) -> tuple[str, ...]:
    """The error states whose transition row is zero at ``x``: the model resets them each step
    (``two_d``), so they are known, not estimated."""
    F = np.asarray(motion_model.F(x, u, _DT_S), dtype=np.float64)
    names = motion_model.error_names
    return tuple(names[i] for i in range(len(names)) if not np.any(F[i] != 0.0))


def generic_inputs(
    motion_model: MotionModel, *, moving: bool, gravity_m_s2: float, steps: int = 1
) -> list[FloatArray | None]:
    """IMU readings u, one per step, for an IMU-driven model: at rest the accelerometer reads
    gravity on the body z axis (3D models) and nothing else; moving, a fixed pseudo-random
    reading on top that changes every step (the excitation that makes the heading and the
    biases of an IMU-driven model observable). ``[None] * steps`` for a model without input."""
    n = motion_model.dim_u
    if n == 0:
        return [None] * steps
    base = np.zeros(n)
    names = motion_model.input_names
    if "a_z" in names:
        base[names.index("a_z")] = gravity_m_s2
    if not moving:
        return [base.copy() for _ in range(steps)]
    rng = np.random.default_rng(1223)
    return [base + _GENERIC_SCALE * rng.uniform(-1.0, 1.0, n) for _ in range(steps)]


def observability_along(
    motion_model: MotionModel,
    measurements: Sequence[tuple[str, str, MeasurementModel]],
    x0: FloatArray,
    inputs: Sequence[FloatArray | None],
    dt_s: float = _DT_S,
) -> ObservabilityResult:
    """The observability of ``motion_model``'s state under ``measurements`` (stream, sensor,
    model) along the trajectory from ``x0`` driven by ``inputs`` (one per step).

    The rows are H(x_k) Φ_k with Φ_k = F(x_{k-1}) ⋯ F(x_0): the local observability of the
    nonlinear model along that trajectory, which sees what a varying motion reveals (an IMU
    model's heading and biases) and a single linearisation would not. Held states (zero
    transition row at ``x0``) are known and left out of the analysis.
    """
    names = tuple(motion_model.error_names)
    n = len(names)
    F0 = np.asarray(motion_model.F(x0, inputs[0] if inputs else None, dt_s), dtype=np.float64)
    held_idx = [i for i in range(n) if not np.any(F0[i] != 0.0)]
    held = tuple(names[i] for i in held_idx)
    free = [i for i in range(n) if i not in held_idx]
    sensors = tuple(measurement_jacobian(m, x0, s, sn) for s, sn, m in measurements)
    rank = 0
    if not any(j.H.size for j in sensors):
        null = np.eye(n)[:, free]
    else:
        blocks = []
        phi = np.eye(n)
        x = np.array(x0, dtype=np.float64)
        for u in inputs:
            H = np.vstack([measurement_jacobian(m, x).H for _, _, m in measurements])
            blocks.append((H @ phi)[:, free])
            x_next, F, _Q = motion_model.transition(x, u, dt_s)
            phi = np.asarray(F, dtype=np.float64) @ phi
            x = np.asarray(x_next, dtype=np.float64)
        obs = np.vstack(blocks)
        # scale each row to unit norm: the rank must not depend on units or on dt's powers
        norms = np.linalg.norm(obs, axis=1)
        obs = obs[norms > 0] / norms[norms > 0, None]
        if obs.size:
            _u, sv, vt = np.linalg.svd(obs)
            rank = int(np.sum(sv > _RANK_TOL * sv[0])) if sv[0] > 0 else 0
            null_free = vt[rank:].T
        else:
            null_free = np.eye(len(free))
        null = np.zeros((n, null_free.shape[1]))
        null[free, :] = null_free
    undetermined = tuple(
        names[i] for i in free if null.size and np.linalg.norm(null[i, :]) > _PROJECTION_TOL
    )
    directions = _directions(null, names, set(held_idx))
    return ObservabilityResult(names, rank, undetermined, held, directions, sensors)


def observability_at(
    motion_model: MotionModel,
    measurements: Sequence[tuple[str, str, MeasurementModel]],
    x: FloatArray,
    u: FloatArray | None,
    dt_s: float = _DT_S,
) -> ObservabilityResult:
    """:func:`observability_along` from ``x`` with the input held at ``u``."""
    steps = 2 * motion_model.dim_dx
    return observability_along(motion_model, measurements, x, [u] * steps, dt_s)


def _directions(
    null: FloatArray, names: Sequence[str], held: set[int]
) -> tuple[NullDirection, ...]:
    """The null space as readable directions: the held states' own axes left out, the rest
    reduced to a staircase (row echelon) form so that a single-state direction shows alone."""
    if not null.size:
        return ()
    keep = [i for i in range(len(names)) if i not in held]
    basis = null[keep, :]
    # drop the directions that are only held states
    cols = [k for k in range(basis.shape[1]) if np.linalg.norm(basis[:, k]) > _PROJECTION_TOL]
    if not cols:
        return ()
    # orthonormal basis of the null space restricted to the free states, then reduced
    q, _ = np.linalg.qr(basis[:, cols])
    r = _echelon(q.T)
    out: list[NullDirection] = []
    for raw in r:
        norm = np.linalg.norm(raw)
        if norm < _PROJECTION_TOL:
            continue
        row = raw / norm
        weights = tuple(
            (names[keep[i]], float(row[i])) for i in range(len(keep)) if abs(row[i]) > _SHOW_TOL
        )
        if weights:
            out.append(NullDirection(weights))
    return tuple(out)


def _echelon(a: FloatArray) -> FloatArray:
    """Reduced row echelon form with partial pivoting (rows span the same space)."""
    m = np.array(a, dtype=np.float64)
    rows, cols = m.shape
    r = 0
    for c in range(cols):
        if r >= rows:
            break
        p = r + int(np.argmax(np.abs(m[r:, c])))
        if abs(m[p, c]) < 1e-9:
            continue
        m[[r, p]] = m[[p, r]]
        m[r] = m[r] / m[r, c]
        for i in range(rows):
            if i != r:
                m[i] = m[i] - m[i, c] * m[r]
        r += 1
    return m[:r]


def analyse_observability(
    motion_model: MotionModel,
    measurements: Sequence[tuple[str, str, MeasurementModel]],
    gravity_m_s2: float = 9.80665,
) -> tuple[ObservabilityResult, ObservabilityResult]:
    """The observability at rest and along a generic motion (see the module's text)."""
    steps = 2 * motion_model.dim_dx
    x_rest = np.asarray(motion_model.initial_state(), dtype=np.float64)
    rest_u = generic_inputs(motion_model, moving=False, gravity_m_s2=gravity_m_s2, steps=steps)
    rest = observability_along(motion_model, measurements, x_rest, rest_u)
    moving = observability_along(
        motion_model,
        measurements,
        generic_state(motion_model, held=rest.held),
        generic_inputs(motion_model, moving=True, gravity_m_s2=gravity_m_s2, steps=steps),
    )
    return rest, moving
