"""First closed loop of buildings and grid under the joint MPC (issue 6, first version)."""

import numpy as np
import pytest

import sccopt
from sccopt.grid import case9, swing_model
from sccopt.grid.simulate import LoadStep
from sccopt.scenario import parse_problem
from sccopt.scenario.runner import prepare_run
from sccopt.sim import BuildingPlant
from sccopt.sim.joint_loop import simulate_joint

PROBLEM = """
name = "joint"
[period]
start = "2013-07-08T06:30"
days = 0.1
warmup_days = 0.5
[weather]
file = "pvlib:723170TYA.CSV"
[buildings]
seed = 1
[[buildings.group]]
archetype = "medium_office"
count = 6
[[controller]]
name = "t"
type = "thermostat"
"""


@pytest.fixture(scope="module")
def setting():
    scenario = sccopt.build_scenario(parse_problem(PROBLEM))
    setup = prepare_run(scenario, progress=False)
    return scenario, setup, swing_model(case9(), building_bus=[5, 5, 7, 7, 9, 9])


def _run(setting, windows, steps=()):
    scenario, setup, grid_model = setting
    plant = BuildingPlant(scenario.cluster, setup.disturbances, scenario.plant_step)
    return simulate_joint(scenario.cluster, grid_model, plant, setup.forecaster(scenario.plant_step),
                          setup.initial_state, windows, load_steps=steps)


def test_frequencies_stay_within_the_band_and_buildings_within_comfort(setting):
    run = _run(setting, 12)  # one hour: 06:30-07:30, through the 07:00 schedule change
    assert np.all(run.status == "optimal")
    deviation = np.abs(run.bus_frequency_hz - 60.0)
    assert deviation[run.grid_time > 600].max() < 0.05
    scenario, setup, _ = setting
    k = np.arange(run.zone_temperature.shape[0])
    c = setup.comfort
    above = run.zone_temperature - c.upper[k][:, None]
    assert above[run.building_time >= 45 * 60].max() < 0.05  # in the day band after the pull-down
    # cooling is constant over each 5-min step (held), and within capacity
    assert np.all(run.cooling_power.reshape(12, 5, -1) == run.cooling_power.reshape(12, 5, -1)[:, :1])
    assert np.all(run.cooling_power <= scenario.cluster.cooling_capacity + 1e-6)


def test_an_unannounced_load_step_is_corrected_at_the_next_window(setting):
    run = _run(setting, 8, steps=(LoadStep(bus=5, step_mw=10.0, time_s=1600.0),))
    deviation = np.abs(run.bus_frequency_hz - 60.0).max(axis=1)
    t = run.grid_time
    assert deviation[(t > 600) & (t < 1600)].max() < 0.01
    assert deviation[(t > 1600) & (t < 1800)].max() > 0.05  # not foreseen: P_m fixed until 1800 s
    assert deviation[t > 1900].max() < 0.05  # re-dispatched by the next window's QP


def test_two_levels_the_joint_qp_tracks_the_building_plan(setting):
    from sccopt.control.mpc import BuildingMPC

    planner = BuildingMPC("plan", horizon=6 * 3600.0)
    run = _run_with(setting, 6, planner)
    assert np.all(run.status == "optimal")
    assert len(planner.diagnostics["status"]) == 6  # re-planned every window
    assert np.abs(run.bus_frequency_hz - 60.0)[run.grid_time > 600].max() < 0.05


def _run_with(setting, windows, planner):
    scenario, setup, grid_model = setting
    plant = BuildingPlant(scenario.cluster, setup.disturbances, scenario.plant_step)
    return simulate_joint(scenario.cluster, grid_model, plant, setup.forecaster(scenario.plant_step),
                          setup.initial_state, windows, planner=planner)
