"""The building MPC as an optimal-control problem: LP (the paper's Eq. 8) or QP (Eq. 9).

States are ordered ``[T_wall^1..T_wall^n, T_zone^1..T_zone^n]`` (two variables, so that comfort
bounds are plain variable bounds), inputs ``u^l`` = cooling power (W thermal), disturbances
``[T_amb; Q_sol^1..n; Q_int^1..n]`` on the grid points. Parameters, set at every MPC step
without rebuilding: the initial state, the disturbance forecast, the comfort bounds and set
point. The problem is built once per cluster and horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse as sp

from sccopt.buildings import BuildingCluster
from sccopt.errors import SccoptInputError
from sccopt.ocp.grid import TimeGrid
from sccopt.ocp.models import DescriptorModel
from sccopt.ocp.problem import OptimalControlProblem

JOULES_PER_KWH = 3.6e6


@dataclass
class BuildingMPCProblem:
    """The declared problem and the symbols a controller sets or reads.

    Attributes
    ----------
    ocp : the OptimalControlProblem
    grid : the control grid (step s, n intervals)
    wall, zone : (n_b, N+1) state variables, °C
    cooling : (n_b, N) cooling power, W thermal
    initial_wall, initial_zone : (n_b, 1) parameters, °C
    ambient : (1, N+1) parameter, °C; solar, internal : (n_b, N+1) parameters, W
    lower, upper, setpoint : (n_b, N) parameters on the points 1..N, °C
    """

    ocp: OptimalControlProblem
    grid: TimeGrid
    wall: ca.MX
    zone: ca.MX
    cooling: ca.MX
    initial_wall: ca.MX
    initial_zone: ca.MX
    ambient: ca.MX
    solar: ca.MX
    internal: ca.MX
    lower: ca.MX
    upper: ca.MX
    setpoint: ca.MX
    energy_kwh: ca.MX


def permuted_cluster_model(cluster: BuildingCluster) -> DescriptorModel:
    """Eq. 3 with states ``[T_wall^1..n, T_zone^1..n]`` and disturbances ``[T_amb, Q_sol^1..n, Q_int^1..n]``.

    The ambient temperature is one shared input (its columns of B_w summed).
    """
    n = cluster.n_buildings
    a, b_u, b_w = cluster.block_diagonal_matrices()
    order = np.r_[np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)]
    perm = sp.csr_array((np.ones(2 * n), (np.arange(2 * n), order)), shape=(2 * n, 2 * n))
    a_p = perm @ a @ perm.T
    b_u_p = perm @ b_u
    b_w_p = perm @ b_w
    t_amb = sp.csc_array(b_w_p[:, 0::3].sum(axis=1).reshape(-1, 1))
    b_w_shared = sp.hstack([t_amb, b_w_p[:, 1::3], b_w_p[:, 2::3]], format="csc")
    return DescriptorModel(a_p, b_u_p, b_w_shared, name=f"cluster of {n} buildings")


def building_mpc_problem(cluster: BuildingCluster, grid: TimeGrid, *, comfort_weight: float = 0.0,
                         discretisation: str = "zoh", soft_comfort_weight: float | None = None) -> BuildingMPCProblem:
    """Build the building MPC once.

    Cost: HVAC electric energy Σ_k Σ_l u_k^l h / COP^l in kWh (Eq. 8), plus
    ``comfort_weight`` · Σ (T_zone − T_d)² in K² (Eq. 9's γ; 0 gives the LP). With
    ``soft_comfort_weight`` the comfort bounds become soft (a linear penalty in kWh per K per
    step); otherwise they are hard variable bounds.
    """
    if not np.isfinite(comfort_weight) or comfort_weight < 0:
        raise SccoptInputError(f"comfort_weight (gamma) = {comfort_weight!r} is not allowed; a number >= 0 is required")
    n, N = cluster.n_buildings, grid.n
    ocp = OptimalControlProblem()
    initial_wall = ocp.parameter(n, 1, "initial_wall", value=np.full(n, 24.0))
    initial_zone = ocp.parameter(n, 1, "initial_zone", value=np.full(n, 24.0))
    ambient = ocp.parameter(1, N + 1, "ambient", value=np.full((1, N + 1), 30.0))
    solar = ocp.parameter(n, N + 1, "solar", value=np.zeros((n, N + 1)))
    internal = ocp.parameter(n, N + 1, "internal", value=np.zeros((n, N + 1)))
    lower = ocp.parameter(n, N, "lower", value=np.full((n, N), 21.0))
    upper = ocp.parameter(n, N, "upper", value=np.full((n, N), 25.0))
    setpoint = ocp.parameter(n, N, "setpoint", value=np.full((n, N), 23.0))
    inf = ca.DM.inf(n, N)
    wall = ocp.state(n, grid, "wall", lower=ca.horzcat(initial_wall, -inf), upper=ca.horzcat(initial_wall, inf),
                     scale=10.0)
    if soft_comfort_weight is None:
        zone_lower, zone_upper = ca.horzcat(initial_zone, lower), ca.horzcat(initial_zone, upper)
    else:
        zone_lower, zone_upper = ca.horzcat(initial_zone, -inf), ca.horzcat(initial_zone, inf)
    zone = ocp.state(n, grid, "zone", lower=zone_lower, upper=zone_upper, scale=10.0)
    capacity = np.asarray(cluster.cooling_capacity)
    cooling = ocp.control(n, grid, "cooling", lower=0.0, upper=np.repeat(capacity[:, None], N, axis=1),
                          scale=np.repeat(capacity[:, None], N, axis=1))
    model = permuted_cluster_model(cluster)
    ocp.dynamics(model, ca.vertcat(wall, zone), cooling, ca.vertcat(ambient, solar, internal), grid=grid,
                 method=discretisation)
    per_kwh = ca.DM(grid.step / (np.asarray(cluster.cop) * JOULES_PER_KWH)).T
    energy = ca.sum2(ca.mtimes(per_kwh, cooling))
    ocp.add_cost(energy, "energy")
    if comfort_weight > 0:
        ocp.add_cost(comfort_weight * ca.sumsqr(zone[:, 1:] - setpoint), "comfort")
    if soft_comfort_weight is not None:
        ocp.soft_bounded(lower, zone[:, 1:], upper, soft_comfort_weight, name="soft_comfort")
    return BuildingMPCProblem(ocp, grid, wall, zone, cooling, initial_wall, initial_zone, ambient, solar, internal,
                              lower, upper, setpoint, energy)
