"""Irradiance incident on the four facades and the roof of a building (isotropic sky).

The sun's position comes from :func:`pvlib.solarposition.get_solarposition` (NREL SPA, numpy)
at the grid's instants in the site's fixed-offset local standard time; the plane-of-array
irradiance from :func:`pvlib.irradiance.get_total_irradiance` with the isotropic sky model:

    I_s = DNI · max(cos θ_s, 0) + DHI · (1 + cos β_s) / 2 + GHI · ρ · (1 − cos β_s) / 2

with θ_s the angle of incidence on surface s, β_s its tilt and ρ the ground albedo. With the
sun below the horizon (apparent zenith ≥ 90°) every surface receives zero: the mid-hour
interpolation of hourly data can otherwise leave a little irradiance, and beam "from below
the horizon" on a facade, at the ends of the day.
"""

from __future__ import annotations

import datetime as _dt

import numpy as np
import pandas as pd

from sccopt.disturbances.spec import SURFACES
from sccopt.disturbances.weather import Weather, WeatherSample, absolute_times, sample_weather
from sccopt.validation import in_range

#: (tilt from horizontal, azimuth of the outward normal clockwise from north), deg. A roof's
#: azimuth does not matter at tilt 0.
SURFACE_ORIENTATION = {
    "north": (90.0, 0.0),
    "east": (90.0, 90.0),
    "south": (90.0, 180.0),
    "west": (90.0, 270.0),
    "roof": (0.0, 180.0),
}
#: Tilt (deg) of each surface in :data:`~sccopt.disturbances.spec.SURFACES` order.
SURFACE_TILT = np.array([SURFACE_ORIENTATION[name][0] for name in SURFACES])
#: Azimuth (deg) of each surface in :data:`~sccopt.disturbances.spec.SURFACES` order.
SURFACE_AZIMUTH = np.array([SURFACE_ORIENTATION[name][1] for name in SURFACES])


def solar_position(weather: Weather, start, times: np.ndarray) -> pd.DataFrame:
    """Solar position at ``start + times`` (local standard time) at the weather site.

    Returns pvlib's frame: ``apparent_zenith``, ``zenith``, ``azimuth`` (deg), … indexed by
    tz-aware timestamps with the site's fixed UTC offset.
    """
    index = _site_index(weather, start, times)
    site = weather.site
    return _position(index, site.latitude, site.longitude, site.altitude)


def surface_irradiance(
    weather: Weather, start: _dt.datetime | np.datetime64, times: np.ndarray, albedo: float = 0.2
) -> np.ndarray:
    """Total irradiance on the facades and roof at ``start + times``.

    Parameters
    ----------
    weather : Weather
    start : datetime or numpy.datetime64
        Naive scenario start, local standard time of the site.
    times : (T,) s from ``start``
    albedo : float in [0, 1]
        Ground reflectance seen by the facades.

    Returns
    -------
    (T, 5) W/m², columns in :data:`~sccopt.disturbances.spec.SURFACES` order (north, east,
    south, west facades at tilt 90°, then the horizontal roof); ≥ 0, zero at night.
    """
    sample = sample_weather(weather, start, times)
    return irradiance_from_sample(weather, start, times, sample, albedo)


def irradiance_from_sample(
    weather: Weather, start, times: np.ndarray, sample: WeatherSample, albedo: float = 0.2
) -> np.ndarray:
    """As :func:`surface_irradiance`, from an already sampled :class:`WeatherSample`."""
    import pvlib

    albedo = in_range("albedo", albedo, 0.0, 1.0)
    position = solar_position(weather, start, times)
    zenith = position["apparent_zenith"].to_numpy()[:, None]
    azimuth = position["azimuth"].to_numpy()[:, None]
    result = pvlib.irradiance.get_total_irradiance(
        SURFACE_TILT,
        SURFACE_AZIMUTH,
        zenith,
        azimuth,
        sample.dni[:, None],
        sample.ghi[:, None],
        sample.dhi[:, None],
        albedo=albedo,
        model="isotropic",
    )
    total = np.nan_to_num(np.asarray(result["poa_global"], dtype=float), nan=0.0)
    total = np.where(zenith >= 90.0, 0.0, total)
    return np.maximum(total, 0.0)


def _site_index(weather: Weather, start, times: np.ndarray) -> pd.DatetimeIndex:
    """``start + times`` as a tz-aware index with the site's fixed UTC offset."""
    offset = _dt.timezone(_dt.timedelta(hours=weather.site.utc_offset_hours))
    return pd.DatetimeIndex(absolute_times(start, times)).tz_localize(offset)


def _position(index, latitude, longitude, altitude) -> pd.DataFrame:
    import pvlib

    # Refraction uses pvlib's default air temperature (12 °C) and the pressure at the site's
    # altitude: it shifts the apparent zenith by well under 1° except at the horizon.
    pressure = pvlib.atmosphere.alt2pres(altitude)
    return pvlib.solarposition.get_solarposition(
        index, latitude, longitude, altitude=altitude, pressure=pressure
    )
