"""Frequency metrics on signals with known answers."""

import math

import numpy as np
import pytest

from sccopt.errors import SccoptInputError
from sccopt.grid.metrics import angle_spread, coi_omega, frequency_metrics, generator_output


def exponential_drop(a_hz=-0.2, tau=2.0, t_d=1.0, h=0.001, end=60.0):
    t = np.arange(0.0, end + h / 2, h)
    dev_hz = np.where(t >= t_d, a_hz * (1 - np.exp(-(t - t_d) / tau)), 0.0)
    return t, 2 * math.pi * dev_hz


def test_exponential_approach():
    a, tau, t_d, band = -0.2, 2.0, 1.0, 0.01
    t, omega = exponential_drop(a, tau, t_d)
    m = frequency_metrics(t, omega, t_d, band_hz=band, rocof_window_s=0.5)
    final = a * (1 - math.exp(-59.0 / tau))
    assert m["steady_state_deviation_hz"][0] == pytest.approx(final)
    assert m["nadir_hz"][0] == pytest.approx(60 + final)
    assert m["max_abs_deviation_hz"][0] == pytest.approx(abs(final))
    assert m["rocof_hz_per_s"][0] == pytest.approx(a * (1 - math.exp(-0.5 / tau)) / 0.5, rel=1e-9)
    # |a e^{-s/τ} − (final − a)| = band  →  s = τ ln(|a| / (band + |final − a|))
    settle = tau * math.log(abs(a) / (band + abs(final - a)))
    assert m["settling_time_s"][0] == pytest.approx(settle, abs=2e-3)


def test_oscillation_nadir_and_several_columns():
    t = np.linspace(0, 10, 10001)
    dev = np.stack([-0.05 * np.sin(t), 0.03 * np.sin(2 * t)], axis=1)
    m = frequency_metrics(t, 2 * math.pi * dev, 0.0, nominal_hz=50.0, band_hz=0.001)
    assert m["nadir_hz"] == pytest.approx([49.95, 49.97], abs=1e-6)
    assert m["max_abs_deviation_hz"] == pytest.approx([0.05, 0.03], abs=1e-6)
    assert np.isnan(m["settling_time_s"]).all() or (m["settling_time_s"] > 9).all()


def test_constant_signal_settles_at_once():
    t = np.linspace(0, 5, 51)
    m = frequency_metrics(t, np.zeros(51), 1.0)
    assert m["settling_time_s"][0] == 0.0 and m["rocof_hz_per_s"][0] == 0.0


def test_bad_inputs():
    with pytest.raises(SccoptInputError, match="K >= 2"):
        frequency_metrics(np.array([0.0]), np.array([0.0]))
    with pytest.raises(SccoptInputError, match="after the last time point"):
        frequency_metrics(np.array([0.0, 1.0]), np.zeros(2), disturbance_time=5.0)


def test_coi_angle_spread_and_generator_output():
    rotor = np.array([[1.0, 4.0], [2.0, 2.0]])
    assert coi_omega(rotor, [3.0, 1.0]) == pytest.approx([7 / 4, 2.0])
    spread = angle_spread(np.array([[0.0, 0.1, -0.2], [0.0, 0.05, 0.0]]))
    assert spread == {"max_angle_spread_rad": pytest.approx(0.3), "final_angle_spread_rad": pytest.approx(0.05)}
    out = generator_output(np.array([[0.5, 1.0], [0.7, 0.9]]), 100.0)
    assert out["final_mw"] == pytest.approx([70.0, 90.0]) and out["max_mw"] == pytest.approx([70.0, 100.0])
