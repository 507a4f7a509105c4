"""The reference office occupancy schedule, as a piecewise-linear function of time.

Source: the occupancy schedule ``BLDG_OCC_SCH`` ("Medium Office Bldg Occ") of the U.S. DOE
Commercial Reference Buildings (medium office), which follows the ASHRAE 90.1 User's Manual
office schedules. Its hourly fractions are given as step values ("value until time"); we place
each hour's value at the middle of the hour and interpolate linearly (cyclic over the week),
so arrival, lunch and departure are ramps rather than jumps. Holidays are not modelled.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass

import numpy as np

from sccopt.disturbances.weather import absolute_times
from sccopt.errors import SccoptInputError

DAY_SECONDS = 86400.0
WEEK_SECONDS = 7 * DAY_SECONDS


@dataclass(frozen=True)
class WeeklySchedule:
    """Hourly fractions in [0, 1] of hours 00–01 … 23–24, for three kinds of day.

    Attributes
    ----------
    weekday : (24,) Monday to Friday
    saturday : (24,)
    sunday : (24,)
    """

    weekday: tuple[float, ...]
    saturday: tuple[float, ...]
    sunday: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("weekday", "saturday", "sunday"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (24,) or not np.isfinite(values).all() \
                    or (values < 0).any() or (values > 1).any():
                raise SccoptInputError(
                    f"WeeklySchedule.{name} = {getattr(self, name)!r} is not allowed; 24 hourly "
                    "fractions in [0, 1] are required"
                )

    def hourly_week(self) -> np.ndarray:
        """(168,) fractions of the week's hours, Monday 00–01 first."""
        days = [self.weekday] * 5 + [self.saturday, self.sunday]
        return np.concatenate([np.asarray(day, dtype=float) for day in days])


#: DOE reference medium office, BLDG_OCC_SCH: weekdays 0 to 06:00, 0.1 to 07:00, 0.2 to 08:00,
#: 0.95 to 12:00, 0.5 to 13:00, 0.95 to 17:00, 0.7 to 18:00, 0.4 to 20:00, 0.1 to 22:00,
#: 0.05 to 24:00; Saturday 0 to 06:00, 0.1 to 08:00, 0.5 to 14:00, 0.1 to 17:00, 0 after;
#: Sunday (and holidays) 0.
REFERENCE_OFFICE = WeeklySchedule(
    weekday=(0, 0, 0, 0, 0, 0, 0.1, 0.2, 0.95, 0.95, 0.95, 0.95,
             0.5, 0.95, 0.95, 0.95, 0.95, 0.7, 0.4, 0.4, 0.1, 0.1, 0.05, 0.05),
    saturday=(0, 0, 0, 0, 0, 0, 0.1, 0.1, 0.5, 0.5, 0.5, 0.5,
              0.5, 0.5, 0.1, 0.1, 0.1, 0, 0, 0, 0, 0, 0, 0),
    sunday=(0,) * 24,
)


def seconds_of_week(start: _dt.datetime | np.datetime64, times: np.ndarray) -> np.ndarray:
    """Seconds since the Monday 00:00 before each instant ``start + times``, in [0, 7 d)."""
    moments = absolute_times(start, times)
    since_epoch = moments.astype("datetime64[ns]").astype(np.int64) / 1e9
    # 1970-01-01 was a Thursday: Monday 1969-12-29 00:00 is 3 days earlier.
    return np.mod(since_epoch + 3 * DAY_SECONDS, WEEK_SECONDS)


def is_weekday(start: _dt.datetime | np.datetime64, times: np.ndarray) -> np.ndarray:
    """(T,) bool: whether each instant ``start + times`` falls on Monday to Friday."""
    return seconds_of_week(start, times) < 5 * DAY_SECONDS


def occupancy_fraction(
    start: _dt.datetime | np.datetime64,
    times: np.ndarray,
    schedule_shift: np.ndarray,
    schedule: WeeklySchedule = REFERENCE_OFFICE,
) -> np.ndarray:
    """Share of each building's occupants present at ``start + times``.

    Parameters
    ----------
    start : datetime or numpy.datetime64, naive local standard time
    times : (T,) s from ``start``
    schedule_shift : (n,) s
        Per-building shift of the schedule: building ``i`` at time ``t`` is as occupied as the
        reference schedule at ``t − schedule_shift[i]`` (positive: later arrival).
    schedule : WeeklySchedule
        Hourly fractions; each is placed at its mid-hour and interpolated linearly.

    Returns
    -------
    (T, n) dimensionless in [0, 1]
    """
    shift = np.atleast_1d(np.asarray(schedule_shift, dtype=float))
    if shift.ndim != 1 or not np.isfinite(shift).all():
        raise SccoptInputError(
            f"schedule_shift has shape {shift.shape} or non-finite entries; a 1-D array of "
            "finite seconds (one per building) is required"
        )
    week = seconds_of_week(start, times)
    mid_hours = (np.arange(168) + 0.5) * 3600.0
    local = week[:, None] - shift[None, :]
    values = np.interp(local.ravel(), mid_hours, schedule.hourly_week(), period=WEEK_SECONDS)
    return values.reshape(local.shape)
