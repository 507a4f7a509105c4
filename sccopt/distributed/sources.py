"""Block sources: the recipe a worker turns into one block's own data (docs/distributed.md).

The coordinator of a private ADMM run (:func:`sccopt.sim.distributed_loop.simulate_distributed_joint`)
never builds building parameters: it sends each block a **source**, a small picklable object, and
the block's agent on its worker calls :meth:`BlockSource.resolve` there. Any object with the
attributes and the method of :class:`BlockSource` will do — e.g. one that reads a file that only
the worker's node can see::

    @dataclass(frozen=True)
    class FileBlockSource:
        block_id: int
        bus: int
        path: str                       # on the worker's node
        token: str = "site-17-v3"       # names the data's version (the workers' cache key)

        def resolve(self) -> BlockData:
            with np.load(self.path) as f:
                cluster = BuildingCluster(r1=f["r1"], ...)
                ...
            return BlockData(cluster, disturbances, Forecaster(...), initial_state, planner=None)

:class:`ProblemBlockSource` is the one sccopt ships: the public problem-file text, the block's
member indices and the joint controller's name; on the worker it draws the population from the
file's seed, keeps its members and builds their disturbances, warm-up, forecaster and planner.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from sccopt.buildings import BuildingCluster
from sccopt.buildings.population import Population
from sccopt.distributed.blocks import from_ranges, sub_cluster
from sccopt.disturbances.spec import Disturbances, GainSpec
from sccopt.errors import SccoptInputError
from sccopt.sim.forecast import Forecaster

#: whole-community scenarios (population parameters and weather) kept per worker process
SCENARIOS_PER_WORKER = 2
_GAIN_FIELDS = ("floor_area", "solar_aperture", "people_gain_density", "lighting_power_density",
                "plug_power_density", "lighting_base_fraction", "plug_base_fraction", "schedule_shift")
_SERIES = ("solar_gain", "internal_gain", "misc_electric_power", "occupancy")


@dataclass
class BlockData:
    """One block's own data, resolved on its worker (never sent to the coordinator).

    Attributes
    ----------
    cluster : the block's buildings (R in K/W, C in J/K, capacities in W, COP)
    disturbances : the true disturbances of the simulated period on the plant grid from t = 0
        (ambient °C (T,); solar, internal gains and miscellaneous electric load W (T, n_b); occupancy)
    forecaster : what the block's controller forecasts from (the block's columns)
    initial_state : (n_b, 2) °C, [T_wall, T_zone] at t = 0
    planner : the block's building MPC (upper level) or None; reset on the worker with the block's
        cluster and forecaster
    """

    cluster: BuildingCluster
    disturbances: Disturbances
    forecaster: Forecaster
    initial_state: np.ndarray
    planner: object | None = None


@runtime_checkable
class BlockSource(Protocol):
    """What a block agent needs from its coordinator: the block's id and bus, a token naming its data
    (the workers' cache key: the same token must mean the same data), and :meth:`resolve`, called on
    the worker, that returns the block's :class:`BlockData`. It must be picklable and small."""

    block_id: int
    bus: int
    token: str

    def resolve(self) -> BlockData:
        """The block's data (called on the worker)."""


@dataclass(frozen=True)
class ProblemBlockSource:
    """A block of a problem file's community, resolved on the worker from the public file.

    Attributes
    ----------
    text : the problem file's TOML text; base_dir : its folder (relative weather paths), as a string
    weather_file : the CLI's ``--weather`` override (None: the file's own)
    block_id : 0..B-1; bus : the block's bus number
    members : the block's buildings as ``(start, stop)`` runs of indices into the file's population
    controller : name of the joint MPC whose planner (if any) the block runs
    token : content hash (computed)

    On the worker: the population is drawn from the file's seed for every group (the draws are
    sequential, so a building's parameters depend on the groups before it), then only the members
    are kept — their disturbances, thermostat warm-up, forecaster and planner are built for them
    alone. With agent-based occupancy the occupancy simulation also runs over the whole population
    (its draws are joint) and the members' columns are kept. The whole population's parameters are
    cached per worker process (:data:`SCENARIOS_PER_WORKER`), its series are not built.
    """

    text: str
    base_dir: str | None
    weather_file: str | None
    block_id: int
    bus: int
    members: tuple[tuple[int, int], ...]
    controller: str
    token: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not self.token:
            content = repr((self.text, self.base_dir, self.weather_file, self.block_id, self.bus, self.members,
                            self.controller)).encode()
            object.__setattr__(self, "token", hashlib.sha1(content).hexdigest()[:16])

    @property
    def n_buildings(self) -> int:
        """Buildings in the block."""
        return int(sum(b - a for a, b in self.members))

    def resolve(self) -> BlockData:
        """The block's data, built here (module and class docstrings)."""
        from sccopt.scenario.runner import Scenario, make_controller, prepare_run

        spec, scenario = _whole_scenario(self.text, self.base_dir, self.weather_file)
        members = from_ranges(self.members)
        n_total = scenario.cluster.n_buildings
        if members.size == 0 or members.max() >= n_total:
            raise SccoptInputError(f"block {self.block_id}: members {self.members} are outside the problem's "
                                   f"{n_total} buildings")
        if spec.occupancy["model"] == "agents":  # joint draws: simulate all, keep the members' columns
            setup = prepare_run(scenario, progress=False)
            truth, ahead = _columns(setup.disturbances, members), _columns(setup.ahead_disturbances, members)
            initial = setup.initial_state[members]
        else:
            own = Scenario(spec, scenario.weather, population_members(scenario.population, members),
                           scenario.schedule, scenario.plant_step)
            setup = prepare_run(own, progress=False)
            truth, ahead, initial = setup.disturbances, setup.ahead_disturbances, setup.initial_state
        forecaster = BlockForecaster(ahead, setup.ahead_comfort, scenario.plant_step, setup.noise,
                                     n_total=n_total, members=members)
        planner = None
        config = next((c for c in spec.controllers if c["name"] == self.controller), None)
        if config is None:
            raise SccoptInputError(f"block {self.block_id}: controller {self.controller!r} is not in the problem")
        if config.get("planner") is not None:
            planner_config = next(c for c in spec.controllers if c["name"] == config["planner"])
            planner = make_controller({**planner_config, "name": f"{config['name']}_planner", "workers": 1},
                                      spec.occupancy["threshold"])
        return BlockData(sub_cluster(scenario.cluster, members), truth, forecaster, np.array(initial, dtype=float),
                         planner)


class BlockForecaster(Forecaster):
    """A :class:`~sccopt.sim.forecast.Forecaster` of a block's columns whose forecast errors are the
    members' columns of the whole community's draws (same seed, same shapes drawn), so that a block
    sees exactly the forecasts it would see in the whole-community run."""

    def __init__(self, disturbances: Disturbances, comfort, plant_step: float, noise=None, *, n_total: int,
                 members: np.ndarray) -> None:
        super().__init__(disturbances, comfort, plant_step, noise)
        self.n_total = int(n_total)
        self.members = np.asarray(members, dtype=int)

    def _gain_noise(self, rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
        """The whole community's draws, the members' columns."""
        return rng.standard_normal((shape[0], self.n_total))[:, self.members]


def population_members(population: Population, members: np.ndarray) -> Population:
    """The buildings ``members`` of a population as a population of their own."""
    gains = GainSpec(**{f: np.asarray(getattr(population.gains, f))[members] for f in _GAIN_FIELDS})
    return Population(sub_cluster(population.cluster, members), gains,
                      np.asarray(population.design_cooling_load)[members],
                      {k: np.asarray(v)[members] for k, v in population.parameters.items()})


def _columns(d: Disturbances, members: np.ndarray) -> Disturbances:
    return replace(d, **{k: getattr(d, k)[:, members] for k in _SERIES})


_scenarios: OrderedDict = OrderedDict()
_scenario_lock = threading.Lock()


def _whole_scenario(text: str, base_dir: str | None, weather_file: str | None):
    """The parsed problem and its scenario (weather, population parameters), cached per process."""
    from sccopt.scenario.problem import parse_problem
    from sccopt.scenario.runner import build_scenario

    key = hashlib.sha1(repr((text, base_dir, weather_file)).encode()).hexdigest()
    with _scenario_lock:
        if key in _scenarios:
            _scenarios.move_to_end(key)
            return _scenarios[key]
        spec = parse_problem(text, base_dir=None if base_dir is None else Path(base_dir))
        value = (spec, build_scenario(spec, weather_file))
        _scenarios[key] = value
        while len(_scenarios) > SCENARIOS_PER_WORKER:
            _scenarios.popitem(last=False)
        return value


def problem_block_sources(spec, partition, controller: str,
                          weather_file: str | None = None) -> list[ProblemBlockSource]:
    """One :class:`ProblemBlockSource` per block of ``partition`` (of the problem's population order)."""
    from sccopt.distributed.blocks import as_ranges

    base = None if spec.base_dir is None else str(spec.base_dir)
    weather = None if weather_file is None else str(weather_file)
    return [ProblemBlockSource(spec.text, base, weather, b, int(partition.bus[b]), as_ranges(m), controller)
            for b, m in enumerate(partition.members)]


__all__ = ["BlockData", "BlockForecaster", "BlockSource", "ProblemBlockSource", "population_members",
           "problem_block_sources"]
