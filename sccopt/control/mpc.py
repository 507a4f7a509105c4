"""Building MPC controllers: LP-MPC (the paper's Eq. 8) and quadratic MPC (Eq. 9).

The problem is built once in :meth:`BuildingMPC.reset` and re-solved every control step with
the new initial state, forecasts and comfort bounds. A step whose hard comfort bounds are
infeasible (e.g. a bound the cooling capacity cannot reach) is re-solved with soft bounds and a
large penalty; every step's status, iterations, solve time and fallback are recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sccopt.backends.base import SolveError
from sccopt.control.base import ControlContext, Controller, Measurement
from sccopt.control.building_problem import BuildingMPCProblem, building_mpc_problem
from sccopt.errors import SccoptInputError
from sccopt.ocp.grid import TimeGrid


@dataclass
class BuildingMPC(Controller):
    """Model-predictive control of every building in one LP or QP.

    Attributes
    ----------
    horizon : s, prediction horizon (a whole multiple of ``step``)
    step : s, control step (default 300)
    comfort_weight : γ of Eq. 9 in kWh/K² per step and building; 0 gives the LP-MPC
    backend : backend name or solver profile (default HiGHS; e.g. "osqp" for the QP)
    backend_options : options passed to the backend
    fallback_weight : penalty of the soft-bound fallback, kWh per K per step and building
    discretisation : name of the discretisation ("zoh" is exact for the RC model)
    """

    horizon: float = 12 * 3600.0
    step: float | None = 300.0
    comfort_weight: float = 0.0
    backend: str = "highs"
    backend_options: dict = field(default_factory=dict)
    fallback_weight: float = 1.0e3
    discretisation: str = "zoh"

    def __post_init__(self) -> None:
        step = 300.0 if self.step is None else float(self.step)
        self.step = step
        if not np.isfinite(self.horizon) or self.horizon < step:
            raise SccoptInputError(f"controller {self.name!r}: horizon = {self.horizon} s is shorter than the "
                                   f"control step ({step} s); a horizon >= the step is required")
        ratio = self.horizon / step
        if abs(ratio - round(ratio)) > 1e-9:
            raise SccoptInputError(f"controller {self.name!r}: horizon = {self.horizon} s is not a whole multiple "
                                   f"of the control step ({step} s)")
        if not np.isfinite(self.comfort_weight) or self.comfort_weight < 0:
            raise SccoptInputError(f"controller {self.name!r}: gamma = {self.comfort_weight!r} is not allowed; "
                                   "a number >= 0 is required")
        self.n_steps = int(round(ratio))

    def reset(self, context: ControlContext) -> None:
        super().reset(context)
        grid = TimeGrid(self.step, self.n_steps)
        self.problem = building_mpc_problem(context.cluster, grid, comfort_weight=self.comfort_weight,
                                            discretisation=self.discretisation)
        self.solver = self.problem.ocp.solver(self.backend, **self.backend_options)
        self._fallback: tuple[BuildingMPCProblem, object] | None = None

    def parameter_values(self, measurement: Measurement, problem: BuildingMPCProblem) -> dict:
        """Parameter values of one step: measured state, forecasts on the horizon's points.

        The comfort bound at point ``t_k`` is the band in force just before it (over the last plant
        step of the interval ``(t_{k-1}, t_k]``).
        """
        forecaster = self.context.forecaster
        f = forecaster.window(measurement.time, self.n_steps + 1, self.step)
        n = measurement.zone_temperature.size
        # the band in force over the interval that ends at each point (its last plant step),
        # so that a schedule change at a point does not relax the interval before it
        late = measurement.time + self.step - forecaster.plant_step
        bounds = forecaster.window(late, self.n_steps, self.step).comfort
        row = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n, self.n_steps))  # noqa: E731
        return {
            problem.initial_wall: measurement.wall_temperature,
            problem.initial_zone: measurement.zone_temperature,
            problem.ambient: f.ambient_temperature[None, :],
            problem.solar: f.solar_gain.T,
            problem.internal: f.internal_gain.T,
            problem.lower: row(bounds.lower),
            problem.upper: row(bounds.upper),
            problem.setpoint: row(bounds.setpoint),
        }

    def compute(self, measurement: Measurement) -> np.ndarray:
        solution = self.solver.solve(self.parameter_values(measurement, self.problem))
        fallback = False
        if not solution.ok:
            fallback = True
            problem, solver = self._fallback_solver()
            first = solution
            solution = solver.solve(self.parameter_values(measurement, problem))
            if not solution.ok:
                raise SolveError(f"controller {self.name!r} at t = {measurement.time:.0f} s: the step ended "
                                 f"{first.status.value} and the soft-bound fallback ended {solution.status.value} "
                                 f"({solution.backend_status!r})", solution.result)
        else:
            problem = self.problem
        self.record(status=solution.status.value, iterations=solution.iterations,
                    solve_time=solution.timings["total"], objective=solution.objective, fallback=fallback)
        return np.maximum(solution.value(problem.cooling)[:, 0], 0.0)

    def _fallback_solver(self):
        if self._fallback is None:
            problem = building_mpc_problem(self.context.cluster, self.problem.grid,
                                           comfort_weight=self.comfort_weight, discretisation=self.discretisation,
                                           soft_comfort_weight=self.fallback_weight)
            self._fallback = (problem, problem.ocp.solver(self.backend, **self.backend_options))
        return self._fallback

    def first_step_problem(self, measurement: Measurement):
        """The canonical sparse LP/QP (SI units) this controller solves at ``measurement``."""
        t = self.solver.transcription
        return t.sparse_problem(t.parameter_vector(self.parameter_values(measurement, self.problem)))


@dataclass
class OccupancyMPC(BuildingMPC):
    """LP-MPC whose upper comfort bound follows the paper's four rules on the predicted occupancy.

    With the predicted share present (the forecaster's occupancy, which with agent-based
    occupancy is the predictor's, never the truth) at or above ``threshold`` a building counts
    as occupied; over the window ``(t, t + lookahead]`` the upper bound is raised 2.77 °C when
    nobody is predicted, raised 1.11 °C when people leave, lowered 1.11 °C when they arrive,
    and kept when they stay (:func:`sccopt.occupancy.occupancy_upper_bound`). The rules act within
    the thermostat schedule's occupied hours; outside them the night set-back already is the
    unoccupied band and stays as it is.

    Attributes (besides BuildingMPC's)
    ----------
    lookahead : s, window of the rules (a whole multiple of ``step``; default 3600)
    threshold : predicted share present that counts as occupied (default 0.5)
    """

    lookahead: float = 3600.0
    threshold: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        ratio = self.lookahead / self.step
        if self.lookahead <= 0 or abs(ratio - round(ratio)) > 1e-9:
            raise SccoptInputError(f"controller {self.name!r}: lookahead = {self.lookahead} s is not a positive "
                                   f"whole multiple of the control step ({self.step} s)")
        if not 0 < self.threshold <= 1:
            raise SccoptInputError(f"controller {self.name!r}: threshold = {self.threshold} is not in (0, 1]")
        self._lookahead_steps = int(round(ratio))

    def parameter_values(self, measurement: Measurement, problem: BuildingMPCProblem) -> dict:
        from sccopt.occupancy import occupancy_upper_bound

        values = super().parameter_values(measurement, problem)
        forecaster = self.context.forecaster
        late = measurement.time + self.step - forecaster.plant_step
        window = forecaster.window(late, self.n_steps + self._lookahead_steps, self.step)
        present = window.occupancy >= self.threshold  # (N + L, n)
        upper = np.asarray(values[problem.upper], dtype=float).T  # (N, n)
        lower = np.asarray(values[problem.lower], dtype=float).T
        adjusted = occupancy_upper_bound(upper, present, self.step, self.lookahead, lower=lower)
        scheduled = np.asarray(window.comfort.occupied[: self.n_steps], dtype=bool)[:, None]
        values[problem.upper] = np.where(scheduled, adjusted, upper).T
        return values
