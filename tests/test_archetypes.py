"""Envelope physics, design sizing and archetypes against hand calculations and the RC model."""

import dataclasses
import math

import numpy as np
import pytest

from sccopt.buildings import rc_model
from sccopt.buildings.archetypes import ARCHETYPES, archetype
from sccopt.buildings.sizing import (
    DESIGN_AMBIENT_TEMPERATURE,
    DESIGN_SETPOINT,
    cooling_capacity,
    design_cooling_load,
    epw_cooling_design_dry_bulb,
)
from sccopt.errors import SccoptInputError, WeatherFileError

IP_U = 5.678263  # W/(m² K) per Btu/(h ft² °F)


def test_medium_office_rc_by_hand():
    """ISO 13790 derivation of the nominal medium office, written out with its numbers."""
    net = archetype("medium_office").envelope.thermal_network()
    # geometry: 4982 m² on 3 floors, plate 1660.67 m², aspect 1.5, 3.96 m floor to floor
    plate = 4982.0 / 3
    width = math.sqrt(plate / 1.5)  # 33.27 m
    length = 1.5 * width  # 49.91 m
    gross_wall = 2 * (length + width) * 3 * 3.96  # 1976.4 m²
    window = 0.33 * gross_wall  # 652.2 m²
    opaque = gross_wall - window  # 1324.2 m²
    assert gross_wall == pytest.approx(1976.4, abs=0.1)
    # R1 = 1 / (h_ms A_m), medium class A_m = 2.5 A_f  (ISO 13790 Table 12)
    r1 = 1.0 / (9.1 * 2.5 * 4982.0)
    assert r1 == pytest.approx(8.8229e-6, rel=1e-4)
    # R2 = 1/H_op - R1 with H_op = U_wall A_opaque + U_roof A_roof
    h_op = 0.124 * IP_U * opaque + 0.063 * IP_U * plate  # 932.4 + 594.1 = 1526.5 W/K
    assert h_op == pytest.approx(1526.5, abs=0.5)
    r2 = 1.0 / h_op - r1
    # R_win = 1 / (U_win A_win + rho c_p V): 4518 W/K + 1206 J/(m³K) x 0.6 L/(s m²) x 4982 m²
    h_ventilation = 1.2 * 1005.0 * 0.6e-3 * 4982.0  # 3605 W/K
    r_win = 1.0 / (1.22 * IP_U * window + h_ventilation)
    assert r_win == pytest.approx(1.2310e-4, rel=1e-3)
    # C = kappa_m A_f (medium: 165 kJ/(K m²)); C_zone = (rho c_p 2.74 m + 10 kJ/(K m²)) A_f
    c_wall = 165e3 * 4982.0  # 8.220e8 J/K
    c_zone = (1206.0 * 2.74 + 10e3) * 4982.0  # 6.628e7 J/K
    np.testing.assert_allclose(
        [net.r1, net.r2, net.r_win, net.c_wall, net.c_zone], [r1, r2, r_win, c_wall, c_zone],
        rtol=1e-9,
    )
    assert net.r2 == pytest.approx(6.4629e-4, rel=1e-4)
    # solar apertures: north = alpha R_se U_wall A_opaque,N + g (1 - F_F) A_win,N;
    # roof = alpha R_se U_roof A_roof
    north_gross = length * 3 * 3.96
    north = 0.7 * 0.04 * 0.124 * IP_U * 0.67 * north_gross + 0.25 * 0.9 * 0.33 * north_gross
    east_gross = width * 3 * 3.96
    east = 0.7 * 0.04 * 0.124 * IP_U * 0.67 * east_gross + 0.25 * 0.9 * 0.33 * east_gross
    roof = 0.7 * 0.04 * 0.063 * IP_U * plate
    np.testing.assert_allclose(net.solar_aperture, [north, east, north, east, roof], rtol=1e-9)
    assert north == pytest.approx(51.86, abs=0.05)
    assert roof == pytest.approx(16.63, abs=0.05)


@pytest.mark.parametrize("name", ARCHETYPES)
def test_design_load_is_a_steady_state_of_the_continuous_model(name):
    """Put u = design load into Eq. 2 and solve dx/dt = 0 for x: the zone sits at the set point."""
    kind = archetype(name)
    parameters, gains = kind.building()
    load = kind.design_cooling_load()
    irradiance = np.array([150.0, 350.0, 350.0, 350.0, 900.0])  # documented design values, W/m²
    q_sol = float(gains.solar_aperture[0] @ irradiance)
    q_int = float(gains.floor_area[0] * (gains.people_gain_density[0]
                                         + gains.lighting_power_density[0]
                                         + gains.plug_power_density[0]))
    a, b_u, b_w = rc_model.continuous_matrices(parameters)
    w = np.array([37.0, q_sol, q_int])
    x = np.linalg.solve(a, -(b_u[:, 0] * load + b_w @ w))
    assert x[1] == pytest.approx(22.22, abs=1e-9)
    np.testing.assert_allclose(a @ x + b_u[:, 0] * load + b_w @ w, 0.0, atol=1e-12)
    # the wall runs warmer than the zone (ambient and sun heat it)
    assert x[0] > x[1]
    assert parameters.cooling_capacity == pytest.approx(kind.sizing_factor * load, rel=1e-12)


