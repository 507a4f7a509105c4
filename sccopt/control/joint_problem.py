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
    ``previous_power`` (n_gen,) pu; S slow, F fast steps. The grid model's own building inputs are
    not used: building loads enter as per-bus aggregates.
    """
    if grid_model.n_buildings != cluster.n_buildings:
        raise SccoptInputError(f"the grid model connects {grid_model.n_buildings} buildings; the cluster has "
                               f"{cluster.n_buildings}")
    net = grid_model.network
    n, S = cluster.n_buildings, grid.n_slow
    F = grid.fast.n
    h_fast = grid.fast.step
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
    x0, u0, w0 = grid_model.operating_point()
    q = {
        "grid_initial": ocp.parameter(grid_model.model.n_x, 1, "grid_initial", value=x0),
        "fixed_load": ocp.parameter(net.n_bus, F + 1, "fixed_load",
                                    value=np.tile(w0[grid_model.fixed_load_disturbances][:, None], F + 1)),
        "misc_load": ocp.parameter(net.n_bus, F + 1, "misc_load", value=np.zeros((net.n_bus, F + 1))),
        "previous_power": ocp.parameter(net.n_gen, 1, "previous_power", value=u0[grid_model.mechanical_power_inputs]),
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

    # grid: states on the fast points, mechanical power on the fast intervals
    nx = grid_model.model.n_x
    state_scale = np.where(np.arange(nx) < grid_model.n_node, 0.1, 0.01)[:, None] * np.ones((1, F + 1))
    infx = ca.DM.inf(nx, F)
    grid_state = ocp.state(nx, grid.fast, "grid_state", lower=ca.horzcat(q["grid_initial"], -infx),
                           upper=ca.horzcat(q["grid_initial"], infx), scale=state_scale)
    pmin = np.array([g.pmin_mw for g in net.generators]) / net.base_mva
    pmax = np.array([g.pmax_mw for g in net.generators]) / net.base_mva
    power = ocp.control(net.n_gen, grid.fast, "mechanical_power", lower=np.repeat(pmin[:, None], F, axis=1),
                        upper=np.repeat(np.minimum(pmax, 1e3)[:, None], F, axis=1))
    # buildings' HVAC electric power summed per bus (an explicit slow variable, so that each fast
    # bus-balance row references one aggregate instead of every building: a much sparser QP)
    base_w = net.base_mva * 1e6
    incidence = sp.csr_array(grid_model.building_incidence * (1.0 / (np.asarray(cluster.cop) * base_w))[None, :])
    bus_hvac = ocp.variable(net.n_bus, S, "bus_hvac", lower=0.0, scale=0.1)
    ocp.subject_to(bus_hvac == ca.mtimes(to_dm(incidence), cooling), "bus_hvac_sum")
    hvac_pu = grid.hold(bus_hvac)  # (n_bus, F) on the fast intervals, pu
    # implicit methods use w at the end of each interval: point j carries interval j-1's value
    bus_load = q["fixed_load"] + q["misc_load"] + ca.horzcat(hvac_pu[:, :1], hvac_pu)
    n_b = grid_model.n_buildings  # the model's per-building inputs are unused (zero): loads enter per bus
    ocp.dynamics(grid_model.model, grid_state, ca.vertcat(power, ca.MX(n_b, F)),
                 ca.vertcat(bus_load, ca.MX(n_b, F + 1)), grid=grid.fast, method="bdf", order=bdf_order,
                 name="grid_dynamics")
    if ramp_limit_mw_per_min is not None:
        step_limit = ramp_limit_mw_per_min / net.base_mva * h_fast / 60.0
        steps = ca.horzcat(power[:, :1] - q["previous_power"], ca.diff(power, 1, 1))
        ocp.bounded(-step_limit, steps, step_limit, "ramp_limit")

    # cost
    w = weights
    cost_terms = []
    c2 = np.array([g.cost[0] if g.cost else 0.0 for g in net.generators])
    c1 = np.array([g.cost[1] if g.cost else 0.0 for g in net.generators])
    p_mw = power * net.base_mva
    if w.generator_cost:
        hours = h_fast / 3600.0
        cost_terms.append(w.generator_cost * hours * (ca.sum2(ca.sum1(ca.mtimes(ca.diag(ca.DM(c2)), p_mw * p_mw)))
                                                      + ca.sum2(ca.sum1(ca.mtimes(ca.diag(ca.DM(c1)), p_mw)))))
    if w.comfort:
        cost_terms.append(w.comfort * ca.sumsqr(zone[:, 1:] - p["setpoint"]))
    omega = grid_state[grid_model.bus_frequency_indices.tolist(), 1:]
    to_hz = 1.0 / (2.0 * np.pi)
    if w.frequency:
        cost_terms.append(w.frequency * ca.sumsqr(omega * to_hz))
    if w.angle_spread:
        delta = grid_state[grid_model.bus_angle_indices.tolist(), 1:]
        cost_terms.append(w.angle_spread * ca.sumsqr(delta - ca.repmat(ca.sum1(delta) / net.n_bus, net.n_bus, 1)))
    if w.ramp:
        steps_mw = ca.horzcat(power[:, :1] - q["previous_power"], ca.diff(power, 1, 1)) * net.base_mva
        cost_terms.append(w.ramp * ca.sumsqr(steps_mw))
    if w.plan:
        cost_terms.append(w.plan * ca.sumsqr((cooling - p["plan"]) / ca.DM(capacity)))
    for i, term in enumerate(cost_terms):
        ocp.add_cost(term, f"joint_cost_{i}")
    comfort_slack = frequency_slack = None
    if w.comfort_violation:
        comfort_slack = _soft_band(ocp, p["lower"], zone[:, 1:], p["upper"], w.comfort_violation, 0.1,
                                   "soft_comfort")
    else:
        ocp.bounded(p["lower"], zone[:, 1:], p["upper"], "comfort")
    band = 2.0 * np.pi * frequency_band_hz
    if w.frequency_violation:
        frequency_slack = _soft_band(ocp, -band, omega, band, w.frequency_violation * to_hz, 0.01, "soft_frequency")
    return JointProblem(ocp, grid, wall, zone, cooling, grid_state, power, hvac_pu, p, q,
                        comfort_slack, frequency_slack)


def _soft_band(ocp: OptimalControlProblem, lower, expression: ca.MX, upper, weight: float, scale: float,
               name: str) -> ca.MX:
    """``lower − s ≤ expression ≤ upper + s`` with one slack ``s ≥ 0`` per entry, cost ``weight · Σ s``.

    A value cannot lie below ``lower`` and above ``upper`` at once (``lower ≤ upper``), so one
    slack per entry is the same penalty as a slack per side (:meth:`OptimalControlProblem.soft_bounded`)
    with half the slack variables. ``scale``: the slack's nominal magnitude (K, rad/s).
    """
    rows, cols = expression.shape
    slack = ocp.variable(rows, cols, f"{name}_violation", lower=0.0, scale=scale)
    ocp.bounded(lower, expression + slack, np.inf, f"{name}_lower")
    ocp.bounded(-np.inf, expression - slack, upper, f"{name}_upper")
    ocp.add_cost(weight * ca.sum1(ca.sum2(slack)), name)
    return slack
