"""The plant: every building advanced at once by exact zero-order hold."""

from __future__ import annotations

import numpy as np

from sccopt.buildings import BuildingCluster
from sccopt.disturbances.spec import Disturbances


class BuildingPlant:
    """Exact ZOH plant of a building cluster at a fixed step.

    The disturbances are held constant over each step at their value at the step's start, and
    so is the cooling power. ``advance`` costs two small batched products per step; the
    disturbance contribution of every step is precomputed once.
    """

    def __init__(self, cluster: BuildingCluster, disturbances: Disturbances, step: float) -> None:
        self.cluster = cluster
        self.disturbances = disturbances  # the true series (the grid plant reads its misc load)
        self.step = float(step)
        a_d, b_u, b_w = cluster.zoh_matrices(self.step)
        self._a_d = a_d
        self._b_u = b_u[:, :, 0]
        w = disturbances.stacked(slice(None))  # (T, n, 3)
        self._disturbance_term = np.einsum("nij,tnj->tni", b_w, w)  # (T, n, 2)

    def advance(self, state: np.ndarray, cooling_power: np.ndarray, k: int) -> np.ndarray:
        """State (n, 2) = [T_wall, T_zone] °C after step ``k`` with cooling (n,) W thermal."""
        return (
            np.einsum("nij,nj->ni", self._a_d, state)
            + self._b_u * cooling_power[:, None]
            + self._disturbance_term[k]
        )
