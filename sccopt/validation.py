"""Small checks shared by every validated object.

Each helper raises :class:`~sccopt.errors.SccoptInputError` with a message that names the field,
the value and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from sccopt.errors import SccoptInputError


def positive_finite(field: str, value: float) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise naming ``field``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise SccoptInputError(
            f"{field} = {value!r} is not a number; a finite number > 0 is required"
        ) from None
    if not math.isfinite(number) or number <= 0.0:
        raise SccoptInputError(f"{field} = {value!r} is not allowed; a finite number > 0 is required")
    return number


def finite(field: str, value: float) -> float:
    """Return ``value`` as a float if it is finite, else raise naming ``field``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise SccoptInputError(f"{field} = {value!r} is not a number; a finite number is required") from None
    if not math.isfinite(number):
        raise SccoptInputError(f"{field} = {value!r} is not allowed; a finite number is required")
    return number


def in_range(field: str, value: float, low: float, high: float) -> float:
    """Return ``value`` if ``low <= value <= high`` (both finite), else raise naming ``field``."""
    number = finite(field, value)
    if not low <= number <= high:
        raise SccoptInputError(f"{field} = {value!r} is out of range; allowed: {low} to {high}")
    return number


def positive_finite_array(field: str, values: Iterable[float] | np.ndarray) -> np.ndarray:
    """Return ``values`` as a float array if every entry is finite and > 0, else raise.

    The message names ``field``, the first offending index and its value.
    """
    array = np.asarray(values, dtype=float)
    bad = ~np.isfinite(array) | (array <= 0.0)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = index[0] if len(index) == 1 else index
        raise SccoptInputError(
            f"{field}[{where}] = {float(array[index])!r} is not allowed; finite values > 0 are required"
        )
    return array


def one_of(field: str, value: str, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise listing the allowed names."""
    allowed = list(allowed)
    if value not in allowed:
        raise SccoptInputError(f"{field} = {value!r} is not known; allowed: {', '.join(allowed)}")
    return value
