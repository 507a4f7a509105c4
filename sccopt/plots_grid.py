"""Figures of a community run's grid (like the paper's Fig. 7–10): per controller bus angles, generator
powers (pu), bus frequencies over the run and its first minutes magnified; and one comparison of the
controllers' worst bus-frequency deviation."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sccopt.grid import plots  # noqa: E402
from sccopt.grid.run import GridResults  # noqa: E402

#: The paper shows the first 35 minutes (Fig. 7–10).
FIRST_MINUTES = 35.0


def plot_grid_run(name: str, grid: GridResults, directory: Path) -> list[Path]:
    """Angles, generator powers and frequencies of one run, and the first 35 minutes magnified."""
    buses = [f"bus {int(b)}" for b in grid.bus_number]
    gens = [f"gen {g + 1} (bus {int(b)})" for g, b in enumerate(grid.generator_bus)]
    hours = grid.time / 3600.0
    coi_hz = grid.frequency_hz + grid.coi_omega / (2 * math.pi)
    first = grid.time <= FIRST_MINUTES * 60.0
    return [
        plots.plot_bus_angles(grid.time[first] / 60.0, grid.bus_angle[first], grid.coi_angle[first], buses,
                              directory / f"{name}_grid_angles_first_{FIRST_MINUTES:g}min.png",
                              title=f"{name}: bus angles, first {FIRST_MINUTES:g} min", xlabel="time (min)"),
        plots.plot_generator_power(hours, grid.mechanical_power, grid.electrical_power, gens,
                                   directory / f"{name}_grid_generator_power.png",
                                   title=f"{name}: generator power", xlabel="time (h)"),
        plots.plot_bus_frequency(hours, grid.bus_frequency_hz, buses, directory / f"{name}_grid_frequency.png",
                                 coi_hz=coi_hz, nominal_hz=grid.frequency_hz,
                                 title=f"{name}: bus frequencies", xlabel="time (h)"),
        plots.plot_bus_frequency(grid.time[first] / 60.0, grid.bus_frequency_hz[first], buses,
                                 directory / f"{name}_grid_frequency_first_{FIRST_MINUTES:g}min.png",
                                 coi_hz=coi_hz[first], nominal_hz=grid.frequency_hz,
                                 title=f"{name}: bus frequencies, first {FIRST_MINUTES:g} min", xlabel="time (min)"),
    ]


def plot_frequency_comparison(grid_runs: dict[str, GridResults], path: Path, band_hz: float = 0.05) -> Path:
    """The largest |Δf| over the buses against time, one line per controller, with the band."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for name, grid in grid_runs.items():
        ax.plot(grid.time / 3600.0, np.abs(grid.bus_omega).max(axis=1) / (2 * math.pi), label=name, linewidth=1)
    ax.axhline(band_hz, color="red", linestyle="--", linewidth=1, label=f"±{band_hz:g} Hz")
    ax.set_yscale("log")
    ax.set_ylim(bottom=1e-6)
    return plots.finish_figure(fig, ax, path, xlabel="time (h)", ylabel="max over buses |Δf| (Hz)",
                               title="Bus frequency deviation: joint MPC against buildings that ignore the grid "
                                     "(droop only)", legend_columns=1, legend_size=8)
