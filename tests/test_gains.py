"""Occupancy schedule, solar and internal gains, and the assembled disturbances."""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path

import numpy as np
import pytest

from sccopt.disturbances import (
    REFERENCE_OFFICE,
    Disturbances,
    GainSpec,
    Site,
    Weather,
    WeeklySchedule,
    build_disturbances,
    internal_gains,
    is_weekday,
    occupancy_fraction,
    sample_weather,
    solar_gain,
    surface_irradiance,
)
from sccopt.errors import SccoptInputError

MONDAY = dt.datetime(2013, 7, 8)  # July 8, 2013 was a Monday
HOUR = 3600.0


def _spec(n: int = 2, **overrides) -> GainSpec:
    fields = dict(
        floor_area=np.full(n, 100.0),
        solar_aperture=np.zeros((n, 5)),
        people_gain_density=np.full(n, 5.0),
        lighting_power_density=np.full(n, 10.0),
        plug_power_density=np.full(n, 8.0),
        lighting_base_fraction=np.full(n, 0.2),
        plug_base_fraction=np.full(n, 0.5),
        schedule_shift=np.zeros(n),
    )
    fields.update(overrides)
    return GainSpec(**fields)


# --- schedule ----------------------------------------------------------------------------


def test_reference_office_values_from_the_doe_table():
    # DOE medium office BLDG_OCC_SCH (step values); at mid-hours the interpolant is the value,
    # inside a run of equal hours too.
    hours = np.array([3.0, 10.0, 12.5, 15.0, 17.5, 23.5])
    weekday = occupancy_fraction(MONDAY, hours * HOUR, [0.0])[:, 0]
    np.testing.assert_allclose(weekday, [0.0, 0.95, 0.5, 0.95, 0.7, 0.05], atol=1e-12)
    saturday = occupancy_fraction(MONDAY + dt.timedelta(days=5), np.array([11.0]) * HOUR, [0.0])
    assert saturday[0, 0] == pytest.approx(0.5)
    sunday = occupancy_fraction(MONDAY + dt.timedelta(days=6), np.arange(0, 24, 0.25) * HOUR,
                                [0.0])
    np.testing.assert_array_equal(sunday, 0.0)


def test_schedule_is_piecewise_linear_between_mid_hours():
    # 06:30 → 0.1 and 07:30 → 0.2: 07:00 is halfway, 06:45 a quarter of the way.
    values = occupancy_fraction(MONDAY, np.array([7.0, 6.75]) * HOUR, [0.0])[:, 0]
    np.testing.assert_allclose(values, [0.15, 0.125], atol=1e-12)


def test_occupancy_in_unit_interval_over_a_week():
    rng = np.random.default_rng(42)
    shifts = rng.uniform(-3 * HOUR, 3 * HOUR, size=20)
    week = occupancy_fraction(MONDAY, np.arange(0, 7 * 86400, 300.0), shifts)
    assert week.shape == (7 * 288, 20)
    assert (week >= 0).all() and (week <= 1).all()
    assert week.max() == pytest.approx(0.95)


@pytest.mark.parametrize("shift", [1800.0, -5400.0, 7 * 3600.0 + 123.0])
def test_shift_moves_the_profile_by_exactly_the_shift(shift):
    times = np.arange(0, 2 * 86400, 60.0)
    shifted = occupancy_fraction(MONDAY, times, [shift, 0.0])
    reference = occupancy_fraction(MONDAY, times - shift, [0.0])[:, 0]
    np.testing.assert_allclose(shifted[:, 0], reference, atol=1e-12)
    # The lunch minimum (12:30 unshifted) moves by the shift (to the nearest 60 s grid point).
    day = (times >= 9 * HOUR + shift) & (times <= 15.5 * HOUR + shift)
    lunch = times[day][np.argmin(shifted[day, 0])]
    assert lunch == pytest.approx(12.5 * HOUR + shift, abs=30.0)


def test_is_weekday_matches_the_calendar():
    times = np.arange(0, 14 * 86400, HOUR) + 1800.0
    expected = [(MONDAY + dt.timedelta(seconds=float(t))).weekday() < 5 for t in times]
    np.testing.assert_array_equal(is_weekday(MONDAY, times), expected)


