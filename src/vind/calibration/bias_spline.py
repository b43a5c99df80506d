"""Time-varying sensor biases: a uniform B-spline of the sensor's own clock and its random-walk
prior (the design's continuous bias term).

A bias modelled as a random walk of density ``σ_w`` (unit/√s per component, ``Q = diag(σ_w²)``)
is represented by a coarse cubic B-spline ``b(t) = Σ_j B_j(t) c_j`` and penalised by

    (1/T) ∫₀ᵀ ‖ḃ(t)‖²_{Q⁻¹} dt  =  ‖L c‖²,

weighted by the inverse of the experiment's duration ``T`` so that, in the objective where each
sensor's residuals are averaged over its samples, the prior has the weight of one sensor. The
integral is a quadratic form of the control points, ``cᵀ (G ⊗ Q⁻¹) c / T`` with ``G`` the Gram
matrix of the basis functions' time derivatives (exact Gauss–Legendre quadrature per segment);
``L`` is its square root. A constant bias has ``ḃ = 0``: the prior leaves the mean bias free
and only resists changes, as strongly as the random walk makes them unlikely.

The bias is a function of the sensor's own clock (its stamps), not of the shifted time: it
drifts with the sensor, and it does not then enter the time offset's Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from vind.calibration.bspline import UniformGrid, basis_matrix, polynomial_weights
from vind.errors import CalibrationError

__all__ = ["BiasSpline"]

FloatArray = NDArray[np.float64]

#: Cubic: a smooth drift whose derivative, which the prior penalises, is continuous.
BIAS_SPLINE_ORDER = 4


@dataclass(frozen=True, eq=False)
class BiasSpline:
    """The time-varying bias of one sensor.

    Attributes:
        grid: the bias spline's knots, on the sensor's clock (s from the problem's origin).
        dim: bias components d.
        walk: (d,) random-walk densities σ_w (bias unit per √s).
        duration_s: T, the experiment's duration weighting the prior.
    """

    grid: UniformGrid
    dim: int
    walk: FloatArray
    duration_s: float
    #: the solver asks for the same series' basis and the same prior at every evaluation of
    #: the objective: each is built once (the basis per time array, held with it)
    _bases: dict[int, tuple[FloatArray, FloatArray]] = field(
        default_factory=dict, init=False, repr=False
    )
    _priors: dict[float, FloatArray] = field(default_factory=dict, init=False, repr=False)

    @staticmethod
    def covering(
        t_start_s: float,
        t_end_s: float,
        spacing_s: float,
        walk: tuple[float, ...],
        dim: int,
    ) -> BiasSpline:
        """The bias spline over ``[t_start_s, t_end_s]`` with knots ``spacing_s`` apart.

        Raises:
            CalibrationError: a non-positive spacing or density, or a density count other
                than 1 or ``dim``.
        """
        if not spacing_s > 0:
            raise CalibrationError(f"bias knot spacing: expected a positive time, got {spacing_s}")
        w = np.asarray(walk, dtype=np.float64)
        if w.ndim != 1 or w.shape[0] not in (1, dim) or not np.all(w > 0):
            raise CalibrationError(
                f"bias random walk: expected 1 or {dim} positive densities, got {tuple(walk)}"
            )
        grid = UniformGrid.covering(t_start_s, t_end_s, spacing_s, BIAS_SPLINE_ORDER)
        return BiasSpline(grid, dim, np.broadcast_to(w, (dim,)).copy(), t_end_s - t_start_s)

    @property
    def n_control(self) -> int:
        return self.grid.n_control

    @property
    def size(self) -> int:
        """Number of parameters (control points × components)."""
        return self.grid.n_control * self.dim

    def basis(self, t_s: FloatArray) -> FloatArray:
        """(N, n_control) basis values at the times ``t_s`` (dense; k non-zeros per row;
        built once per array of times, which must not change in place)."""
        hit = self._bases.get(id(t_s))
        if hit is not None and hit[0] is t_s:
            return hit[1]
        out = self._basis(t_s)
        out.setflags(write=False)
        self._bases[id(t_s)] = (t_s, out)
        return out

    def _basis(self, t_s: FloatArray) -> FloatArray:
        seg, u = self.grid.locate(np.asarray(t_s, dtype=np.float64))
        Bk = polynomial_weights(basis_matrix(self.grid.order), u, 0, self.grid.dt_s)
        out = np.zeros((u.shape[0], self.n_control))
        rows = np.arange(u.shape[0])[:, None]
        out[rows, seg[:, None] + np.arange(self.grid.order)[None, :]] = Bk
        return out

    def values(self, control: FloatArray, t_s: FloatArray) -> FloatArray:
        """(N, d) bias at the times ``t_s`` from the (n_control, d) control points."""
        out: FloatArray = self.basis(t_s) @ control
        return out

    def mean_weights(self) -> FloatArray:
        """(n_control,) weights ``a`` with ``mean_t b(t) = Σ_j a_j c_j`` over the domain."""
        t = np.linspace(self.grid.t0_s, self.grid.t_end_s, 20 * self.grid.n_segments + 1)
        out: FloatArray = self._basis(t).mean(axis=0)
        return out

    def prior_sqrt(self, weight: float = 1.0) -> FloatArray:
        """``L`` with ``‖L c‖² = weight · (1/T) ∫ ‖ḃ‖²_{Q⁻¹} dt`` for ``c`` the control points
        flattened row by row (control point, then component); shape (size, size)."""
        hit = self._priors.get(weight)
        if hit is None:
            hit = self._prior_sqrt(weight)
            hit.setflags(write=False)
            self._priors[weight] = hit
        return hit

    def _prior_sqrt(self, weight: float) -> FloatArray:
        k, dt = self.grid.order, self.grid.dt_s
        xq, wq = np.polynomial.legendre.leggauss(k)
        u = 0.5 * (xq + 1.0)
        D = polynomial_weights(basis_matrix(k), u, 1, dt)  # (k, k) ḃ weights at the nodes
        G_seg = (D.T * (0.5 * wq * dt)) @ D  # ∫ over one segment (dt = Δt du)
        n = self.n_control
        G = np.zeros((n, n))
        for i in range(self.grid.n_segments):
            G[i : i + k, i : i + k] += G_seg
        full = np.kron(G, np.diag(1.0 / np.square(self.walk))) * (weight / self.duration_s)
        w, V = np.linalg.eigh(0.5 * (full + full.T))
        out: FloatArray = (V * np.sqrt(np.maximum(w, 0.0))).T
        return out
