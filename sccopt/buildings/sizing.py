"""Design cooling load from the 2R2C model's own steady state, and the cooling capacity.

On the design day the zone is held at the set point ``T_z`` while the ambient temperature,
the solar irradiance and the internal gains are at their design values. Setting Eq. 1's
derivatives to zero:

- wall node: ``0 = (T_amb - T_w)/R2 + (T_z - T_w)/R1 + Q_sol``, so
  ``T_w = (T_amb/R2 + T_z/R1 + Q_sol) / (1/R1 + 1/R2)``;
- zone node: ``0 = (T_w - T_z)/R1 + (T_amb - T_z)/R_win + Q_int - u``, so the design
  (thermal) cooling load is ``u = (T_w - T_z)/R1 + (T_amb - T_z)/R_win + Q_int``.

The cooling capacity is ``sizing_factor x u``; the factor (default 1.3) covers pull-down after
set-back, latent load (not in the sensible 2R2C model) and design margin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sccopt.disturbances.spec import SURFACES
from sccopt.errors import SccoptInputError, WeatherFileError

#: Design zone temperature, °C (the paper's 72 °F day-time set point).
DESIGN_SETPOINT = 22.22
#: Design ambient dry bulb, °C: San Antonio Intl AP (722530), 0.4 % annual cooling design dry
#: bulb, ASHRAE Handbook 2009 climate design data, as in the TMY3 EPW header.
DESIGN_AMBIENT_TEMPERATURE = 37.0
#: Design irradiance on each surface in SURFACES order (N, E, S, W, roof), W/m²: clear-sky
#: summer afternoon values for latitude 29.5 deg N, not coincident on all facades (a
#: deliberately conservative envelope): diffuse + reflected on the north facade, ~350 W/m² on
#: the sunlit vertical facades, ~900 W/m² on the horizontal roof.
DESIGN_IRRADIANCE = np.array([150.0, 350.0, 350.0, 350.0, 900.0])
#: Default ratio of installed cooling capacity to design load, dimensionless.
DEFAULT_SIZING_FACTOR = 1.3


def design_solar_gain(solar_aperture, irradiance=DESIGN_IRRADIANCE) -> np.ndarray:
    """Design Q_sol = sum over surfaces of aperture (m²) x irradiance (W/m²), W.

    ``solar_aperture`` is (..., 5) m² in :data:`~sccopt.disturbances.spec.SURFACES` order.
    """
    irradiance = np.asarray(irradiance, dtype=float)
    if irradiance.shape != (len(SURFACES),):
        raise SccoptInputError(
            f"design irradiance has shape {irradiance.shape}; ({len(SURFACES)},) W/m² is required"
        )
    return np.asarray(solar_aperture, dtype=float) @ irradiance


def design_internal_gain(floor_area, people_gain_density, lighting_power_density,
                         plug_power_density) -> np.ndarray:
    """Design Q_int with full occupancy, lighting and plugs, W (densities in W/m², area in m²)."""
    density = np.asarray(people_gain_density) + lighting_power_density + plug_power_density
    return np.asarray(floor_area, dtype=float) * density


def design_cooling_load(
    r1,
    r2,
    r_win,
    solar_gain,
    internal_gain,
    *,
    ambient_temperature: float = DESIGN_AMBIENT_TEMPERATURE,
    setpoint: float = DESIGN_SETPOINT,
) -> np.ndarray:
    """Steady-state thermal cooling power holding the zone at ``setpoint``, W (arrays broadcast).

    Parameters
    ----------
    r1, r2, r_win : K/W
    solar_gain, internal_gain : W (design Q_sol and Q_int)
    ambient_temperature, setpoint : °C

    Raises
    ------
    SccoptInputError
        If the load is not positive (the building would need heating on the design day).
    """
    r1, r2, r_win = (np.asarray(v, dtype=float) for v in (r1, r2, r_win))
    wall = (ambient_temperature / r2 + setpoint / r1 + solar_gain) / (1.0 / r1 + 1.0 / r2)
    load = (wall - setpoint) / r1 + (ambient_temperature - setpoint) / r_win + internal_gain
    if np.any(load <= 0.0):
        i = int(np.argmax(np.ravel(load <= 0.0)))
        raise SccoptInputError(
            f"design cooling load[{i}] = {np.ravel(load)[i]:.4g} W is not allowed; the design "
            "conditions must need cooling (load > 0 W)"
        )
    return load


def design_wall_temperature(r1, r2, solar_gain, *, ambient_temperature: float =
                            DESIGN_AMBIENT_TEMPERATURE, setpoint: float = DESIGN_SETPOINT):
    """Steady-state wall/mass temperature with the zone at ``setpoint``, °C."""
    r1, r2 = np.asarray(r1, dtype=float), np.asarray(r2, dtype=float)
    return (ambient_temperature / r2 + setpoint / r1 + solar_gain) / (1.0 / r1 + 1.0 / r2)


def cooling_capacity(design_load, sizing_factor=DEFAULT_SIZING_FACTOR) -> np.ndarray:
    """Installed thermal cooling capacity = sizing_factor x design load, W."""
    factor = np.asarray(sizing_factor, dtype=float)
    if np.any(~np.isfinite(factor) | (factor < 1.0)):
        raise SccoptInputError(
            f"sizing_factor = {sizing_factor!r} is not allowed; finite values >= 1 are required"
        )
    return factor * np.asarray(design_load, dtype=float)


def epw_cooling_design_dry_bulb(path: str | Path) -> float:
    """The 0.4 % annual cooling design dry bulb (°C) from an EPW file's DESIGN CONDITIONS line.

    The line holds ``..., Cooling, <hottest month>, <daily range>, <DB 0.4 %>, ...``.
    """
    try:
        with open(path, encoding="latin-1") as handle:
            lines = [handle.readline() for _ in range(8)]
    except OSError as error:
        raise WeatherFileError(f"weather file {str(path)!r} cannot be read: {error}") from None
    for line in lines:
        if line.startswith("DESIGN CONDITIONS"):
            cells = [cell.strip() for cell in line.split(",")]
            if "Cooling" in cells:
                k = cells.index("Cooling")
                try:
                    return float(cells[k + 3])
                except (IndexError, ValueError):
                    break
    raise WeatherFileError(
        f"weather file {str(path)!r} has no readable 'DESIGN CONDITIONS ... Cooling' header line"
    )