def test_design_load_closed_form_simple_numbers():
    # R1 = 1e-3, R2 = 9e-3, R_win = 5e-3 K/W, no gains, 37 °C out, 22 °C in:
    # walls (R1 + R2 = 1e-2) carry 15/1e-2 = 1500 W, windows 15/5e-3 = 3000 W
    load = design_cooling_load(1e-3, 9e-3, 5e-3, 0.0, 0.0, ambient_temperature=37.0, setpoint=22.0)
    assert load == pytest.approx(4500.0, rel=1e-12)
    # 1000 W of sun on the wall node splits R2/(R1+R2) = 0.9 to the zone; Q_int adds 1:1
    load = design_cooling_load(
        1e-3, 9e-3, 5e-3, 1000.0, 200.0, ambient_temperature=37.0, setpoint=22.0
    )
    assert load == pytest.approx(4500.0 + 900.0 + 200.0, rel=1e-12)
    assert cooling_capacity(load, 1.3) == pytest.approx(1.3 * 5600.0)


def test_design_ambient_is_the_epw_header_value(san_antonio_epw):
    assert epw_cooling_design_dry_bulb(san_antonio_epw) == 37.0 == DESIGN_AMBIENT_TEMPERATURE
    assert DESIGN_SETPOINT == pytest.approx((72.0 - 32.0) / 1.8, abs=0.01)


def test_epw_reader_rejects_missing_file(tmp_path):
    with pytest.raises(WeatherFileError, match="cannot be read"):
        epw_cooling_design_dry_bulb(tmp_path / "nope.epw")
    bad = tmp_path / "bad.epw"
    bad.write_text("LOCATION,x\nDESIGN CONDITIONS,0\n")
    with pytest.raises(WeatherFileError, match="DESIGN CONDITIONS"):
        epw_cooling_design_dry_bulb(bad)


@pytest.mark.parametrize(
    "name, low_kw, high_kw",
    [("small_office", 8.0, 40.0), ("medium_office", 150.0, 400.0), ("large_office", 150.0, 400.0)],
)
def test_nominal_peak_electric_hvac_in_documented_band(name, low_kw, high_kw):
    parameters, _ = archetype(name).building()
    assert low_kw * 1e3 <= parameters.cooling_capacity / parameters.cop <= high_kw * 1e3
    assert archetype(name).peak_electric_range == (low_kw * 1e3, high_kw * 1e3)


def test_nominal_offices_are_physically_plausible():
    for name in ARCHETYPES:
        parameters, gains = archetype(name).building()
        a, _, _ = rc_model.continuous_matrices(parameters)
        taus = np.sort(-1.0 / np.linalg.eigvals(a).real)
        # a fast air/furnishing mode of minutes and a slow mass mode of hours to days
        assert 60.0 < taus[0] < 3600.0 and 5 * 3600.0 < taus[1] < 10 * 86400.0
        # design sensible cooling 40-120 W/m², typical of offices in a hot climate
        load = archetype(name).design_cooling_load() / parameters.floor_area
        assert 40.0 < load < 120.0
        assert gains.people_gain_density[0] == pytest.approx(75.0 / 18.58)


def test_floor_area_and_peak_override():
    kind = archetype("medium_office")
    small, _ = kind.building(floor_area=2000.0)
    nominal, _ = kind.building()
    assert small.floor_area == 2000.0
    # internal + ventilation loads scale with area, the facade with its square root
    ratio = small.cooling_capacity / nominal.cooling_capacity
    assert 2000.0 / 4982.0 < ratio < math.sqrt(2000.0 / 4982.0)
    fixed, _ = kind.building(peak_hvac_electric=200e3)
    assert fixed.cooling_capacity == pytest.approx(200e3 * kind.cop)
    assert fixed.peak_electric_power == pytest.approx(200e3)


def test_unknown_archetype_lists_known_ones():
    with pytest.raises(SccoptInputError, match="small_office, medium_office, large_office"):
        archetype("hospital")


def test_bad_envelopes_raise_clear_errors():
    envelope = archetype("small_office").envelope
    with pytest.raises(SccoptInputError, match="Envelope.floor_area = -5"):
        dataclasses.replace(envelope, floor_area=-5.0)
    with pytest.raises(SccoptInputError, match="small_office.floor_area"):
        archetype("small_office").building(floor_area=-1.0)
    with pytest.raises(SccoptInputError, match="mass_class = 'granite'.*very_light"):
        dataclasses.replace(envelope, mass_class="granite")
    with pytest.raises(SccoptInputError, match="window_to_wall_ratio"):
        dataclasses.replace(envelope, window_to_wall_ratio=1.2)
    with pytest.raises(SccoptInputError, match="n_floors"):
        dataclasses.replace(envelope, n_floors=0)
    with pytest.raises(SccoptInputError, match="ceiling_height"):
        dataclasses.replace(envelope, ceiling_height=4.0)


def test_impossible_envelope_gives_r2_error():
    # H_op = 60 W/(m²K) x ~86 m² + 40 x 511 m² far exceeds H_tr,ms = 9.1 x 2.5 x 511 = 11.6 kW/K
    envelope = dataclasses.replace(archetype("small_office").envelope, u_wall=60.0, u_roof=40.0)
    with pytest.raises(SccoptInputError, match=r"R2 = 1/H_op - R1 .* H_tr,ms"):
        envelope.thermal_network()


def test_mass_class_sets_capacity_and_coupling():
    envelope = archetype("small_office").envelope
    heavy = dataclasses.replace(envelope, mass_class="very_heavy").thermal_network()
    # very heavy: kappa_m 370 kJ/(K m²), A_m = 3.5 A_f (ISO 13790 Table 12)
    assert heavy.c_wall == pytest.approx(370e3 * 511.0)
    assert heavy.r1 == pytest.approx(1.0 / (9.1 * 3.5 * 511.0))
