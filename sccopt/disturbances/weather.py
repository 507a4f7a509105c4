"""Hourly typical-year weather: reading EPW / TMY3 / TMY2 files and sampling them on a time grid.

Timing conventions (see docs/disturbances.md):

* The files stamp each hour at its end (``01:00`` … ``24:00``, local standard time). Row ``k``
  of a :class:`Weather` array (``k = 0 … 8759``) carries the stamp ``Jan 1 00:00 + (k + 1) h``.
* Air temperature is an instantaneous value at its stamp.
* Irradiance (GHI, DNI, DHI) is an energy over the hour that ends at the stamp; we place it at
  the middle of that hour (stamp − 30 min) and interpolate linearly between mid-hours.
* Sampling is cyclic over one non-leap year: Dec 31 24:00 is Jan 1 00:00, and in a leap year
  Feb 29 repeats Feb 28 (the calendar from Mar 1 on maps onto the same date of the file).
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sccopt.errors import SccoptInputError, WeatherFileError

HOURS_PER_YEAR = 8760
SECONDS_PER_HOUR = 3600.0
YEAR_SECONDS = HOURS_PER_YEAR * SECONDS_PER_HOUR
_DAYS_IN_MONTH = np.array([31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31])
_MONTH_START_DAY = np.concatenate([[0], np.cumsum(_DAYS_IN_MONTH)[:-1]])
_PVLIB_PREFIX = "pvlib:"
_HOW_TO_POINT = (
    "point to another file with the --weather command-line option or the problem file's "
    "[weather] file key (a path, or 'pvlib:NAME' for a file shipped in pvlib's data folder)"
)


@dataclass(frozen=True)
class Site:
    """Where the weather was recorded.

    Attributes
    ----------
    name : str
    latitude : float, degrees north
    longitude : float, degrees east (west negative)
    utc_offset_hours : float, h; local standard time minus UTC (San Antonio: −6)
    altitude : float, m above sea level
    """

    name: str
    latitude: float
    longitude: float
    utc_offset_hours: float
    altitude: float


@dataclass(frozen=True)
class Weather:
    """One typical year of hourly weather, in hour-of-year order.

    Row ``k`` is stamped ``Jan 1 00:00 + (k + 1) h`` local standard time (hour ending).

    Attributes
    ----------
    site : Site
    source : str, the file it was read from
    temp_air : (8760,) °C, dry-bulb air temperature at the stamp
    ghi, dni, dhi : (8760,) W/m², global horizontal, direct normal and diffuse horizontal
        irradiance averaged over the hour ending at the stamp
    """

    site: Site
    source: str
    temp_air: np.ndarray
    ghi: np.ndarray
    dni: np.ndarray
    dhi: np.ndarray

    def __post_init__(self) -> None:
        for name in ("temp_air", "ghi", "dni", "dhi"):
            array = np.asarray(getattr(self, name), dtype=float)
            if array.shape != (HOURS_PER_YEAR,):
                raise SccoptInputError(
                    f"Weather.{name} has shape {array.shape}; ({HOURS_PER_YEAR},) hourly values "
                    "of one non-leap year are required"
                )
            object.__setattr__(self, name, array)


@dataclass(frozen=True)
class WeatherSample:
    """Weather sampled on a time grid of ``T`` points.

    Attributes
    ----------
    temp_air : (T,) °C
    ghi, dni, dhi : (T,) W/m²
    """

    temp_air: np.ndarray
    ghi: np.ndarray
    dni: np.ndarray
    dhi: np.ndarray


def resolve_weather_path(spec: str, base_dir: Path | None = None) -> Path:
    """Turn a weather-file reference into a path.

    Parameters
    ----------
    spec : str
        ``"pvlib:NAME"`` for the file NAME in pvlib's ``data`` folder (e.g.
        ``"pvlib:723170TYA.CSV"``); otherwise a path, absolute or relative.
    base_dir : Path or None
        Folder a relative path is relative to (the problem file's folder); the current
        directory when None.

    Returns
    -------
    Path
        The path; whether the file exists is checked by :func:`read_weather`.
    """
    spec = str(spec)
    if spec.startswith(_PVLIB_PREFIX):
        name = spec[len(_PVLIB_PREFIX):]
        if not name or Path(name).name != name:
            raise WeatherFileError(
                f"weather file = {spec!r} is not allowed; 'pvlib:NAME' needs a bare file name "
                f"from {_pvlib_data_dir()}"
            )
        return _pvlib_data_dir() / name
    path = Path(spec).expanduser()
    if path.is_absolute():
        return path
    return (Path(base_dir) if base_dir is not None else Path.cwd()) / path


def _pvlib_data_dir() -> Path:
    import pvlib

    return Path(pvlib.__file__).resolve().parent / "data"


def read_weather(path: str | Path) -> Weather:
    """Read a typical-year weather file: EPW (``.epw``), TMY3 (``.csv``) or TMY2 (``.tm2``).

    The file's years are ignored (TMY files mix years); rows are put in hour-of-year order.

    Raises
    ------
    WeatherFileError
        The file is missing, has an unknown extension, cannot be parsed, has a NaN (or EPW
        missing-value code) in temperature or irradiance, or is not 8760 distinct hours.
    """
    path = Path(path)
    if not path.is_file():
        raise WeatherFileError(
            f"weather file not found: looked for {path.resolve()}; {_HOW_TO_POINT}"
        )
    suffix = path.suffix.lower()
    readers = {".epw": _read_epw, ".csv": _read_tmy3, ".tm2": _read_tmy2}
    if suffix not in readers:
        raise WeatherFileError(
            f"weather file {path} has extension {path.suffix!r}, which is not known; allowed: "
            ".epw (EnergyPlus), .csv (TMY3), .tm2 (TMY2)"
        )
    try:
        site, month, day, hour, columns = readers[suffix](path)
        month, day, hour = (np.asarray(v, dtype=float).astype(int) for v in (month, day, hour))
    except WeatherFileError:
        raise
    except Exception as exc:  # pvlib / pandas parse errors of many kinds
        raise WeatherFileError(
            f"weather file {path} could not be read as {suffix[1:].upper()}: {exc}"
        ) from exc
    order = _hour_of_year_order(path, month, day, hour)
    arrays = {}
    for name, values in columns.items():
        values = np.asarray(values, dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            first = _stamp(month[bad[0]], day[bad[0]], hour[bad[0]])
            raise WeatherFileError(
                f"weather file {path}: column {name!r} has {bad.size} missing value(s) (NaN or "
                f"missing-value code), the first at {first} (data row {bad[0] + 1}); "
                "complete hourly data is required"
            )
        arrays[name] = values[order]
    return Weather(site=site, source=str(path), **arrays)


def _stamp(month: int, day: int, hour: int) -> str:
    return f"{int(month):02d}-{int(day):02d} {int(hour):02d}:00"


def _hour_of_year_order(path: Path, month, day, hour) -> np.ndarray:
    """Indices that put the rows in hour-of-year order; raise on gaps or bad stamps."""
    month = np.asarray(month, dtype=int)
    day = np.asarray(day, dtype=int)
    hour = np.asarray(hour, dtype=int)
    valid = (month >= 1) & (month <= 12) & (hour >= 1) & (hour <= 24) & (day >= 1)
    valid[valid] &= day[valid] <= _DAYS_IN_MONTH[month[valid] - 1]
    if not valid.all():
        i = int(np.argmin(valid))
        leap = " (Feb 29: a leap-year file; a non-leap typical year is required)" \
            if month[i] == 2 and day[i] == 29 else ""
        raise WeatherFileError(
            f"weather file {path}: data row {i + 1} has the stamp month={month[i]}, day={day[i]}, "
            f"hour={hour[i]}, which is not an hour of a non-leap year{leap}"
        )
    index = (_MONTH_START_DAY[month - 1] + day - 1) * 24 + hour - 1
    present = np.zeros(HOURS_PER_YEAR, dtype=bool)
    present[index] = True
    missing = np.flatnonzero(~present)
    if missing.size or index.size != HOURS_PER_YEAR:
        where = ""
        if missing.size:
            first = _stamp_of_index(int(missing[0]))
            where = f"; {missing.size} hour(s) missing, the first at {first}"
        if index.size > HOURS_PER_YEAR or np.unique(index).size != index.size:
            where += f"; {index.size - np.unique(index).size} duplicated hour(s)"
        raise WeatherFileError(
            f"weather file {path} has {index.size} hourly rows; exactly {HOURS_PER_YEAR} (one "
            f"non-leap year, every hour once) are required{where}"
        )
    return np.argsort(index, kind="stable")


def _stamp_of_index(k: int) -> str:
    day_of_year, hour = divmod(k, 24)
    month = int(np.searchsorted(_MONTH_START_DAY, day_of_year, side="right"))
    return _stamp(month, day_of_year - _MONTH_START_DAY[month - 1] + 1, hour + 1)


def _read_epw(path: Path):
    from pvlib.iotools import read_epw

    data, meta = read_epw(str(path))
    site = Site(
        name=str(meta.get("city", path.stem)),
        latitude=float(meta["latitude"]),
        longitude=float(meta["longitude"]),
        utc_offset_hours=float(meta["TZ"]),
        altitude=float(meta["altitude"]),
    )
    # EPW missing-value codes (EnergyPlus Auxiliary Programs, "Weather Data Format"): 99.9 °C
    # for dry-bulb temperature, 9999 for irradiance.
    temp = data["temp_air"].astype(float).where(lambda s: s < 99.9)
    columns = {"temp_air": temp}
    for name in ("ghi", "dni", "dhi"):
        columns[name] = data[name].astype(float).where(lambda s: s < 9999)
    return site, data["month"], data["day"], data["hour"], columns


def _read_tmy3(path: Path):
    from pvlib.iotools import read_tmy3

    data, meta = read_tmy3(str(path), map_variables=True)
    site = Site(
        name=str(meta.get("Name", path.stem)).strip('"'),
        latitude=float(meta["latitude"]),
        longitude=float(meta["longitude"]),
        utc_offset_hours=float(meta["TZ"]),
        altitude=float(meta["altitude"]),
    )
    date = data["Date (MM/DD/YYYY)"].astype(str)
    time = data["Time (HH:MM)"].astype(str)
    month = date.str.slice(0, 2).astype(int)
    day = date.str.slice(3, 5).astype(int)
    hour = time.str.split(":").str[0].astype(int)
    columns = {name: data[name] for name in ("temp_air", "ghi", "dni", "dhi")}
    return site, month, day, hour, columns


def _read_tmy2(path: Path):
    from pvlib.iotools import read_tmy2

    data, meta = read_tmy2(str(path))
    site = Site(
        name=str(meta.get("City", path.stem)),
        latitude=float(meta["latitude"]),
        longitude=float(meta["longitude"]),
        utc_offset_hours=float(meta["TZ"]),
        altitude=float(meta["altitude"]),
    )
    # pvlib 0.16 returns TMY2's own column names; dry bulb is in tenths of °C.
    columns = {
        "temp_air": data["DryBulb"].astype(float) / 10.0,
        "ghi": data["GHI"],
        "dni": data["DNI"],
        "dhi": data["DHI"],
    }
    return site, data["month"], data["day"], data["hour"], columns


# --- time grids ------------------------------------------------------------------------------


def as_datetime64(start: _dt.datetime | np.datetime64 | str) -> np.datetime64:
    """``start`` as a naive ``numpy.datetime64[ns]`` (local standard time).

    Raises :class:`SccoptInputError` for a timezone-aware datetime (the scenario clock is the
    weather site's local standard time, without daylight saving) or an unparsable value.
    """
    if isinstance(start, _dt.datetime) and start.tzinfo is not None:
        raise SccoptInputError(
            f"start = {start!r} is timezone-aware; a naive datetime in the weather site's local "
            "standard time (no daylight saving) is required"
        )
    try:
        value = np.datetime64(start, "ns")
    except (TypeError, ValueError):
        raise SccoptInputError(
            f"start = {start!r} is not a date-time; a naive datetime or numpy.datetime64 is "
            "required"
        ) from None
    if np.isnat(value):
        raise SccoptInputError(f"start = {start!r} is not a date-time (NaT)")
    return value


def as_time_grid(times: np.ndarray) -> np.ndarray:
    """``times`` as a 1-D float array of finite seconds, else :class:`SccoptInputError`."""
    array = np.asarray(times, dtype=float)
    if array.ndim != 1 or not np.isfinite(array).all():
        raise SccoptInputError(
            f"times has shape {array.shape} or non-finite entries; a 1-D array of finite seconds "
            "from the start is required"
        )
    return array


def absolute_times(start, times: np.ndarray) -> np.ndarray:
    """``start + times`` as ``datetime64[ns]`` (T,), local standard time."""
    offsets = np.round(as_time_grid(times) * 1e9).astype("timedelta64[ns]")
    return as_datetime64(start) + offsets


def seconds_of_typical_year(moments: np.ndarray) -> np.ndarray:
    """Seconds since Jan 1 00:00 on a non-leap calendar, in [0, 365 d); Feb 29 → Feb 28."""
    year_start = moments.astype("datetime64[Y]")
    seconds = (moments - year_start).astype("timedelta64[ns]").astype(np.int64) / 1e9
    year = year_start.astype(np.int64) + 1970
    leap = (year % 4 == 0) & ((year % 100 != 0) | (year % 400 == 0))
    return seconds - np.where(leap & (seconds >= 59 * 86400.0), 86400.0, 0.0)


def sample_weather(weather: Weather, start, times: np.ndarray) -> WeatherSample:
    """Weather at ``start + times`` by linear interpolation, cyclic over the typical year.

    Parameters
    ----------
    weather : Weather
    start : datetime or numpy.datetime64
        Naive scenario start in the site's local standard time; its year only decides
        whether Feb 29 exists.
    times : (T,) s from ``start``, any spacing (the scenario grid: 5 min, 60 s, …).

    Returns
    -------
    WeatherSample
        ``temp_air`` (°C) interpolated between the hourly stamps; ``ghi``, ``dni``, ``dhi``
        (W/m²) interpolated between mid-hours (each hour's mean placed at stamp − 30 min).
    """
    x = seconds_of_typical_year(absolute_times(start, times))
    stamps = (np.arange(HOURS_PER_YEAR) + 1.0) * SECONDS_PER_HOUR
    mid_hours = stamps - 0.5 * SECONDS_PER_HOUR

    def interp(points: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.interp(x, points, values, period=YEAR_SECONDS)

    return WeatherSample(
        temp_air=interp(stamps, weather.temp_air),
        ghi=interp(mid_hours, weather.ghi),
        dni=interp(mid_hours, weather.dni),
        dhi=interp(mid_hours, weather.dhi),
    )


__all__ = [
    "Site",
    "Weather",
    "WeatherSample",
    "resolve_weather_path",
    "read_weather",
    "sample_weather",
]
