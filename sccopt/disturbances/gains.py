"""Solar and internal heat gains of the buildings from irradiance and occupancy.

* Solar gain (the paper's Q_sol): ``Q_sol[t, i] = sum_s I[t, s] · solar_aperture[i, s]``.
* Internal gain (the paper's Q_int): people + lighting + plugs. People give
  ``people_gain_density · floor_area · occupancy`` of sensible heat; lighting and plugs draw
  ``density · floor_area · (base + (1 − base) · occupancy)`` of electric power, all of which
  ends up as heat in the zone.
* Miscellaneous electric power (the paper's P_mi): lighting + plugs.
"""

from __future__ import annotations

import numpy as np

from sccopt.disturbances.spec import SURFACES, GainSpec
from sccopt.errors import SccoptInputError


def solar_gain(spec: GainSpec, irradiance: np.ndarray) -> np.ndarray:
    """Solar heat gain of each building.

    Parameters
    ----------
    spec : GainSpec
    irradiance : (T, 5) W/m² on the surfaces in :data:`SURFACES` order

    Returns
    -------
    (T, n) W
    """
    irradiance = np.asarray(irradiance, dtype=float)
    if irradiance.ndim != 2 or irradiance.shape[1] != len(SURFACES):
        raise SccoptInputError(
            f"irradiance has shape {irradiance.shape}; (T, {len(SURFACES)}) W/m² on "
            f"{', '.join(SURFACES)} is required"
        )
    return irradiance @ spec.solar_aperture.T


def internal_gains(spec: GainSpec, occupancy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Internal heat gain and miscellaneous electric power of each building.

    Parameters
    ----------
    spec : GainSpec
    occupancy : (T, n) dimensionless in [0, 1]

    Returns
    -------
    internal_gain : (T, n) W, people + lighting + plugs (Q_int)
    misc_electric_power : (T, n) W, lighting + plugs (P_mi)
    """
    occupancy = np.asarray(occupancy, dtype=float)
    n = spec.n_buildings
    if occupancy.ndim != 2 or occupancy.shape[1] != n:
        raise SccoptInputError(f"occupancy has shape {occupancy.shape}; (T, {n}) is required")
    bad = ~np.isfinite(occupancy) | (occupancy < 0) | (occupancy > 1)
    if bad.any():
        t, i = (int(k) for k in np.argwhere(bad)[0])
        raise SccoptInputError(
            f"occupancy[{t}, {i}] = {occupancy[t, i]!r} is not allowed; fractions in [0, 1] "
            "are required"
        )
    area = spec.floor_area
    people = occupancy * (spec.people_gain_density * area)
    lighting = _with_base(occupancy, spec.lighting_power_density * area,
                          spec.lighting_base_fraction)
    plugs = _with_base(occupancy, spec.plug_power_density * area, spec.plug_base_fraction)
    misc = lighting + plugs
    return people + misc, misc


def _with_base(occupancy: np.ndarray, installed: np.ndarray, base: np.ndarray) -> np.ndarray:
    """``installed · (base + (1 − base) · occupancy)``, broadcast over time."""
    return installed * base + occupancy * (installed * (1.0 - base))
