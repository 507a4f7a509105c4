"""Thermostat hysteresis, the comfort schedule and the closed-loop simulator."""

from dataclasses import dataclass
from datetime import datetime

import numpy as np
import pytest
import scipy.signal

from sccopt.buildings import BuildingCluster, rc_model
from sccopt.control import ComfortSchedule, Controller, Thermostat
from sccopt.control.thermostat import switch
from sccopt.disturbances.spec import Disturbances
from sccopt.errors import SccoptInputError
from sccopt.sim import BuildingPlant, Forecaster, ForecastNoise, simulate


def test_hysteresis_on_hand_built_trace():
    lower, upper = 22.22 - 0.555, 22.22 + 0.555
    trace = [22.0, 22.9, 22.5, 21.6, 22.0, 22.8, 22.775, 21.665]
    expected = [False, True, True, False, False, True, True, True]  # edges themselves keep state
    on = np.array([False])
    got = []
    for t in trace:
        on = switch(np.array([t]), lower, upper, on)
        got.append(bool(on[0]))
    assert got == expected


def test_schedule_on_a_known_week():
    schedule = ComfortSchedule()
    start = datetime(2013, 7, 8)  # a Monday
    hours = np.array([6.99, 7.0, 12.0, 18.99, 19.0, 23.0, 24 + 8, 5 * 24 + 10, 6 * 24 + 10])
    b = schedule.evaluate(start, hours * 3600)
    assert b.occupied.tolist() == [False, True, True, True, False, False, True, False, False]
    np.testing.assert_allclose(b.setpoint[1], 22.22)
    np.testing.assert_allclose([b.lower[1], b.upper[1]], [22.22 - 0.555, 22.22 + 0.555])
    np.testing.assert_allclose([b.lower[0], b.upper[0]], [23.88 - 1.11, 23.88 + 1.11])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"occupied_start": 19.0, "occupied_end": 7.0}, "start < end"),
        ({"occupied_days": ("mon", "funday")}, "funday"),
        ({"occupied_deadband": -1.0}, "occupied_deadband = -1.0"),
        ({"occupied_end": 25.0}, "occupied_end = 25.0 is out of range"),
    ],
)
def test_bad_schedule(kwargs, match):
    with pytest.raises(SccoptInputError, match=match):
        ComfortSchedule(**kwargs)


def _constant_disturbances(n_steps, n, step, t_amb=32.0, q_sol=2e4, q_int=5e4):
    time = np.arange(n_steps) * step
    rng = np.random.default_rng(0)
    ones = np.ones((n_steps, n))
    return Disturbances(
        time=time,
        ambient_temperature=t_amb + 3 * np.sin(time / 8000.0),
        solar_gain=q_sol * ones * rng.uniform(0.5, 1.5, n),
        internal_gain=q_int * ones,
        misc_electric_power=0.3 * q_int * ones,
        occupancy=ones,
    )


@dataclass
class ConstantCooling(Controller):
    power: float = 0.0

    def compute(self, measurement):
        self.record(zone_mean=float(measurement.zone_temperature.mean()))
        return np.full(measurement.zone_temperature.size, self.power)


def test_simulator_matches_scipy_lsim_zero_order_hold(office):
    cluster = BuildingCluster.from_parameters([office, office])
    step, n_steps = 60.0, 600
    dist = _constant_disturbances(n_steps, 2, step)
    comfort = ComfortSchedule().evaluate(datetime(2013, 7, 8), dist.time)
    plant = BuildingPlant(cluster, dist, step)
    run = simulate(cluster, plant, Forecaster(dist, comfort, step), ConstantCooling("c", power=1e5),
                   np.array([[27.0, 23.0], [26.0, 24.0]]), n_steps, progress=False)
    a, b_u, b_w = rc_model.continuous_matrices(office)
    system = scipy.signal.StateSpace(a, np.hstack([b_u, b_w]), np.eye(2), np.zeros((2, 4)))
    for i, x0 in enumerate([[27.0, 23.0], [26.0, 24.0]]):
        inputs = np.column_stack([np.full(n_steps, 1e5), dist.ambient_temperature,
                                  dist.solar_gain[:, i], dist.internal_gain[:, i]])
        _, y, _ = scipy.signal.lsim(system, inputs, dist.time, X0=x0, interp=False)
        np.testing.assert_allclose(run.wall_temperature[:, i], y[:, 0], atol=1e-8)
        np.testing.assert_allclose(run.zone_temperature[:, i], y[:, 1], atol=1e-8)
    np.testing.assert_allclose(run.electric_power, 1e5 / office.cop)
    assert run.diagnostics["zone_mean"].shape == (n_steps,)


