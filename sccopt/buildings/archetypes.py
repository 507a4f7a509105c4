"""Reference office archetypes after the US DOE commercial reference buildings (San Antonio, 2A).

Envelope U-values and SHGC are the ASHRAE 90.1-2004 climate-zone-2 requirements the DOE
"new construction" reference buildings use; lighting 1.0 W/ft² (90.1-2004 office), plugs
0.75 W/ft², 18.58 m²/person (200 ft²/person) at 75 W sensible, night fractions of the DOE
office schedules. Sources and the resulting R, C, loads and kW are in docs/buildings.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from sccopt.buildings import sizing
from sccopt.buildings.envelope import Envelope
from sccopt.buildings.parameters import BuildingParameters
from sccopt.disturbances.spec import GainSpec
from sccopt.errors import SccoptInputError
from sccopt.validation import positive_finite

_IP_U = 5.678263  # W/(m² K) per Btu/(h ft² °F)
_W_PER_FT2 = 10.7639  # W/m² per W/ft²


@dataclass(frozen=True)
class Archetype:
    """A reference building: envelope, internal-gain densities and HVAC system.

    Attributes
    ----------
    name : str
    envelope : Envelope
        Nominal geometry and envelope (its floor_area is the nominal size, m²).
    floor_area_per_person : float
        Occupant density at full occupancy, m² per person.
    sensible_gain_per_person : float
        Sensible heat per occupant, W.
    lighting_power_density, plug_power_density : float
        Installed lighting / plug power, W/m² of floor.
    lighting_base_fraction, plug_base_fraction : float
        Fraction of installed lighting / plug power on with nobody present, in [0, 1].
    cop : float
        Seasonal system COP of cooling including fans (and pumps), thermal W / electric W.
    sizing_factor : float
        Installed cooling capacity / design cooling load, dimensionless (>= 1).
    peak_electric_range : tuple[float, float]
        Band of HVAC peak electric power (cooling_capacity / cop), W, that randomised
        populations of this archetype are conditioned on (docs/buildings.md).
    """

    name: str
    envelope: Envelope
    floor_area_per_person: float
    sensible_gain_per_person: float
    lighting_power_density: float
    plug_power_density: float
    lighting_base_fraction: float
    plug_base_fraction: float
    cop: float
    sizing_factor: float
    peak_electric_range: tuple[float, float]

    @property
    def people_gain_density(self) -> float:
        """Sensible gain of people at full occupancy, W/m² of floor."""
        return self.sensible_gain_per_person / self.floor_area_per_person

    def building(
        self, floor_area: float | None = None, *, peak_hvac_electric: float | None = None
    ) -> tuple[BuildingParameters, GainSpec]:
        """Nominal parameters of one building of this archetype and its one-row GainSpec.

        Parameters
        ----------
        floor_area : float, optional
            Floor area in m² (default: the archetype's nominal area); the facade scales with
            the same number of floors and aspect ratio.
        peak_hvac_electric : float, optional
            HVAC peak electric power in W; sets ``cooling_capacity = peak x cop`` instead of
            sizing from the design load.
        """
        envelope = self.envelope
        if floor_area is not None:
            floor_area = positive_finite(f"{self.name}.floor_area", floor_area)
            envelope = dataclasses.replace(envelope, floor_area=floor_area)
        network = envelope.thermal_network()
        load = self.design_cooling_load(envelope)
        if peak_hvac_electric is None:
            capacity = float(sizing.cooling_capacity(load, self.sizing_factor))
        else:
            capacity = positive_finite("peak_hvac_electric", peak_hvac_electric) * self.cop
        parameters = BuildingParameters(
            r1=float(network.r1), r2=float(network.r2), r_win=float(network.r_win),
            c_wall=float(network.c_wall), c_zone=float(network.c_zone),
            cooling_capacity=capacity, cop=self.cop, floor_area=envelope.floor_area,
        )
        gains = GainSpec(
            floor_area=np.array([envelope.floor_area]),
            solar_aperture=np.asarray(network.solar_aperture, dtype=float)[None, :],
            people_gain_density=np.array([self.people_gain_density]),
            lighting_power_density=np.array([self.lighting_power_density]),
            plug_power_density=np.array([self.plug_power_density]),
            lighting_base_fraction=np.array([self.lighting_base_fraction]),
            plug_base_fraction=np.array([self.plug_base_fraction]),
            schedule_shift=np.array([0.0]),
        )
        return parameters, gains

    def design_cooling_load(self, envelope: Envelope | None = None) -> float:
        """Design (thermal) cooling load of ``envelope`` (default: the nominal one), W."""
        envelope = self.envelope if envelope is None else envelope
        network = envelope.thermal_network()
        solar = sizing.design_solar_gain(network.solar_aperture)
        internal = sizing.design_internal_gain(
            envelope.floor_area, self.people_gain_density, self.lighting_power_density,
            self.plug_power_density,
        )
        load = sizing.design_cooling_load(network.r1, network.r2, network.r_win, solar, internal)
        return float(load)


def _office(name, envelope, *, plug, cop, sizing_factor, peak_range_kw) -> Archetype:
    return Archetype(
        name=name, envelope=envelope, floor_area_per_person=18.58, sensible_gain_per_person=75.0,
        lighting_power_density=1.0 * _W_PER_FT2, plug_power_density=plug * _W_PER_FT2,
        lighting_base_fraction=0.05, plug_base_fraction=0.40, cop=cop,
        sizing_factor=sizing_factor,
        peak_electric_range=(peak_range_kw[0] * 1e3, peak_range_kw[1] * 1e3),
    )


_ZONE2_WINDOW = dict(u_window=1.22 * _IP_U, g_window=0.25, frame_fraction=0.10)

_ARCHETYPES = {
    "small_office": _office(
        "small_office",
        Envelope(floor_area=511.0, n_floors=1, aspect_ratio=1.5, floor_to_floor_height=3.05,
                 ceiling_height=2.74, window_to_wall_ratio=0.21, u_wall=0.089 * _IP_U,
                 u_roof=0.034 * _IP_U, solar_absorptance=0.7, ventilation_rate=0.5,
                 mass_class="light", **_ZONE2_WINDOW),
        plug=0.75, cop=2.6, sizing_factor=1.3, peak_range_kw=(8.0, 40.0),
    ),
    "medium_office": _office(
        "medium_office",
        Envelope(floor_area=4982.0, n_floors=3, aspect_ratio=1.5, floor_to_floor_height=3.96,
                 ceiling_height=2.74, window_to_wall_ratio=0.33, u_wall=0.124 * _IP_U,
                 u_roof=0.063 * _IP_U, solar_absorptance=0.7, ventilation_rate=0.6,
                 mass_class="medium", **_ZONE2_WINDOW),
        plug=0.75, cop=2.5, sizing_factor=1.4, peak_range_kw=(150.0, 400.0),
    ),
    "large_office": _office(
        "large_office",
        Envelope(floor_area=15000.0, n_floors=8, aspect_ratio=1.5, floor_to_floor_height=3.96,
                 ceiling_height=2.74, window_to_wall_ratio=0.38, u_wall=0.151 * _IP_U,
                 u_roof=0.063 * _IP_U, solar_absorptance=0.7, ventilation_rate=0.6,
                 mass_class="heavy", **_ZONE2_WINDOW),
        plug=0.75, cop=3.5, sizing_factor=1.2, peak_range_kw=(150.0, 400.0),
    ),
}

#: Names of the known archetypes.
ARCHETYPES = tuple(_ARCHETYPES)


def archetype(name: str) -> Archetype:
    """The archetype called ``name`` (one of :data:`ARCHETYPES`)."""
    try:
        return _ARCHETYPES[name]
    except (KeyError, TypeError):
        raise SccoptInputError(
            f"archetype = {name!r} is not known; allowed: {', '.join(ARCHETYPES)}"
        ) from None
