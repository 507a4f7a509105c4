"""Backward differentiation formulas (BDF / Gear) of order k = 1..6 with a Radau IIA start-up.

Step ``n -> n+1`` (``n >= k-1``)::

    E Σ_{j=0}^{k} α_j x_{n+1-j} = h β f(x_{n+1}, u_n, w_{n+1})

with the standard fixed-step coefficients (``Σ_{j=1}^{k} (1/j) ∇^j x_{n+1} = h f_{n+1}``,
normalised to ``α_0 = 1``). The first ``k−1`` intervals, which lack history, are integrated with
Radau IIA collocation of degree ``s = ⌈(k+1)/2⌉`` (order ``2s−1 >= k``) whose stage disturbances
are interpolated by the degree-k polynomial through ``w(t_0..t_k)``, so the start-up keeps the
global order k (a lower-order BDF start-up would not). Accepts index-1 DAEs (singular E).
"""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np

from sccopt.errors import SccoptInputError
from sccopt.ocp.discretisation.base import Discretisation, NewVariable, times_E
from sccopt.ocp.discretisation.collocation import collocation_nodes, collocation_residual
from sccopt.ocp.models import ContinuousModel

MAX_ORDER = 6


def bdf_coefficients(order: int) -> tuple[list[Fraction], Fraction]:
    """Exact ``(α_0..α_k, β)`` of BDF-k with ``α_0 = 1`` (α_j multiplies ``x_{n+1-j}``)."""
    a = [Fraction(0)] * (order + 1)
    for j in range(1, order + 1):
        for i in range(j + 1):
            a[i] += Fraction((-1) ** i * math.comb(j, i), j)
    return [c / a[0] for c in a], 1 / a[0]


class BDF(Discretisation):
    """BDF of order 1–6 (``order=1`` is implicit Euler); Radau IIA start-up for the first k−1 steps."""

    name = "bdf"

    def __init__(self, order: int = 2) -> None:
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= MAX_ORDER:
            raise SccoptInputError(
                f"bdf: order = {order!r} is not allowed; an integer from 1 to {MAX_ORDER} is required")
        self._order = int(order)
        alpha, beta = bdf_coefficients(self._order)
        self.alpha = [float(c) for c in alpha]
        self.beta = float(beta)
        self.startup_degree = math.ceil((self._order + 1) / 2)

    def __repr__(self) -> str:
        return f"BDF(order={self._order})"

    @property
    def order(self) -> int:
        return self._order

    def residual(self, model: ContinuousModel, X: ca.MX, U: ca.MX, W: ca.MX, P: ca.MX, h: float,
                 new_variable: NewVariable) -> ca.MX:
        X, U, W, P, h, N = self._prepare(model, X, U, W, P, h)
        k = self._order
        n_start = min(k - 1, N)
        parts = []
        if n_start:
            parts.append(self._startup(model, X, U, W, P, h, new_variable, n_start))
        if N > n_start:
            # interval n (n = k-1..N-1) ends at column n+1; x_{n+1-j} is the slice starting at k-j
            history = sum(self.alpha[j] * X[:, k - j:N + 1 - j] for j in range(k + 1))
            f = model.rhs(X[:, k:], U[:, k - 1:], W[:, k:], P)
            parts.append(times_E(model, history) - (h * self.beta) * f)
        return ca.horzcat(*parts)

    def _startup(self, model: ContinuousModel, X: ca.MX, U: ca.MX, W: ca.MX, P: ca.MX, h: float,
                 new_variable: NewVariable, n_start: int) -> ca.MX:
        """Radau IIA residuals of the first ``n_start`` intervals (stage w from a degree-k interpolant)."""
        nodes = collocation_nodes(self.startup_degree, "radau")
        n_points = min(self._order, X.shape[1] - 1) + 1  # grid points t_0..t_m used to interpolate w
        grid = np.arange(n_points, dtype=float)
        W_stages = []
        for tau in nodes:
            times = np.arange(n_start) + tau  # stage times in units of h
            weights = np.array([[_lagrange(grid, j, t) for t in times] for j in range(n_points)])  # (m+1, n_start)
            W_stages.append(ca.mtimes(W[:, :n_points], ca.DM(weights)) if W.shape[0] else ca.MX(0, n_start))
        return collocation_residual(model, X[:, :n_start + 1], U[:, :n_start], W_stages, P, h, new_variable,
                                    nodes, f"bdf{self._order}_startup")


def _lagrange(grid: np.ndarray, j: int, t: float) -> float:
    """The j-th Lagrange basis polynomial on ``grid`` evaluated at ``t``."""
    others = np.delete(grid, j)
    return float(np.prod((t - others) / (grid[j] - others)))
