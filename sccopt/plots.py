"""PNG figures of a run: zone temperatures with comfort bounds (like the paper's Fig. 5) and the
community load profile (like Fig. 6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.dates as mdates  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sccopt.errors import SccoptInputError  # noqa: E402
from sccopt.results import Results  # noqa: E402

#: Averaging window of the plotted load profile, s.
LOAD_WINDOW = 900.0


def _clock(results: Results) -> np.ndarray:
    start = np.datetime64(results.start, "s")
    return start + (results.time * 1e3).astype("timedelta64[ms]")


def plot_zone_temperatures(results: Results, path: Path, building: int = 0) -> Path:
    """Zone temperature of one building under every controller, with its comfort band, °C."""
    n = results.cluster.n_buildings
    if not 0 <= building < n:
        raise SccoptInputError(f"building = {building} is out of range; allowed: 0 to {n - 1}")
    t = _clock(results)
    runs = list(results.runs.values())
    fig, axes = plt.subplots(len(runs), 1, figsize=(11, 2.6 * len(runs) + 0.6), sharex=True, squeeze=False)
    c = results.comfort
    for ax, run in zip(axes[:, 0], runs, strict=True):
        ax.fill_between(t, c.lower, c.upper, step="post", color="tab:green", alpha=0.15,
                        label="comfort band [T_min, T_max]")
        ax.step(t, c.setpoint, where="post", color="tab:green", lw=0.8, ls="--", label="set point T_d")
        ax.plot(t, run.zone_temperature[:, building], color="tab:blue", lw=0.9, label="zone temperature")
        ax.set_ylabel("temperature (°C)")
        ax.set_title(f"{run.name}: {results.cluster.names[building]}", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=3)
    _time_axis(axes[-1, 0], results)
    fig.tight_layout()
    return _save(fig, path)


def plot_load_profile(results: Results, path: Path) -> Path:
    """Community HVAC electric power of every controller (15-min means), kW."""
    t = _clock(results)
    step = results.plant_step
    k = max(1, int(round(LOAD_WINDOW / step)))
    fig, ax = plt.subplots(figsize=(11, 4))
    for run in results.runs.values():
        total = run.electric_power.sum(axis=1) / 1e3
        m = total.size // k * k
        means = total[:m].reshape(-1, k).mean(axis=1)
        ax.step(t[:m:k], means, where="post", lw=1.0, label=run.name)
    misc = results.disturbances.misc_electric_power.sum(axis=1) / 1e3
    ax.plot(t, misc, color="0.5", lw=0.8, ls=":", label="lighting + plugs (not controlled)")
    ax.set_ylabel("electric power (kW)")
    ax.set_title(f"community load, {results.cluster.n_buildings} building(s), "
                 f"HVAC as {LOAD_WINDOW / 60:.0f}-min means", loc="left", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _time_axis(ax, results)
    fig.tight_layout()
    return _save(fig, path)


def plot_day_comparison(results: Results, path: Path, day: int | None = None, building: int = 0) -> Path:
    """Zone temperature of every controller on one day with the comfort band and the occupancy
    (like the paper's Fig. 5), °C and share present.

    ``day``: index of the day from the start; default the last whole day with occupied hours.
    """
    step = results.plant_step
    per_day = int(round(86400.0 / step))
    n_days = results.time.size // per_day
    if n_days == 0:
        raise SccoptInputError("the run is shorter than one day; no day to compare")
    occupied_days = [d for d in range(n_days) if np.any(results.comfort.occupied[d * per_day:(d + 1) * per_day])]
    if day is None:
        day = occupied_days[-1] if occupied_days else n_days - 1
    if not 0 <= day < n_days:
        raise SccoptInputError(f"day = {day} is out of range; allowed: 0 to {n_days - 1}")
    window = slice(day * per_day, (day + 1) * per_day)
    hours = (results.time[window] - day * 86400.0) / 3600.0
    c = results.comfort
    fig, ax = plt.subplots(figsize=(11, 4.8))
    ax.fill_between(hours, c.lower[window], c.upper[window], step="post", color="tab:green", alpha=0.12,
                    label="comfort band")
    ax.step(hours, c.setpoint[window], where="post", color="tab:green", lw=0.8, ls="--", label="set point")
    for run in results.runs.values():
        ax.plot(hours, run.zone_temperature[window, building], lw=1.0, label=run.name)
    ax.set_xlabel("hour of the day (local standard time)")
    ax.set_ylabel("zone temperature (°C)")
    ax.set_xlim(0, 24)
    ax.set_xticks(range(0, 25, 2))
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.fill_between(hours, 0, results.disturbances.occupancy[window, building], step="post", color="0.6",
                      alpha=0.25, label="occupancy (truth)")
    if results.predicted_occupancy is not None:
        twin.step(hours, results.predicted_occupancy[window, building], where="post", color="0.3", lw=0.8,
                  ls=":", label="occupancy (predicted)")
    twin.set_ylim(0, 3)
    twin.set_yticks([0, 0.5, 1])
    twin.set_ylabel("share of occupants present")
    date = (np.datetime64(results.start, "D") + np.timedelta64(day, "D")).astype(str)
    ax.set_title(f"{date}: {results.cluster.names[building]}", loc="left", fontsize=10)
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    labels = ax.get_legend_handles_labels()[1] + twin.get_legend_handles_labels()[1]
    ax.legend(handles, labels, loc="upper left", fontsize=8, ncol=3)
    fig.tight_layout()
    return _save(fig, path)


def plot_occupancy(results: Results, path: Path, building: int = 0) -> Path:
    """Predicted against true occupancy of one building over the run (like the paper's Fig. 3)."""
    from sccopt.occupancy import OccupancyHistory, plot_occupancy_prediction

    truth = OccupancyHistory(results.start, results.plant_step, results.disturbances.occupancy)
    fig = plot_occupancy_prediction(truth, results.predicted_occupancy, building=building,
                                    threshold=float(results.attributes.get("occupancy_threshold", 0.5)),
                                    title=f"occupancy of {results.cluster.names[building]}: prediction vs truth")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _time_axis(ax, results: Results) -> None:
    days = results.time[-1] / 86400.0 if results.time.size else 0.0
    if days > 2:
        ax.xaxis.set_major_locator(mdates.DayLocator())
        ax.xaxis.set_major_formatter(mdates.DateFormatter("%b %d"))
    else:
        ax.xaxis.set_major_formatter(mdates.DateFormatter("%b %d %H:%M"))
    ax.set_xlabel(f"local standard time ({results.attributes.get('site_name', 'site')}, "
                  f"UTC{results.attributes.get('site_utc_offset_h', 0):+g} h)")


def _save(fig, path: Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_all(results: Results, directory: str | Path) -> list[Path]:
    """Write every figure of a run into ``directory`` (which must exist); returns the paths."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SccoptInputError(f"output directory {str(directory)!r} does not exist; create it first")
    paths = [
        plot_zone_temperatures(results, directory / "zone_temperature.png"),
        plot_load_profile(results, directory / "load_profile.png"),
    ]
    if results.time.size * results.plant_step >= 86400.0:
        paths.append(plot_day_comparison(results, directory / "day_comparison.png"))
    if results.predicted_occupancy is not None:
        paths.append(plot_occupancy(results, directory / "occupancy.png"))
    if results.grid_runs:
        from sccopt.plots_grid import plot_frequency_comparison, plot_grid_run

        for name, grid in results.grid_runs.items():
            paths += plot_grid_run(name, grid, directory)
        paths.append(plot_frequency_comparison(results.grid_runs, directory / "grid_frequency_comparison.png",
                                               float(results.attributes.get("grid_band_hz", 0.05))))
    return paths
