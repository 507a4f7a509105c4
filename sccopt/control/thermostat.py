"""The paper's baseline: a bang-bang thermostat with hysteresis, for every building at once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sccopt.control.base import ControlContext, Controller, Measurement


@dataclass
class Thermostat(Controller):
    """Bang-bang cooling with hysteresis on the comfort band ``[T_min, T_max]``.

    Full cooling capacity when the zone is above the band's upper edge, off below its lower
    edge, unchanged inside the band. The band follows the forecaster's comfort schedule
    (occupied set point and deadband, or the night set-back).
    """

    initially_on: bool = False

    def reset(self, context: ControlContext) -> None:
        super().reset(context)
        n = context.cluster.n_buildings
        self._capacity = np.asarray(context.cluster.cooling_capacity, dtype=float)
        self._on = np.full(n, bool(self.initially_on))

    def compute(self, measurement: Measurement) -> np.ndarray:
        bounds = self.context.forecaster.comfort_at(measurement.time)
        self._on = switch(measurement.zone_temperature, bounds.lower, bounds.upper, self._on)
        return np.where(self._on, self._capacity, 0.0)


def switch(zone_temperature: np.ndarray, lower, upper, on: np.ndarray) -> np.ndarray:
    """Hysteresis law: on above ``upper``, off below ``lower``, else keep ``on`` (°C)."""
    return np.where(zone_temperature > upper, True, np.where(zone_temperature < lower, False, on))
