"""Irradiance on the facades and the roof, against closed forms and certain geometry."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from sccopt.disturbances import (
    SURFACES,
    Site,
    Weather,
    read_weather,
    sample_weather,
    solar_position,
    surface_irradiance,
)
from sccopt.errors import SccoptInputError

SAN_ANTONIO_EPW = (Path(__file__).resolve().parents[1].parent / "shared" / "data" / "weather"
                   / "USA_TX_San.Antonio.Intl.AP.722530_TMY3.epw")
SAN_ANTONIO = Site("San Antonio", latitude=29.53, longitude=-98.47, utc_offset_hours=-6.0,
                   altitude=247.0)
NORTH, EAST, SOUTH, WEST, ROOF = (SURFACES.index(s) for s in ("north", "east", "south", "west",
                                                                "roof"))
JULY_8 = dt.datetime(2013, 7, 8)
DAY_5MIN = np.arange(0, 86400, 300.0)


@pytest.fixture(scope="module")
def weather() -> Weather:
    if not SAN_ANTONIO_EPW.exists():
        pytest.skip(f"shared weather file not found at {SAN_ANTONIO_EPW} (no ../shared here)")
    return read_weather(SAN_ANTONIO_EPW)


def _constant_sky(dni: float = 800.0, dhi: float = 100.0, ghi: float = 700.0) -> Weather:
    """San Antonio's site with the same irradiance every hour: only geometry differs."""
    full = np.ones(8760)
    return Weather(SAN_ANTONIO, "synthetic", temp_air=25.0 * full, ghi=ghi * full,
                   dni=dni * full, dhi=dhi * full)


def test_roof_is_beam_on_horizontal_plus_diffuse(weather):
    irradiance = surface_irradiance(weather, JULY_8, DAY_5MIN)
    sample = sample_weather(weather, JULY_8, DAY_5MIN)
    zenith = solar_position(weather, JULY_8, DAY_5MIN)["apparent_zenith"].to_numpy()
    day = zenith < 90.0
    expected = sample.dni * np.cos(np.radians(zenith)) + sample.dhi
    np.testing.assert_allclose(irradiance[day, ROOF], expected[day], rtol=1e-10, atol=1e-9)


def test_roof_reproduces_the_files_ghi(weather):
    # At mid-hours the sample is the file's own hourly DNI, DHI, GHI: the recomposed roof value
    # must match the measured GHI up to the data's own closure (hourly means vs a mid-hour sun).
    mid_hours = np.arange(24) * 3600.0 + 1800.0
    irradiance = surface_irradiance(weather, JULY_8, mid_hours)
    ghi = sample_weather(weather, JULY_8, mid_hours).ghi
    assert np.abs(irradiance[:, ROOF] - ghi).max() < 25.0
    assert irradiance[:, ROOF].sum() == pytest.approx(ghi.sum(), rel=0.02)


def test_night_is_zero_and_nothing_negative(weather):
    irradiance = surface_irradiance(weather, JULY_8, DAY_5MIN)
    zenith = solar_position(weather, JULY_8, DAY_5MIN)["apparent_zenith"].to_numpy()
    assert irradiance.shape == (DAY_5MIN.size, len(SURFACES))
    assert (irradiance >= 0).all()
    np.testing.assert_array_equal(irradiance[zenith >= 90.0], 0.0)
    hours = DAY_5MIN / 3600.0
    night = (hours < 4.0) | (hours >= 21.0)  # July in San Antonio: sun up ~05:40-19:35 CST
    np.testing.assert_array_equal(irradiance[night], 0.0)
    assert (irradiance[(hours > 9) & (hours < 16), ROOF] > 100.0).all()


def test_solar_noon_time_and_height():
    # Independent astronomy: declination (Cooper) and equation of time (Spencer/Duffie-Beckman).
    n = dt.date(2013, 7, 8).timetuple().tm_yday
    declination = 23.45 * np.sin(np.radians(360.0 * (284 + n) / 365.0))
    b = np.radians(360.0 * (n - 81) / 364.0)
    equation_of_time = 9.87 * np.sin(2 * b) - 7.53 * np.cos(b) - 1.5 * np.sin(b)  # minutes
    noon = 12 * 60 + 4 * (-90.0 - SAN_ANTONIO.longitude) - equation_of_time  # min, CST
    minutes = np.arange(11 * 60, 14 * 60, 1.0)
    zenith = solar_position(_constant_sky(), JULY_8, minutes * 60.0)["zenith"].to_numpy()
    assert minutes[np.argmin(zenith)] == pytest.approx(noon, abs=2.0)
    assert zenith.min() == pytest.approx(SAN_ANTONIO.latitude - declination, abs=0.5)


def test_incidence_on_facades_by_hand(weather):
    times = np.array([9 * 3600.0, 16.5 * 3600.0])
    irradiance = surface_irradiance(weather, JULY_8, times, albedo=0.3)
    sample = sample_weather(weather, JULY_8, times)
    position = solar_position(weather, JULY_8, times)
    zenith = np.radians(position["apparent_zenith"].to_numpy())
    azimuth = position["azimuth"].to_numpy()
    for column, facade_azimuth in ((NORTH, 0.0), (EAST, 90.0), (SOUTH, 180.0), (WEST, 270.0)):
        # Vertical surface: cos θ = sin(zenith) · cos(azimuth − surface azimuth).
        cos_incidence = np.sin(zenith) * np.cos(np.radians(azimuth - facade_azimuth))
        expected = (sample.dni * np.maximum(cos_incidence, 0.0) + sample.dhi / 2.0
                    + sample.ghi * 0.3 / 2.0)
        np.testing.assert_allclose(irradiance[:, column], expected, rtol=1e-10)
    # At 09:00 the sun is in the east: the west facade gets only diffuse and ground light.
    assert irradiance[0, WEST] == pytest.approx(sample.dhi[0] / 2 + sample.ghi[0] * 0.3 / 2)


def test_east_morning_beats_south_noon_in_july():
    sky = _constant_sky()
    times = np.array([8 * 3600.0, (12 * 60 + 39) * 60.0])  # 08:00 and ~solar noon, CST
    irradiance = surface_irradiance(sky, JULY_8, times)
    diffuse_only = 100.0 / 2 + 700.0 * 0.2 / 2
    # The summer noon sun is nearly overhead (zenith ~7°): little beam on the south facade,
    # while the morning sun shines nearly square onto the east one.
    assert irradiance[1, SOUTH] - diffuse_only < 0.15 * 800.0
    assert irradiance[0, EAST] - diffuse_only > 0.6 * 800.0
    # With declination > 0 the sun rises north of east: the north facade sees beam at 07:00.
    early = surface_irradiance(sky, JULY_8, np.array([7 * 3600.0]))
    assert early[0, NORTH] > diffuse_only + 50.0
    # In December the low noon sun faces the south facade squarely.
    december = surface_irradiance(sky, dt.datetime(2013, 12, 21), times[1:])
    assert december[0, SOUTH] > irradiance[1, SOUTH] + 400.0


def test_bad_albedo_is_rejected():
    with pytest.raises(SccoptInputError, match="albedo"):
        surface_irradiance(_constant_sky(), JULY_8, DAY_5MIN[:3], albedo=1.5)
