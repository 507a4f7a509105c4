"""Closed loop of buildings and grid: every 5 min the joint MPC decides the buildings' cooling and
the generators' mechanical power for the next 5 min; the buildings advance by exact ZOH at the
plant step, the grid's swing DAE by Gear/BDF at the fast step with the true loads.

First version (issue 6 is open): one joint QP per window, optionally tracking the plan of a
long-horizon building MPC (two levels), load steps as the only unannounced disturbances, no
governors in the plant, no comparison run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sccopt.buildings import BuildingCluster
from sccopt.control.joint_problem import JointWeights, joint_problem
from sccopt.errors import SccoptInputError
from sccopt.grid.simulate import LoadStep
from sccopt.grid.swing import GridModel
from sccopt.ocp.discretisation import get_discretisation
from sccopt.ocp.grid import MultiRateGrid
from sccopt.sim.forecast import Forecaster
from sccopt.sim.plant import BuildingPlant


@dataclass
class JointRun:
    """Trajectories of a joint closed loop.

    Attributes
    ----------
    building_time : (T,) s; zone_temperature, cooling_power : (T, n) °C, W thermal (plant step)
    grid_time : (K,) s; grid_state : (K, n_x) rad, rad/s; mechanical_power : (K, n_gen) pu (fast step)
    bus_frequency_hz : (K, n_bus) Hz
    solve_time : (windows,) s per joint QP; status : (windows,) str
    """

    building_time: np.ndarray
    zone_temperature: np.ndarray
    cooling_power: np.ndarray
    grid_time: np.ndarray
    grid_state: np.ndarray
    mechanical_power: np.ndarray
    bus_frequency_hz: np.ndarray
    solve_time: np.ndarray
    status: np.ndarray


def simulate_joint(cluster: BuildingCluster, grid_model: GridModel, plant: BuildingPlant, forecaster: Forecaster,
                   initial_state: np.ndarray, n_windows: int, *, window_slow_steps: int = 1, slow_step: float = 300.0,
                   fast_step: float = 10.0, weights: JointWeights | None = None, backend: str = "clarabel",
                   load_steps: tuple[LoadStep, ...] = (), bdf_order: int = 2, planner=None) -> JointRun:
    """Run the joint MPC for ``n_windows`` slow steps (see the module docstring).

    ``planner``: an optional building MPC (e.g. the LP-MPC with a 12-h horizon, the two-level
    scheme's upper level) re-solved every window; the joint QP tracks its cooling plan.
    """
    grid = MultiRateGrid.from_steps(slow_step, fast_step, window_slow_steps)
    ratio = slow_step / plant.step
    if abs(ratio - round(ratio)) > 1e-9 or abs(plant.step / fast_step - round(plant.step / fast_step)) > 1e-9:
        raise SccoptInputError(f"plant step {plant.step} s must divide the slow step {slow_step} s and be a "
                               f"multiple of the fast step {fast_step} s")
    per_slow, per_plant = int(round(ratio)), int(round(plant.step / fast_step))
    problem = joint_problem(cluster, grid_model, grid, weights=weights or JointWeights(), bdf_order=bdf_order)
    solver = problem.ocp.solver(backend)
    net = grid_model.network
    x_grid, u0, w0 = grid_model.operating_point()
    power_prev = u0[grid_model.mechanical_power_inputs]
    fixed = w0[grid_model.fixed_load_disturbances]
    to_pu = grid_model.building_incidence / (np.asarray(cluster.cop) * net.base_mva * 1e6)[None, :]
    misc_to_pu = grid_model.building_incidence / (net.base_mva * 1e6)
    bdf = get_discretisation("bdf", order=bdf_order)
    F_window = grid.fast_per_slow  # fast steps applied per window (the first slow step)
    state = np.array(initial_state, dtype=float)
    if planner is not None:
        from sccopt.control.base import ControlContext

        planner.reset(ControlContext(cluster, plant.step, forecaster))
    zones, coolings, grid_states, powers, statuses, times = [], [], [x_grid], [], [], []
    n_f = grid.fast.n

    def fixed_load(t0: float, n_points: int, known_at: float | None = None) -> np.ndarray:
        """Fixed bus loads from ``t0`` on; with ``known_at`` only the steps that happened by then
        (unannounced: the MPC learns of a step once it has happened)."""
        t = t0 + np.arange(n_points) * fast_step
        load = np.tile(fixed[:, None], (1, n_points))
        for step in load_steps:
            if known_at is not None and step.time_s > known_at:
                continue
            load[net.bus_index(step.bus)] += np.where(t >= step.time_s, step.step_mw / net.base_mva, 0.0)
        return load

    for w in range(n_windows):
        t0 = w * slow_step
        k0 = w * per_slow
        f = forecaster.window(t0, window_slow_steps * per_slow + 1, plant.step)  # plant-step samples
        slow = forecaster.window(t0, window_slow_steps + 1, slow_step)
        late = forecaster.window(t0 + slow_step - plant.step, window_slow_steps, slow_step).comfort
        misc_fast = np.repeat((misc_to_pu @ f.misc_electric_power.T), per_plant, axis=1)[:, : n_f + 1]
        misc_fast = np.hstack([misc_fast, np.repeat(misc_fast[:, -1:], n_f + 1 - misc_fast.shape[1], axis=1)])
        n = cluster.n_buildings
        values = {
            "initial_wall": state[:, 0], "initial_zone": state[:, 1],
            "ambient": slow.ambient_temperature[None, :], "solar": slow.solar_gain.T, "internal": slow.internal_gain.T,
            "lower": np.broadcast_to(late.lower, (n, window_slow_steps)),
            "upper": np.broadcast_to(late.upper, (n, window_slow_steps)),
            "setpoint": np.broadcast_to(late.setpoint, (n, window_slow_steps)),
            "plan": _plan(planner, t0, state, n, window_slow_steps),
            "grid_initial": x_grid, "fixed_load": fixed_load(t0, n_f + 1, known_at=t0), "misc_load": misc_fast,
            "previous_power": power_prev,
        }
        solution = solver.solve(values, require_optimal=True)
        statuses.append(solution.status.value)
        times.append(solution.timings["total"])
        cooling = np.clip(solution.value(problem.cooling)[:, 0], 0.0, np.asarray(cluster.cooling_capacity))
        p_m = solution.value(problem.mechanical_power)[:, :F_window]
        # buildings: plant steps with the decided cooling
        for j in range(per_slow):
            zones.append(state[:, 1].copy())
            coolings.append(cooling.copy())
            state = plant.advance(state, cooling, k0 + j)
        # grid: the true loads (misc at the plant step, HVAC as applied), BDF at the fast step
        true_misc = np.repeat(misc_to_pu @ plant_misc(plant, forecaster, k0, per_slow).T, per_plant, axis=1)
        bus = fixed_load(t0, F_window + 1) + np.hstack([true_misc[:, :1], true_misc]) + \
            np.repeat((to_pu @ cooling)[:, None], F_window + 1, axis=1)
        n_b = grid_model.n_buildings
        U = np.vstack([p_m, np.zeros((n_b, F_window))])
        W = np.vstack([bus, np.zeros((n_b, F_window + 1))])
        X = bdf.simulate(grid_model.model, x_grid, U, W, None, fast_step)
        grid_states += list(X[:, 1:].T)
        powers += list(p_m.T)
        x_grid = X[:, -1]
        power_prev = p_m[:, -1]
    grid_states = np.array(grid_states)
    omega = grid_states[:, grid_model.bus_frequency_indices]
    return JointRun(np.arange(len(zones)) * plant.step, np.array(zones), np.array(coolings),
                    np.arange(grid_states.shape[0]) * fast_step, grid_states, np.array(powers),
                    grid_model.frequency_hz(omega), np.array(times), np.array(statuses))


def _plan(planner, t0: float, state: np.ndarray, n: int, steps: int) -> np.ndarray:
    """The planner's cooling plan for the window's slow steps (zeros without a planner), W."""
    if planner is None:
        return np.zeros((n, steps))
    from sccopt.control.base import Measurement

    planner.compute(Measurement(t0, state[:, 1].copy(), state[:, 0].copy()))
    plan = planner.last_plan
    if plan.shape[1] < steps:
        plan = np.hstack([plan, np.repeat(plan[:, -1:], steps - plan.shape[1], axis=1)])
    return plan[:, :steps]


def plant_misc(plant: BuildingPlant, forecaster: Forecaster, k0: int, n: int) -> np.ndarray:
    """The true miscellaneous electric power (W) of the next ``n`` plant steps, (n, buildings)."""
    d = forecaster.disturbances
    idx = np.minimum(k0 + np.arange(n), d.time.size - 1)
    return d.misc_electric_power[idx]
