"""Building-level occupancy prediction from history, after the paper's redesign of Lightswitch-2002.

The predictor learns, per building, the mean share of occupants present for each day type
(weekday, Saturday, Sunday or holiday) and each time-of-day bin; that share is the probability
that a randomly chosen occupant is present. The building counts as occupied when the learned
share reaches a majority threshold, so a lunch hour that most people spend out is predicted as
absence, as the paper describes (docs/occupancy.md).
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from sccopt.errors import SccoptInputError
from sccopt.occupancy.agents import OccupancyHistory, steps_per_day
from sccopt.occupancy.calendar import (
    DAY_TYPE_NAMES,
    as_datetime,
    as_holidays,
    day_type_and_time_of_day,
)
from sccopt.validation import positive_finite

#: Shortest history the predictor accepts, days (every day of the week at least once).
MIN_HISTORY_DAYS = 7.0


def check_threshold(threshold: float) -> float:
    """``threshold`` as a float in (0, 1], else :class:`SccoptInputError`."""
    try:
        value = float(threshold)
    except (TypeError, ValueError):
        value = float("nan")
    if not 0.0 < value <= 1.0:
        raise SccoptInputError(f"threshold = {threshold!r} is not allowed; a share in (0, 1] is required")
    return value


def majority(share: np.ndarray, threshold: float) -> np.ndarray:
    """Whether ``share`` ≥ ``threshold``, with a 1e-12 allowance for round-off in averaged shares."""
    return np.asarray(share, dtype=float) >= threshold - 1e-12


def _check_history(history: OccupancyHistory, min_days: float) -> None:
    if not isinstance(history, OccupancyHistory):
        raise SccoptInputError(f"history = {history!r} is not an OccupancyHistory")
    gaps = np.isnan(history.presence)
    if gaps.any():
        k, b = (int(i) for i in np.argwhere(gaps)[0])
        moment = history.start + _dt.timedelta(seconds=k * history.step)
        raise SccoptInputError(
            f"history.presence has {int(gaps.sum())} gap(s) (NaN), the first at sample {k} ({moment:%Y-%m-%d %H:%M}) "
            f"of building {b}; a history without gaps is required (fill or cut them first)"
        )
    if history.duration_days < min_days - 1e-9:
        raise SccoptInputError(
            f"history covers {history.duration_days:.3g} days; at least {min_days:g} days are required to learn "
            "every day of the week"
        )
    never = np.flatnonzero(history.presence.max(axis=0) <= 0.0)
    if never.size:
        raise SccoptInputError(
            f"history.presence of building(s) {never.tolist()} is 0 throughout: nobody is ever present, so there "
            "is nothing to learn; buildings with some presence are required"
        )


@dataclass(frozen=True, eq=False)
class OccupancyPredictor:
    """Learned presence profile of each building; make one with :meth:`fit`.

    Attributes
    ----------
    profile : (3, n_bins, n_buildings) float
        Mean share of occupants present per day type (``DAY_TYPE_NAMES`` order: weekday,
        Saturday, Sunday or holiday) and time-of-day bin, in [0, 1].
    bin_seconds : float
        Width of a time-of-day bin, s; bin j covers [j · bin_seconds, (j + 1) · bin_seconds).
    holidays : tuple of date
        The holidays the predictor treats as Sundays when it predicts.
    """

    profile: np.ndarray
    bin_seconds: float
    holidays: tuple[_dt.date, ...] = ()

    @classmethod
    def fit(
        cls,
        history: OccupancyHistory,
        bin_seconds: float | None = None,
        holidays: Iterable[_dt.date] | None = None,
        min_days: float = MIN_HISTORY_DAYS,
    ) -> OccupancyPredictor:
        """Learn the presence profile of every building from ``history``.

        Parameters
        ----------
        history : OccupancyHistory
            Several weeks of building presence, without gaps, at least ``min_days`` long.
        bin_seconds : float, optional
            Width of a time-of-day bin, s (default: the history's step); it must divide a day
            and be at least the history's step, so that every bin holds samples.
        holidays : iterable of date, optional
            Holidays, in the history and ahead (counted as Sundays); default ``history.holidays``.
        min_days : float
            Shortest history accepted, days (default 7).

        Raises
        ------
        SccoptInputError
            For a history with gaps, one shorter than ``min_days``, a building nobody is ever
            present in, or a bin that does not divide a day.
        """
        _check_history(history, positive_finite("min_days", min_days))
        width = history.step if bin_seconds is None else positive_finite("bin_seconds", bin_seconds)
        if width < history.step - 1e-9:
            raise SccoptInputError(
                f"bin_seconds = {width!r} is shorter than the history's step {history.step!r} s; bins at least one "
                "step wide are required"
            )
        n_bins = steps_per_day(width)
        known = as_holidays("holidays", history.holidays if holidays is None else holidays)
        day_type, time_of_day = day_type_and_time_of_day(history.start, history.times, known)
        key = day_type * n_bins + np.minimum((time_of_day // width).astype(int), n_bins - 1)
        n_keys = 3 * n_bins
        samples = np.bincount(key, minlength=n_keys)
        totals = np.zeros((n_keys, history.n_buildings))
        np.add.at(totals, key, history.presence)
        empty = np.flatnonzero(samples == 0)
        if empty.size:
            kind, j = divmod(int(empty[0]), n_bins)
            raise SccoptInputError(
                f"history has no {DAY_TYPE_NAMES[kind]} sample at {j * width / 3600:.2f} h; a history that covers "
                "every day type (e.g. whole weeks, not all weekdays holidays) is required"
            )
        profile = (totals / samples[:, None]).reshape(3, n_bins, history.n_buildings)
        return cls(profile=np.clip(profile, 0.0, 1.0), bin_seconds=float(width), holidays=known)

    @property
    def n_buildings(self) -> int:
        """Number of buildings n."""
        return self.profile.shape[2]

    def predict(
        self,
        start: _dt.datetime | _dt.date,
        times: np.ndarray,
        holidays: Iterable[_dt.date] | None = None,
    ) -> np.ndarray:
        """Predicted share of occupants present (probability of presence) at ``start + times``.

        Parameters
        ----------
        start : datetime
            Naive, local standard time.
        times : (T,) s from ``start``, any spacing.
        holidays : iterable of date, optional
            Default: the holidays given at :meth:`fit`.

        Returns
        -------
        (T, n_buildings) float in [0, 1]
        """
        known = self.holidays if holidays is None else as_holidays("holidays", holidays)
        day_type, time_of_day = day_type_and_time_of_day(as_datetime("start", start), times, known)
        n_bins = self.profile.shape[1]
        index = np.minimum((time_of_day // self.bin_seconds).astype(int), n_bins - 1)
        return self.profile[day_type, index, :]

    def predict_present(
        self,
        start: _dt.datetime | _dt.date,
        times: np.ndarray,
        threshold: float = 0.5,
        holidays: Iterable[_dt.date] | None = None,
    ) -> np.ndarray:
        """Predicted building-level presence: the learned share present ≥ ``threshold``.

        Parameters
        ----------
        start, times, holidays : as in :meth:`predict`
        threshold : float
            Majority threshold in (0, 1] (default 0.5: most occupants present).

        Returns
        -------
        (T, n_buildings) bool
        """
        threshold = check_threshold(threshold)
        return majority(self.predict(start, times, holidays), threshold)


__all__ = ["MIN_HISTORY_DAYS", "OccupancyPredictor", "check_threshold", "majority"]
