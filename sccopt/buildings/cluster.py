"""A cluster of independent buildings (the paper's Eq. 3), stored as parameter arrays.

The cluster never builds one expression graph per building: the continuous model is one
CasADi Function (:func:`~sccopt.buildings.rc_model.dynamics_function`) mapped over the
buildings, and the block-diagonal matrices of Eq. 3 are assembled as scipy.sparse objects.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import casadi as ca
import numpy as np
import scipy.sparse as sp

from sccopt.buildings import rc_model
from sccopt.buildings.parameters import BuildingParameters
from sccopt.errors import SccoptInputError
from sccopt.validation import positive_finite_array

_ARRAY_FIELDS = ("r1", "r2", "r_win", "c_wall", "c_zone", "cooling_capacity", "cop", "floor_area")


@dataclass(frozen=True)
class BuildingCluster:
    """Parameters of ``n`` buildings, one array of length ``n`` per field.

    The fields and their units are those of
    :class:`~sccopt.buildings.parameters.BuildingParameters`; ``names`` labels each building
    and ``archetypes`` names the archetype it was drawn from.
    """

    r1: np.ndarray
    r2: np.ndarray
    r_win: np.ndarray
    c_wall: np.ndarray
    c_zone: np.ndarray
    cooling_capacity: np.ndarray
    cop: np.ndarray
    floor_area: np.ndarray
    names: tuple[str, ...] = field(default=())
    archetypes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        n = None
        for name in _ARRAY_FIELDS:
            array = positive_finite_array(f"BuildingCluster.{name}", np.atleast_1d(getattr(self, name)))
            if array.ndim != 1:
                raise SccoptInputError(
                    f"BuildingCluster.{name} has shape {array.shape}; a 1-D array is required"
                )
            if n is None:
                n = array.size
            elif array.size != n:
                raise SccoptInputError(
                    f"BuildingCluster.{name} has {array.size} entries; "
                    f"every field needs {n} (one per building)"
                )
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        names = tuple(self.names) or tuple(f"building_{i}" for i in range(n))
        archetypes = tuple(self.archetypes) or ("custom",) * n
        for label, values in (("names", names), ("archetypes", archetypes)):
            if len(values) != n:
                raise SccoptInputError(
                    f"BuildingCluster.{label} has {len(values)} entries; {n} are required"
                )
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "archetypes", archetypes)

    @classmethod
    def from_parameters(
        cls, buildings: Sequence[BuildingParameters], names: Sequence[str] = ()
    ) -> BuildingCluster:
        """Stack validated single-building parameters into a cluster."""
        if not buildings:
            raise SccoptInputError("buildings = [] is not allowed; at least one building is required")
        columns = {f.name: np.array([getattr(b, f.name) for b in buildings]) for f in fields(BuildingParameters)}
        return cls(**columns, names=tuple(names))

    @property
    def n_buildings(self) -> int:
        """Number of buildings."""
        return int(self.r1.size)

    def __len__(self) -> int:
        return self.n_buildings

    def building(self, index: int) -> BuildingParameters:
        """The parameters of building ``index``."""
        return BuildingParameters(**{name: float(getattr(self, name)[index]) for name in _ARRAY_FIELDS})

    @property
    def peak_electric_power(self) -> np.ndarray:
        """HVAC electric power at full cooling capacity, W, per building."""
        return self.cooling_capacity / self.cop

    # --- continuous model ---------------------------------------------------------------

    def parameter_matrix(self) -> np.ndarray:
        """The ``p`` input of the mapped dynamics Function: (5, n) rows r1, r2, r_win, C, C_zone."""
        return np.vstack([self.r1, self.r2, self.r_win, self.c_wall, self.c_zone])

    def dynamics_function(self) -> ca.Function:
        """``F(X, U, W, P) -> Xdot`` with X (2, n), U (1, n), W (3, n), P (5, n).

        One single-building CasADi Function mapped over the ``n`` buildings (``Function.map``).
        """
        return rc_model.dynamics_function().map(self.n_buildings)

    def batched_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-building Eq. 2 matrices stacked on a leading axis: (n,2,2), (n,2,1), (n,2,3)."""
        a = rc_model.state_matrix(self.r1, self.r2, self.r_win, self.c_wall, self.c_zone)
        b_w = rc_model.disturbance_matrix(self.r2, self.r_win, self.c_wall, self.c_zone)
        b_u = np.zeros((self.n_buildings, 2, 1))
        b_u[:, 1, 0] = -1.0 / self.c_zone
        return a, b_u, b_w

    def block_diagonal_matrices(self) -> tuple[sp.csr_array, sp.csr_array, sp.csr_array]:
        """Eq. 3's ``A_X`` (2n, 2n), ``B_uX`` (2n, n), ``B_wX`` (2n, 3n) as sparse arrays.

        Ordering: ``X_b = [x^1, x^2, ...]`` with ``x^l = [T_wall, T_zone]``,
        ``U = [u^1, ...]``, ``W = [w^1, ...]`` with ``w^l = [T_amb, Q_sol, Q_int]``.
        """
        a, b_u, b_w = self.batched_matrices()
        return _block_diag(a), _block_diag(b_u), _block_diag(b_w)

    def zoh_matrices(self, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ZOH matrices for a step of ``step`` seconds: (n,2,2), (n,2,1), (n,2,3)."""
        a, b_u, b_w = self.batched_matrices()
        a_d, b_d = rc_model.zoh_discretise(a, np.concatenate([b_u, b_w], axis=-1), step)
        return a_d, b_d[..., :1], b_d[..., 1:]


def _block_diag(blocks: np.ndarray) -> sp.csr_array:
    """Block-diagonal sparse array from an (n, r, c) stack, built without a Python loop."""
    n, r, c = blocks.shape
    rows = (np.arange(n)[:, None, None] * r + np.arange(r)[None, :, None]) + 0 * np.arange(c)
    cols = (np.arange(n)[:, None, None] * c + np.arange(c)[None, None, :]) + 0 * rows
    return sp.csr_array((blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(n * r, n * c))
