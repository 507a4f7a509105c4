"""The joint building–grid MPC (the paper's Eq. 10) on a multi-rate grid: one sparse QP per window.

Buildings (2R2C, exact ZOH) live on the slow grid (default 300 s); the grid's swing equations
(Eq. 6, a descriptor DAE) on the fast grid nested inside (default 10 s, Gear/BDF). Each
building's cooling is held over its fast sub-steps by construction, its electric power
``u / COP`` enters the grid's bus balance through ``b_kl``; generator mechanical powers are
decided on the fast grid.

Cost, every weight configurable (:class:`JointWeights`), all terms in $ so that they compare:
generator cost (the case's quadratic gencost), comfort ``Σ (T_zone − T_d)²``, frequency
``Σ Δf²`` (Hz) and angle spread, ramping ``Σ ΔP_m²`` (MW), tracking of the building plan of a
long-horizon LP-MPC, and penalties of the soft comfort bounds and the soft frequency band.

``JointProblem.solver()`` solves it with :data:`DEFAULT_BACKEND` (Clarabel: OSQP is not yet
reliable on this QP, see docs/joint.md); ``"osqp_joint"`` (the OSQP profile for it: loose ADMM
tolerances, then polishing), ``"highs"``, ``"ipopt"`` or any backend or profile by choice.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import casadi as ca
import numpy as np
import scipy.sparse as sp

from sccopt.buildings import BuildingCluster
from sccopt.control.building_problem import permuted_cluster_model
from sccopt.control.joint_grid_part import declare_grid_part, soft_band
from sccopt.errors import SccoptInputError
from sccopt.grid.swing import GridModel
from sccopt.ocp.grid import MultiRateGrid, to_dm
from sccopt.ocp.problem import OptimalControlProblem

#: The backend or profile :meth:`JointProblem.solver` uses unless told otherwise.
DEFAULT_BACKEND = "clarabel"


@dataclass(frozen=True)
class JointWeights:
    """Weights of the joint cost ($ per unit named; every one must be >= 0 — a negative weight
    would make the QP non-convex).

    Attributes
    ----------
    generator_cost : multiplier of the case's generator cost ($/h with P in MW), dimensionless
    comfort : $ per K² of (T_zone − T_d)² per building and slow point
    frequency : $ per Hz² of bus frequency deviation per fast point and bus
    angle_spread : $ per rad² of bus-angle deviation from their mean, per fast point and bus
    ramp : $ per MW² of generator power change per fast step
    plan : $ per (cooling change / capacity)² from the building plan, per building and slow step
    comfort_violation : $ per K of soft comfort-bound violation per building and slow point
    frequency_violation : $ per Hz of soft frequency-band violation per bus and fast point
    """

    generator_cost: float = 1.0
    comfort: float = 0.5
    frequency: float = 1.0e4
    angle_spread: float = 0.0
    ramp: float = 1.0
    plan: float = 1.0
    comfort_violation: float = 1.0e3
    frequency_violation: float = 1.0e5

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0:
                raise SccoptInputError(f"weights.{f.name} = {value!r} is not allowed; a finite number >= 0 is "
                                       "required (a negative weight makes the QP non-convex)")


@dataclass
class JointProblem:
    """The declared joint QP and the symbols a controller sets or reads (SI; grid in pu, rad, rad/s).

    ``comfort_violation`` (n_b, S), K, and ``frequency_violation`` (n_bus, F), rad/s: the slacks of
    the soft comfort bounds and the soft frequency band (``None`` when that bound is hard or absent).
    """

    ocp: OptimalControlProblem
    grid: MultiRateGrid
    wall: ca.MX
    zone: ca.MX
    cooling: ca.MX
    grid_state: ca.MX
    mechanical_power: ca.MX
    hvac_pu: ca.MX
    building_parameters: dict[str, ca.MX]
    grid_parameters: dict[str, ca.MX]
    comfort_violation: ca.MX | None = None
    frequency_violation: ca.MX | None = None

    def solver(self, backend: str = DEFAULT_BACKEND, **options):
        """A persistent solver of this window's QP (:meth:`OptimalControlProblem.solver`): Clarabel by
        default; ``"osqp_joint"``, ``"highs"``, ``"ipopt"`` or any backend or profile by choice."""
        return self.ocp.solver(backend, **options)


def joint_problem(cluster: BuildingCluster, grid_model: GridModel, grid: MultiRateGrid, *,
                  weights: JointWeights = JointWeights(), frequency_band_hz: float = 0.05,
                  ramp_limit_mw_per_min: float | None = None, bdf_order: int = 2) -> JointProblem:
    """Build the joint QP of one window once; re-solve it with new parameters every slow step.

    Parameters set each window: ``initial_wall``, ``initial_zone`` (n_b,), ``ambient`` (1, S+1),
    ``solar``, ``internal`` (n_b, S+1), ``lower``, ``upper``, ``setpoint`` (n_b, S), ``plan``
    (n_b, S) cooling of the building LP-MPC's plan, W; ``grid_initial`` (n_x,), ``fixed_load``
    (n_bus, F+1) pu, ``misc_load`` (n_bus, F+1) pu (the buildings' miscellaneous load summed per bus),
    ``previous_power`` (n_gen,) pu, ``generator_limit`` (n_gen,) pu available capacity (default
    pmax; lower it for a derated unit); S slow, F fast steps. The grid model's own building inputs
    are not used: building loads enter as per-bus aggregates (:mod:`sccopt.control.joint_grid_part`).
    """
    if grid_model.n_buildings != cluster.n_buildings:
        raise SccoptInputError(f"the grid model connects {grid_model.n_buildings} buildings; the cluster has "
                               f"{cluster.n_buildings}")
    net = grid_model.network
    n, S = cluster.n_buildings, grid.n_slow
    ocp = OptimalControlProblem()
    p = {
        "initial_wall": ocp.parameter(n, 1, "initial_wall", value=np.full(n, 24.0)),
        "initial_zone": ocp.parameter(n, 1, "initial_zone", value=np.full(n, 23.0)),
        "ambient": ocp.parameter(1, S + 1, "ambient", value=np.full((1, S + 1), 30.0)),
        "solar": ocp.parameter(n, S + 1, "solar", value=np.zeros((n, S + 1))),
        "internal": ocp.parameter(n, S + 1, "internal", value=np.zeros((n, S + 1))),
        "lower": ocp.parameter(n, S, "lower", value=np.full((n, S), 21.0)),
        "upper": ocp.parameter(n, S, "upper", value=np.full((n, S), 25.0)),
        "setpoint": ocp.parameter(n, S, "setpoint", value=np.full((n, S), 23.0)),
        "plan": ocp.parameter(n, S, "plan", value=np.zeros((n, S))),
    }
    inf = ca.DM.inf(n, S)
    capacity = np.repeat(np.asarray(cluster.cooling_capacity)[:, None], S, axis=1)
    wall = ocp.state(n, grid.slow, "wall", lower=ca.horzcat(p["initial_wall"], -inf),
                     upper=ca.horzcat(p["initial_wall"], inf), scale=10.0)
    zone = ocp.state(n, grid.slow, "zone", lower=ca.horzcat(p["initial_zone"], -inf),
                     upper=ca.horzcat(p["initial_zone"], inf), scale=10.0)
    cooling = ocp.control(n, grid.slow, "cooling", lower=0.0, upper=capacity, scale=capacity)
    ocp.dynamics(permuted_cluster_model(cluster), ca.vertcat(wall, zone), cooling,
                 ca.vertcat(p["ambient"], p["solar"], p["internal"]), grid=grid.slow, method="zoh",
                 name="building_dynamics")

    # the grid part (shared with the ADMM grid subproblem); HVAC electric power u / COP per bus, pu
    base_w = net.base_mva * 1e6
    incidence = sp.csr_array(grid_model.building_incidence * (1.0 / (np.asarray(cluster.cop) * base_w))[None, :])
    w = weights
    g = declare_grid_part(ocp, grid_model, grid, ca.mtimes(to_dm(incidence), cooling), w,
                          frequency_band_hz=frequency_band_hz, ramp_limit_mw_per_min=ramp_limit_mw_per_min,
                          bdf_order=bdf_order)

    # the building terms of the cost
    if w.comfort:
        ocp.add_cost(w.comfort * ca.sumsqr(zone[:, 1:] - p["setpoint"]), "comfort")
    if w.plan:
        ocp.add_cost(w.plan * ca.sumsqr((cooling - p["plan"]) / ca.DM(capacity)), "plan")
    comfort_slack = None
    if w.comfort_violation:
        comfort_slack = soft_band(ocp, p["lower"], zone[:, 1:], p["upper"], w.comfort_violation, 0.1,
                                  "soft_comfort")
    else:
        ocp.bounded(p["lower"], zone[:, 1:], p["upper"], "comfort")
    return JointProblem(ocp, grid, wall, zone, cooling, g.grid_state, g.mechanical_power, g.hvac_pu, p, g.parameters,
                        comfort_slack, g.frequency_violation)