def test_bad_schedule_and_shift_rejected():
    with pytest.raises(SccoptInputError, match="weekday"):
        WeeklySchedule(weekday=(1.2,) * 24, saturday=(0,) * 24, sunday=(0,) * 24)
    with pytest.raises(SccoptInputError, match="schedule_shift"):
        occupancy_fraction(MONDAY, np.zeros(3), [np.inf])
    assert len(REFERENCE_OFFICE.hourly_week()) == 168


# --- gains -------------------------------------------------------------------------------


def test_solar_gain_by_hand():
    aperture = np.array([[1.0, 2.0, 3.0, 4.0, 5.0], [0.0, 0.0, 10.0, 0.0, 0.5]])
    spec = _spec(solar_aperture=aperture)
    irradiance = np.array([[100.0, 200.0, 300.0, 400.0, 500.0], [0.0, 0.0, 0.0, 0.0, 0.0]])
    # Building 0: 100 + 400 + 900 + 1600 + 2500 = 5500 W; building 1: 3000 + 250 = 3250 W.
    np.testing.assert_allclose(solar_gain(spec, irradiance), [[5500.0, 3250.0], [0.0, 0.0]])
    with pytest.raises(SccoptInputError, match="irradiance"):
        solar_gain(spec, np.zeros((3, 4)))


def test_internal_gains_by_hand():
    spec = _spec()
    occupancy = np.array([[0.5, 0.0], [1.0, 0.25]])
    internal, misc = internal_gains(spec, occupancy)
    # occupancy 0.5: people 5·100·0.5 = 250; lighting 1000·(0.2 + 0.8·0.5) = 600;
    # plugs 800·(0.5 + 0.5·0.5) = 600 → misc 1200, internal 1450.
    # occupancy 0: lighting 200, plugs 400 → misc 600 = internal.
    # occupancy 1: people 500, lighting 1000, plugs 800 → misc 1800, internal 2300.
    # occupancy 0.25: people 125, lighting 400, plugs 500 → misc 900, internal 1025.
    np.testing.assert_allclose(misc, [[1200.0, 600.0], [1800.0, 900.0]])
    np.testing.assert_allclose(internal, [[1450.0, 600.0], [2300.0, 1025.0]])
    with pytest.raises(SccoptInputError, match=r"occupancy\[1, 0\]"):
        internal_gains(spec, np.array([[0.5, 0.5], [1.5, 0.5]]))
    with pytest.raises(SccoptInputError, match="occupancy"):
        internal_gains(spec, np.zeros((3, 5)))


# --- assembly ----------------------------------------------------------------------------


def _synthetic_weather() -> Weather:
    hours = np.arange(8760)
    site = Site("San Antonio", 29.53, -98.47, -6.0, 247.0)
    temp = 25.0 + 5.0 * np.sin(2 * np.pi * hours / 24.0)
    return Weather(site, "synthetic", temp_air=temp, ghi=np.full(8760, 500.0),
                   dni=np.full(8760, 600.0), dhi=np.full(8760, 100.0))


def test_build_disturbances_assembles_the_parts():
    rng = np.random.default_rng(7)
    n = 6
    spec = _spec(n, solar_aperture=rng.uniform(0.0, 20.0, (n, 5)),
                 schedule_shift=rng.uniform(-HOUR, HOUR, n))
    weather = _synthetic_weather()
    times = np.arange(0, 86400, 300.0)
    result = build_disturbances(weather, spec, MONDAY, times)
    assert isinstance(result, Disturbances)
    np.testing.assert_array_equal(result.time, times)
    np.testing.assert_array_equal(result.ambient_temperature,
                                  sample_weather(weather, MONDAY, times).temp_air)
    irradiance = surface_irradiance(weather, MONDAY, times)
    np.testing.assert_allclose(result.solar_gain, irradiance @ spec.solar_aperture.T)
    occupancy = occupancy_fraction(MONDAY, times, spec.schedule_shift)
    np.testing.assert_array_equal(result.occupancy, occupancy)
    internal, misc = internal_gains(spec, occupancy)
    np.testing.assert_allclose(result.internal_gain, internal)
    np.testing.assert_allclose(result.misc_electric_power, misc)
    assert result.stacked(slice(None)).shape == (times.size, n, 3)


def test_docs_example_runs(capsys):
    text = (Path(__file__).resolve().parents[1] / "docs" / "disturbances.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    assert blocks, "docs/disturbances.md has no python example"
    exec(compile(blocks[0], "docs/disturbances.md", "exec"), {})
    assert "peak internal gain" in capsys.readouterr().out
