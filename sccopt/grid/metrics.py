"""Frequency metrics of a grid trajectory: nadir, max |Δf|, RoCoF, steady state, settling, angles.

Every function takes plain arrays (time in s, frequency deviations ω in rad/s, angles in rad)
so that it works on a fresh simulation and on results read back from HDF5. Frequencies in the
outputs are in Hz (``f = f_s + ω/2π``). Definitions (docs/grid.md):

- nadir: the lowest frequency at or after the disturbance, Hz;
- max |Δf|: the largest |f − f_s| at or after the disturbance, Hz;
- RoCoF: ``(f(t_d + τ) − f(t_d)) / τ`` with τ the window (default 0.5 s, at least one step), Hz/s;
- steady-state deviation: ``f − f_s`` at the last time point, Hz;
- settling time: from the disturbance to the last time ``|f − f_end| > band`` (default band
  0.01 Hz), s; 0 if never outside the band, ``nan`` if still outside at the end.
"""

from __future__ import annotations

import math

import numpy as np

from sccopt.errors import SccoptInputError


def to_hz_deviation(omega: np.ndarray) -> np.ndarray:
    """Frequency deviation in Hz from ω in rad/s."""
    return np.asarray(omega, dtype=float) / (2.0 * math.pi)


def frequency_metrics(time: np.ndarray, omega: np.ndarray, disturbance_time: float = 0.0,
                      nominal_hz: float = 60.0, band_hz: float = 0.01, rocof_window_s: float = 0.5) -> dict:
    """Metrics of each column of ``omega``.

    Parameters
    ----------
    time : (K,) s, increasing
    omega : (K,) or (K, m) frequency deviations, rad/s
    disturbance_time : t_d, s
    nominal_hz : f_s, Hz
    band_hz : settling band around the final frequency, Hz
    rocof_window_s : RoCoF window τ, s (widened to one step if the step is longer)

    Returns
    -------
    dict of (m,) arrays: ``nadir_hz``, ``max_abs_deviation_hz``, ``rocof_hz_per_s``,
    ``steady_state_deviation_hz``, ``settling_time_s`` (scalars' arrays of length 1 for 1-D input)
    """
    time = np.asarray(time, dtype=float)
    dev = to_hz_deviation(omega)
    dev = dev[:, None] if dev.ndim == 1 else dev
    if time.ndim != 1 or dev.shape[0] != time.size or time.size < 2:
        raise SccoptInputError(f"frequency_metrics: time has shape {time.shape} and omega {np.shape(omega)}; "
                               "(K,) and (K, m) with K >= 2 are required")
    if band_hz <= 0 or rocof_window_s <= 0:
        raise SccoptInputError(f"frequency_metrics: band_hz = {band_hz!r}, rocof_window_s = {rocof_window_s!r}; "
                               "values > 0 are required")
    after = time >= disturbance_time - 1e-12
    if not after.any():
        raise SccoptInputError(f"frequency_metrics: disturbance_time = {disturbance_time!r} s is after the last "
                               f"time point {time[-1]} s")
    window = max(rocof_window_s, float(np.min(np.diff(time))))
    t_end = min(disturbance_time + window, time[-1])
    window = t_end - disturbance_time
    start = np.array([np.interp(disturbance_time, time, d) for d in dev.T])
    end = np.array([np.interp(t_end, time, d) for d in dev.T])
    rocof = (end - start) / window if window > 0 else np.full(dev.shape[1], np.nan)
    final = dev[-1]
    outside = np.abs(dev - final) > band_hz
    settling = np.zeros(dev.shape[1])
    for j in range(dev.shape[1]):
        idx = np.flatnonzero(outside[:, j] & after)
        if idx.size == 0:
            settling[j] = 0.0
        elif idx[-1] == time.size - 1:
            settling[j] = np.nan
        else:
            settling[j] = time[idx[-1] + 1] - disturbance_time
    return {
        "nadir_hz": nominal_hz + dev[after].min(axis=0),
        "max_abs_deviation_hz": np.abs(dev[after]).max(axis=0),
        "rocof_hz_per_s": rocof,
        "steady_state_deviation_hz": final,
        "settling_time_s": settling,
    }


def coi_omega(rotor_omega: np.ndarray, inertia_s: np.ndarray) -> np.ndarray:
    """(K,) centre-of-inertia speed deviation ``Σ H_g ω_g / Σ H_g``, rad/s, from (K, G) rotor speeds."""
    H = np.asarray(inertia_s, dtype=float)
    return np.asarray(rotor_omega) @ H / H.sum()


def angle_spread(angle: np.ndarray) -> dict:
    """Spread ``max_k δ_k − min_k δ_k`` of (K, n) angles (rad): its maximum over time and final value."""
    spread = np.ptp(np.asarray(angle, dtype=float), axis=1)
    return {"max_angle_spread_rad": float(spread.max()), "final_angle_spread_rad": float(spread[-1])}


def generator_output(power_pu: np.ndarray, base_mva: float) -> dict:
    """Initial, final, minimum and maximum of (K, G) generator powers, MW."""
    mw = np.asarray(power_pu, dtype=float) * base_mva
    return {"initial_mw": mw[0], "final_mw": mw[-1], "min_mw": mw.min(axis=0), "max_mw": mw.max(axis=0)}
