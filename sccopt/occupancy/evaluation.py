"""How good a presence prediction is: confusion counts and rates against the true share present,
and a train/test split that fits on the first days of a history and scores the days after."""

from __future__ import annotations

import datetime as _dt

import numpy as np

from sccopt.errors import SccoptInputError
from sccopt.occupancy.agents import OccupancyHistory, steps_per_day
from sccopt.occupancy.predictor import OccupancyPredictor, check_threshold, majority


def evaluate_prediction(
    predicted_present: np.ndarray,
    true_share: np.ndarray,
    threshold: float = 0.5,
    where: np.ndarray | None = None,
) -> dict:
    """Score a building-level presence prediction against the true share of occupants present.

    A sample is truly present when ``true_share >= threshold`` (the same majority rule the
    predictor uses). Rates are shares of all samples, so that
    ``accuracy + false_absent_rate + false_present_rate == 1``.

    Parameters
    ----------
    predicted_present : (T,) or (T, n) bool
    true_share : same shape, float in [0, 1]
    threshold : float in (0, 1]
    where : (T,) bool, optional
        Score only these instants (e.g. weekday working hours); default all.

    Returns
    -------
    dict
        ``accuracy``, ``false_absent_rate`` (predicted absent while truly present),
        ``false_present_rate`` (predicted present while truly absent), overall floats;
        the same three as (n,) arrays under ``*_per_building``; the overall confusion counts
        ``true_present``, ``true_absent``, ``false_present``, ``false_absent`` and ``n_samples``.
    """
    threshold = check_threshold(threshold)
    predicted = np.asarray(predicted_present)
    share = np.asarray(true_share, dtype=float)
    if predicted.dtype != bool:
        if not np.isin(predicted, (0, 1)).all():
            raise SccoptInputError("predicted_present has values other than True/False (0/1); booleans are required")
        predicted = predicted.astype(bool)
    if predicted.shape != share.shape or predicted.ndim not in (1, 2) or predicted.size == 0:
        raise SccoptInputError(
            f"predicted_present has shape {predicted.shape} and true_share {share.shape}; equal non-empty shapes "
            "(T,) or (T, n) are required"
        )
    if not np.isfinite(share).all():
        raise SccoptInputError("true_share has non-finite entries (gaps); finite shares in [0, 1] are required")
    if predicted.ndim == 1:
        predicted, share = predicted[:, None], share[:, None]
    if where is not None:
        chosen = np.asarray(where)
        if chosen.dtype != bool or chosen.shape != (predicted.shape[0],) or not chosen.any():
            raise SccoptInputError(
                f"where has shape {chosen.shape} and dtype {chosen.dtype}; a (T = {predicted.shape[0]},) bool mask "
                "selecting at least one instant is required"
            )
        predicted, share = predicted[chosen], share[chosen]
    truth = majority(share, threshold)
    counts = {
        "true_present": predicted & truth,
        "true_absent": ~predicted & ~truth,
        "false_present": predicted & ~truth,
        "false_absent": ~predicted & truth,
    }
    per_building = {name: mask.sum(axis=0) for name, mask in counts.items()}
    n_time = predicted.shape[0]
    result: dict = {
        "accuracy": float((per_building["true_present"] + per_building["true_absent"]).sum() / predicted.size),
        "false_absent_rate": float(per_building["false_absent"].sum() / predicted.size),
        "false_present_rate": float(per_building["false_present"].sum() / predicted.size),
        "accuracy_per_building": (per_building["true_present"] + per_building["true_absent"]) / n_time,
        "false_absent_rate_per_building": per_building["false_absent"] / n_time,
        "false_present_rate_per_building": per_building["false_present"] / n_time,
        "n_samples": int(predicted.size),
    }
    result.update({name: int(value.sum()) for name, value in per_building.items()})
    return result


def split_history(history: OccupancyHistory, train_days: int) -> tuple[OccupancyHistory, OccupancyHistory]:
    """Cut ``history`` after its first ``train_days`` whole days: (training part, the rest)."""
    if not isinstance(history, OccupancyHistory):
        raise SccoptInputError(f"history = {history!r} is not an OccupancyHistory")
    per_day = steps_per_day(history.step)
    if isinstance(train_days, bool) or not isinstance(train_days, int | np.integer) or train_days < 1:
        raise SccoptInputError(f"train_days = {train_days!r} is not allowed; an integer >= 1 is required")
    cut = int(train_days) * per_day
    if cut >= history.n_steps:
        raise SccoptInputError(
            f"train_days = {train_days!r} leaves no test days: the history has {history.duration_days:.3g} days"
        )
    people = history.people
    train = OccupancyHistory(history.start, history.step, history.presence[:cut], history.holidays,
                             None if people is None else people[:cut])
    test = OccupancyHistory(history.start + _dt.timedelta(days=int(train_days)), history.step,
                            history.presence[cut:], history.holidays, None if people is None else people[cut:])
    return train, test


def holdout_evaluation(
    history: OccupancyHistory,
    train_days: int = 28,
    test_days: int | None = 7,
    threshold: float = 0.5,
    bin_seconds: float | None = None,
) -> dict:
    """Fit a predictor on the first ``train_days`` days and score it on the ``test_days`` after.

    Parameters
    ----------
    history : OccupancyHistory
        At least ``train_days + test_days`` days long.
    train_days : int
        Days to learn from (default 28: four weeks).
    test_days : int or None
        Held-out days scored (default 7); None scores all the rest.
    threshold : float
        Majority threshold in (0, 1], for the prediction and the truth alike.
    bin_seconds : float, optional
        Time-of-day bin of the predictor, s (default the history's step).

    Returns
    -------
    dict
        :func:`evaluate_prediction`'s scores, plus ``predictor`` (the fitted
        :class:`OccupancyPredictor`) and ``test`` (the held-out :class:`OccupancyHistory`).
    """
    train, test = split_history(history, train_days)
    if test_days is not None:
        if isinstance(test_days, bool) or not isinstance(test_days, int | np.integer) or test_days < 1:
            raise SccoptInputError(f"test_days = {test_days!r} is not allowed; an integer >= 1 or None is required")
        n_test = int(test_days) * steps_per_day(history.step)
        if n_test > test.n_steps:
            raise SccoptInputError(
                f"test_days = {test_days!r} needs {train_days + test_days} days of history; it has "
                f"{history.duration_days:.3g}"
            )
        test = OccupancyHistory(test.start, test.step, test.presence[:n_test], test.holidays,
                                None if test.people is None else test.people[:n_test])
    predictor = OccupancyPredictor.fit(train, bin_seconds=bin_seconds)
    predicted = predictor.predict_present(test.start, test.times, threshold)
    scores = evaluate_prediction(predicted, test.presence, threshold)
    scores.update(predictor=predictor, test=test)
    return scores


__all__ = ["evaluate_prediction", "holdout_evaluation", "split_history"]
