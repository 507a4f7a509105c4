"""Figures of a grid run (like the paper's Fig. 7–10): bus angles, generator powers, bus frequencies.

Each function takes plain arrays and writes one PNG with labelled axes and units; angles are
drawn relative to the centre of inertia (the common drift after an imbalance is removed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def finish_figure(fig: plt.Figure, ax: plt.Axes, path: str | Path, *, xlabel: str, ylabel: str, title: str,
                  legend_columns: int = 3, legend_size: int = 7) -> Path:
    """Label, grid and legend ``ax``, then save ``fig`` as PNG at ``path`` and close it."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=legend_size, ncol=legend_columns)
    return _save(fig, Path(path))


def plot_bus_angles(time: np.ndarray, angle: np.ndarray, reference: np.ndarray, labels: list[str],
                    path: str | Path, title: str = "Bus angles", xlabel: str = "time (s)") -> Path:
    """(K, n) bus angles minus the (K,) reference angle, rad, against time, s."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, label in enumerate(labels):
        ax.plot(time, angle[:, j] - reference, label=label)
    return finish_figure(fig, ax, path, xlabel=xlabel, ylabel="angle relative to centre of inertia (rad)", title=title)


def plot_generator_power(time: np.ndarray, mechanical: np.ndarray, electrical: np.ndarray, labels: list[str],
                         path: str | Path, title: str = "Generator power", xlabel: str = "time (s)") -> Path:
    """(K, G) mechanical (dashed) and electrical (solid) generator power, pu, against time, s."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, label in enumerate(labels):
        line, = ax.plot(time, electrical[:, j], label=f"{label} electrical")
        ax.plot(time, mechanical[:, j], "--", color=line.get_color(), label=f"{label} mechanical")
    return finish_figure(fig, ax, path, xlabel=xlabel, ylabel="power (pu on system base)", title=title,
                         legend_columns=2)


def plot_bus_frequency(time: np.ndarray, frequency_hz: np.ndarray, labels: list[str], path: str | Path,
                       coi_hz: np.ndarray | None = None, nominal_hz: float = 60.0,
                       title: str = "Bus frequencies", xlabel: str = "time (s)") -> Path:
    """(K, n) bus frequencies, Hz, against time, s (and the centre of inertia, black)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, label in enumerate(labels):
        ax.plot(time, frequency_hz[:, j], label=label, linewidth=1)
    if coi_hz is not None:
        ax.plot(time, coi_hz, "k", linewidth=2, label="centre of inertia")
    ax.axhline(nominal_hz, color="grey", linestyle=":", linewidth=1)
    ax.ticklabel_format(axis="y", useOffset=False)
    return finish_figure(fig, ax, path, xlabel=xlabel, ylabel="frequency (Hz)", title=title)
