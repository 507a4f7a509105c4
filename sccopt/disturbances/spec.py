"""What each building contributes to its disturbances, as arrays over buildings.

A :class:`GainSpec` is drawn by the population generator next to the thermal parameters and is
turned into time series by :func:`sccopt.disturbances.build_disturbances`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sccopt.errors import SccoptInputError
from sccopt.validation import positive_finite_array

#: Surfaces whose incident irradiance drives the solar gain, in this column order.
SURFACES = ("north", "east", "south", "west", "roof")


@dataclass(frozen=True)
class GainSpec:
    """Per-building inputs of the solar and internal gains (arrays of length ``n``).

    Attributes
    ----------
    floor_area : (n,) m²
    solar_aperture : (n, 5) m²
        Effective solar collecting area of each surface in :data:`SURFACES` order: the solar
        gain is ``Q_sol = sum_s solar_aperture[:, s] * I_s`` with ``I_s`` the total irradiance
        incident on surface ``s`` in W/m². It lumps opaque absorption and window transmission
        (see docs/buildings.md).
    people_gain_density : (n,) W/m²
        Sensible heat from people at full occupancy, per m² of floor.
    lighting_power_density : (n,) W/m²
        Installed lighting power per m² of floor.
    plug_power_density : (n,) W/m²
        Installed plug (equipment) power per m² of floor.
    lighting_base_fraction, plug_base_fraction : (n,) dimensionless in [0, 1]
        Fraction of installed lighting / plug power that stays on with nobody present.
    schedule_shift : (n,) s
        Shift of the building's occupancy schedule against the reference office schedule
        (positive: people arrive and leave later).
    """

    floor_area: np.ndarray
    solar_aperture: np.ndarray
    people_gain_density: np.ndarray
    lighting_power_density: np.ndarray
    plug_power_density: np.ndarray
    lighting_base_fraction: np.ndarray
    plug_base_fraction: np.ndarray
    schedule_shift: np.ndarray

    def __post_init__(self) -> None:
        n = np.atleast_1d(self.floor_area).size
        for name in ("floor_area", "people_gain_density", "lighting_power_density", "plug_power_density"):
            array = positive_finite_array(f"GainSpec.{name}", np.atleast_1d(getattr(self, name)))
            _check_length(name, array, n)
            object.__setattr__(self, name, array)
        for name in ("lighting_base_fraction", "plug_base_fraction"):
            array = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            _check_length(name, array, n)
            bad = ~np.isfinite(array) | (array < 0) | (array > 1)
            if bad.any():
                i = int(np.argmax(bad))
                raise SccoptInputError(
                    f"GainSpec.{name}[{i}] = {array[i]!r} is not allowed; a fraction in [0, 1] is required"
                )
            object.__setattr__(self, name, array)
        shift = np.atleast_1d(np.asarray(self.schedule_shift, dtype=float))
        _check_length("schedule_shift", shift, n)
        if not np.isfinite(shift).all():
            raise SccoptInputError("GainSpec.schedule_shift has non-finite entries; finite seconds are required")
        object.__setattr__(self, "schedule_shift", shift)
        aperture = np.asarray(self.solar_aperture, dtype=float).reshape(-1, len(SURFACES)) \
            if np.size(self.solar_aperture) == n * len(SURFACES) else np.asarray(self.solar_aperture)
        if aperture.shape != (n, len(SURFACES)) or not np.isfinite(aperture).all() or (aperture < 0).any():
            raise SccoptInputError(
                f"GainSpec.solar_aperture has shape {aperture.shape} or negative/non-finite entries; "
                f"an ({n}, {len(SURFACES)}) array of areas >= 0 m² is required"
            )
        object.__setattr__(self, "solar_aperture", aperture)

    @property
    def n_buildings(self) -> int:
        """Number of buildings."""
        return int(self.floor_area.size)


def _check_length(name: str, array: np.ndarray, n: int) -> None:
    if array.shape != (n,):
        raise SccoptInputError(f"GainSpec.{name} has shape {array.shape}; ({n},) is required (one per building)")


@dataclass(frozen=True)
class Disturbances:
    """Disturbance time series on a time grid of ``T`` points for ``n`` buildings.

    Attributes
    ----------
    time : (T,) s from the scenario start (local standard time of the weather site)
    ambient_temperature : (T,) °C, shared by all buildings
    solar_gain : (T, n) W, the paper's Q_sol (into the wall/mass node)
    internal_gain : (T, n) W, the paper's Q_int (into the zone): people + lighting + plugs
    misc_electric_power : (T, n) W, the paper's P_mi: lighting + plug electric power
    occupancy : (T, n) dimensionless in [0, 1], share of the building's occupants present
    """

    time: np.ndarray
    ambient_temperature: np.ndarray
    solar_gain: np.ndarray
    internal_gain: np.ndarray
    misc_electric_power: np.ndarray
    occupancy: np.ndarray

    def stacked(self, index: int | slice) -> np.ndarray:
        """``w = [T_amb, Q_sol, Q_int]`` at time index/slice ``index``: shape (..., n, 3)."""
        t_amb = np.broadcast_to(self.ambient_temperature[index][..., None], self.solar_gain[index].shape)
        return np.stack([t_amb, self.solar_gain[index], self.internal_gain[index]], axis=-1)
