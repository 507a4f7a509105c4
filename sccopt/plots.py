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
    return [
        plot_zone_temperatures(results, directory / "zone_temperature.png"),
        plot_load_profile(results, directory / "load_profile.png"),
    ]
