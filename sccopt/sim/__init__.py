"""Closed-loop simulation: plant, forecasts, the simulation loop."""

from sccopt.sim.closed_loop import ControllerRun, simulate
from sccopt.sim.forecast import Forecast, Forecaster, ForecastNoise
from sccopt.sim.plant import BuildingPlant

__all__ = ["BuildingPlant", "ControllerRun", "Forecast", "ForecastNoise", "Forecaster", "simulate"]