def test_controller_step_holds_output_and_clips_to_capacity(office):
    cluster = BuildingCluster.from_parameters([office])
    dist = _constant_disturbances(20, 1, 60.0)
    comfort = ComfortSchedule().evaluate(datetime(2013, 7, 8), dist.time)
    plant = BuildingPlant(cluster, dist, 60.0)
    ctrl = ConstantCooling("big", step=300.0, power=10 * office.cooling_capacity)
    run = simulate(cluster, plant, Forecaster(dist, comfort, 60.0), ctrl, np.array([[25.0, 23.0]]), 20, progress=False)
    assert run.diagnostics["zone_mean"].size == 4  # called at 0, 300, 600, 900 s only
    np.testing.assert_allclose(run.cooling_power, office.cooling_capacity)
    with pytest.raises(SccoptInputError, match="whole multiple of the plant step"):
        simulate(cluster, plant, Forecaster(dist, comfort, 60.0), ConstantCooling("bad", step=90.0),
                 np.array([[25.0, 23.0]]), 20, progress=False)


def test_thermostat_keeps_zone_near_band(office):
    cluster = BuildingCluster.from_parameters([office])
    n_steps = 24 * 60
    dist = _constant_disturbances(n_steps, 1, 60.0)
    comfort = ComfortSchedule().evaluate(datetime(2013, 7, 8), dist.time)
    run = simulate(cluster, BuildingPlant(cluster, dist, 60.0), Forecaster(dist, comfort, 60.0),
                   Thermostat("thermostat"), np.array([[23.0, 23.0]]), n_steps, progress=False)
    z = run.zone_temperature[:, 0]
    changes = dist.time[np.flatnonzero(np.diff(comfort.upper)) + 1]
    since_change = np.min(np.abs(dist.time[:, None] - np.r_[0.0, changes][None, :]), axis=1)
    settled = since_change > 3600  # an hour after the start and after each set-point change
    assert np.all(z[settled] <= comfort.upper[settled] + 0.3)
    assert np.all(z[settled] >= comfort.lower[settled] - 0.3)
    on = run.cooling_power[:, 0] > 0
    assert 0.05 < on.mean() < 0.95  # it cycles


def test_noisy_forecast_is_seeded_and_perfect_forecast_is_exact(office):
    dist = _constant_disturbances(100, 3, 60.0)
    comfort = ComfortSchedule().evaluate(datetime(2013, 7, 8), dist.time)
    perfect = Forecaster(dist, comfort, 60.0).window(600.0, 10, 300.0)
    np.testing.assert_array_equal(perfect.ambient_temperature, dist.ambient_temperature[10:60:5][:10])
    a = Forecaster(dist, comfort, 60.0, ForecastNoise(seed=4)).window(600.0, 10, 300.0)
    b = Forecaster(dist, comfort, 60.0, ForecastNoise(seed=4)).window(600.0, 10, 300.0)
    c = Forecaster(dist, comfort, 60.0, ForecastNoise(seed=5)).window(600.0, 10, 300.0)
    np.testing.assert_array_equal(a.ambient_temperature, b.ambient_temperature)
    assert not np.array_equal(a.ambient_temperature, c.ambient_temperature)
    assert a.ambient_temperature[0] == perfect.ambient_temperature[0]  # zero lead, zero error
    # held at the last value beyond the series end
    tail = Forecaster(dist, comfort, 60.0).window(95 * 60.0, 4, 120.0)
    assert tail.ambient_temperature[-1] == dist.ambient_temperature[-1]
