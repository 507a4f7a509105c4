"""Envelope and geometry of a building, and the 2R2C parameters derived from them (ISO 13790).

The derivation follows the simple hourly method of EN ISO 13790:2008 (Annex C, Table 12
and the solar gains of section 11.3), collapsed onto the paper's two-node network (Eq. 1)::

    T_amb --R2-- T_wall --R1-- T_zone --R_win-- T_amb
                   |             |
                   C           C_zone

- ``R1 = 1 / H_tr,ms`` with ``H_tr,ms = h_ms A_m``, ``h_ms = 9.1 W/(m² K)`` and the effective
  mass area ``A_m`` of the thermal-mass class (Table 12);
- ``R2 = 1 / H_op - R1`` with ``H_op = U_wall A_wall,opaque + U_roof A_roof`` (ISO 13790's
  ``H_tr,em``); it must be positive;
- ``R_win = 1 / (U_win A_win + rho c_p V_vent)``;
- ``C = kappa_m A_f`` (Table 12) and ``C_zone = (rho c_p h_ceiling + c_furn) A_f``;
- solar apertures (m², :data:`~sccopt.disturbances.spec.SURFACES` order): opaque walls
  ``alpha R_se U_wall A_opaque``, windows ``g (1 - F_F) F_sh A_win`` per facade, roof
  ``alpha R_se U_roof A_roof``. Window-transmitted solar is absorbed by interior surfaces and
  mass, so all of Q_sol enters the wall/mass node, as in Eq. 1 (see docs/buildings.md).

The geometry is a rectangular block of ``n_floors`` equal floor plates, the long side facing
north and south. :func:`thermal_network` works on numpy arrays (broadcast over buildings);
:class:`Envelope` is the validated description of one building.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sccopt.errors import SccoptInputError
from sccopt.validation import finite, in_range, one_of, positive_finite

#: ISO 13790:2008 thermal-mass classes, lightest first.
MASS_CLASSES = ("very_light", "light", "medium", "heavy", "very_heavy")
#: Internal heat capacity per m² of floor, kappa_m in J/(K m²) (ISO 13790:2008 Table 12).
MASS_CLASS_CAPACITY = np.array([80e3, 110e3, 165e3, 260e3, 370e3])
#: Effective mass area per m² of floor, A_m / A_f, dimensionless (ISO 13790:2008 Table 12).
MASS_CLASS_AREA_RATIO = np.array([2.5, 2.5, 2.5, 3.0, 3.5])
#: Heat transfer coefficient between mass and internal surface, h_ms in W/(m² K) (ISO 13790).
H_MS = 9.1
#: External surface resistance R_se in m² K/W (ISO 6946).
R_SE = 0.04
#: Volumetric heat capacity of air, rho c_p in J/(m³ K) (1.2 kg/m³ x 1005 J/(kg K)).
AIR_HEAT_CAPACITY = 1.2 * 1005.0


class Geometry(NamedTuple):
    """Areas of the rectangular block, arrays over buildings (last axis 4: N, E, S, W).

    facade_area : (..., 4) m², gross wall area of each facade
    window_area : (..., 4) m², glazed area (frame included) of each facade
    opaque_wall_area : (..., 4) m², opaque wall area of each facade
    roof_area : (...,) m², roof area (one floor plate)
    """

    facade_area: np.ndarray
    window_area: np.ndarray
    opaque_wall_area: np.ndarray
    roof_area: np.ndarray


class ThermalNetwork(NamedTuple):
    """2R2C parameters derived from an envelope, arrays over buildings.

    r1, r2, r_win : K/W; c_wall, c_zone : J/K; solar_aperture : (..., 5) m² (N, E, S, W, roof);
    h_tr_ms, h_op, h_window, h_ventilation : the conductances behind them, W/K.
    """

    r1: np.ndarray
    r2: np.ndarray
    r_win: np.ndarray
    c_wall: np.ndarray
    c_zone: np.ndarray
    solar_aperture: np.ndarray
    h_tr_ms: np.ndarray
    h_op: np.ndarray
    h_window: np.ndarray
    h_ventilation: np.ndarray


def block_geometry(floor_area, n_floors, aspect_ratio, floor_to_floor_height, window_to_wall_ratio):
    """Areas of a rectangular block; every argument broadcasts over buildings.

    Parameters
    ----------
    floor_area : conditioned floor area of all floors, m²
    n_floors : number of floors
    aspect_ratio : length / width of the floor plate (length runs east-west), dimensionless
    floor_to_floor_height : m
    window_to_wall_ratio : glazed / gross facade area, dimensionless, same on every facade

    Returns
    -------
    Geometry
    """
    plate = np.asarray(floor_area, dtype=float) / n_floors
    width = np.sqrt(plate / aspect_ratio)
    length = aspect_ratio * width
    height = np.asarray(n_floors * floor_to_floor_height, dtype=float)
    facade = np.stack([length * height, width * height, length * height, width * height], axis=-1)
    window = facade * np.asarray(window_to_wall_ratio, dtype=float)[..., None]
    return Geometry(facade, window, facade - window, plate)


def thermal_network(
    *,
    floor_area,
    n_floors,
    aspect_ratio,
    floor_to_floor_height,
    ceiling_height,
    window_to_wall_ratio,
    u_wall,
    u_roof,
    u_window,
    g_window,
    frame_fraction,
    shading_factor,
    solar_absorptance,
    ventilation_rate,
    mass_class_index,
    furnishing_capacity,
) -> ThermalNetwork:
    """Derive R1, R2, R_win, C, C_zone and the solar apertures; arguments broadcast.

    Units as in :class:`Envelope`; ``mass_class_index`` indexes :data:`MASS_CLASSES`.
    Raises :class:`~sccopt.errors.SccoptInputError` if ``R2 <= 0`` for any building (the opaque
    envelope conducts at least as much as the mass-to-air coupling ``H_tr,ms``).
    """
    geometry = block_geometry(
        floor_area, n_floors, aspect_ratio, floor_to_floor_height, window_to_wall_ratio
    )
    floor_area = np.asarray(floor_area, dtype=float)
    index = np.asarray(mass_class_index, dtype=int)
    h_tr_ms = H_MS * MASS_CLASS_AREA_RATIO[index] * floor_area
    u_wall = np.asarray(u_wall, dtype=float)
    u_roof = np.asarray(u_roof, dtype=float)
    h_op = u_wall * geometry.opaque_wall_area.sum(axis=-1) + u_roof * geometry.roof_area
    r1 = 1.0 / h_tr_ms
    r2 = 1.0 / h_op - r1
    if np.any(r2 <= 0.0):
        i = int(np.argmax(np.ravel(r2 <= 0.0)))
        h_op_i, h_ms_i = np.ravel(np.broadcast_to(h_op, r2.shape))[i], np.ravel(h_tr_ms)[i]
        raise SccoptInputError(
            f"envelope[{i}]: R2 = 1/H_op - R1 = {np.ravel(r2)[i]:.3e} K/W is not allowed; R2 > 0 "
            f"requires the opaque conductance H_op = {h_op_i:.4g} W/K to stay below "
            f"H_tr,ms = h_ms A_m = {h_ms_i:.4g} W/K: lower u_wall/u_roof or choose a heavier "
            "mass_class"
        )
    h_window = np.asarray(u_window, dtype=float) * geometry.window_area.sum(axis=-1)
    h_ventilation = AIR_HEAT_CAPACITY * 1e-3 * np.asarray(ventilation_rate) * floor_area
    r_win = 1.0 / (h_window + h_ventilation)
    c_wall = MASS_CLASS_CAPACITY[index] * floor_area
    c_zone = (AIR_HEAT_CAPACITY * np.asarray(ceiling_height) + furnishing_capacity) * floor_area
    opaque_factor = np.asarray(solar_absorptance, dtype=float) * R_SE
    window_factor = np.asarray(g_window) * (1.0 - np.asarray(frame_fraction)) * shading_factor
    facades = (
        (opaque_factor * u_wall)[..., None] * geometry.opaque_wall_area
        + np.asarray(window_factor, dtype=float)[..., None] * geometry.window_area
    )
    roof = opaque_factor * u_roof * geometry.roof_area
    aperture = np.concatenate([facades, np.asarray(roof)[..., None]], axis=-1)
    return ThermalNetwork(
        r1, r2, r_win, c_wall, c_zone, aperture, h_tr_ms, h_op, h_window, h_ventilation
    )


@dataclass(frozen=True)
class Envelope:
    """Validated geometry and envelope of one building.

    Attributes
    ----------
    floor_area : float
        Conditioned floor area of all floors, A_f, m².
    n_floors : int
        Number of floors (>= 1).
    aspect_ratio : float
        Floor-plate length / width (length faces north and south), dimensionless.
    floor_to_floor_height : float
        m; sets the facade area.
    ceiling_height : float
        Height of the conditioned air volume per floor, m (<= floor_to_floor_height).
    window_to_wall_ratio : float
        Glazed / gross facade area, same on every facade, in [0, 0.95].
    u_wall, u_roof, u_window : float
        Thermal transmittance of opaque wall, roof and window (frame included), W/(m² K).
    g_window : float
        Total solar energy transmittance (SHGC) of the glazing, in (0, 1].
    frame_fraction : float
        Frame area / window area, F_F, in [0, 1).
    solar_absorptance : float
        Solar absorptance of the opaque outer surfaces, alpha, in [0, 1].
    ventilation_rate : float
        Outdoor air (mechanical ventilation + infiltration) per m² of floor, L/(s m²).
    mass_class : str
        ISO 13790 thermal-mass class, one of :data:`MASS_CLASSES`.
    furnishing_capacity : float
        Heat capacity of furnishings coupled to the zone air, J/(K m²) of floor (>= 0).
    shading_factor : float
        External shading reduction factor F_sh of the windows, in [0, 1].
    """

    floor_area: float
    n_floors: int
    aspect_ratio: float
    floor_to_floor_height: float
    ceiling_height: float
    window_to_wall_ratio: float
    u_wall: float
    u_roof: float
    u_window: float
    g_window: float
    frame_fraction: float
    solar_absorptance: float
    ventilation_rate: float
    mass_class: str
    furnishing_capacity: float = 10e3
    shading_factor: float = 1.0

    def __post_init__(self) -> None:
        for name in ("floor_area", "aspect_ratio", "floor_to_floor_height", "ceiling_height",
                     "u_wall", "u_roof", "u_window", "ventilation_rate"):
            object.__setattr__(self, name, positive_finite(f"Envelope.{name}", getattr(self, name)))
        floors = self.n_floors
        if (isinstance(floors, bool) or not isinstance(floors, (int, float, np.integer))
                or not float(floors).is_integer() or floors < 1):
            raise SccoptInputError(
                f"Envelope.n_floors = {floors!r} is not allowed; an integer >= 1 is required"
            )
        object.__setattr__(self, "n_floors", int(floors))
        in_range("Envelope.ceiling_height", self.ceiling_height, 0.0, self.floor_to_floor_height)
        for name, low, high in (("window_to_wall_ratio", 0.0, 0.95), ("g_window", 1e-6, 1.0),
                                ("frame_fraction", 0.0, 0.99), ("solar_absorptance", 0.0, 1.0),
                                ("shading_factor", 0.0, 1.0)):
            value = in_range(f"Envelope.{name}", getattr(self, name), low, high)
            object.__setattr__(self, name, value)
        furnishing = finite("Envelope.furnishing_capacity", self.furnishing_capacity)
        if furnishing < 0.0:
            raise SccoptInputError(
                f"Envelope.furnishing_capacity = {furnishing!r} is not allowed; "
                "a value >= 0 J/(K m²) is required"
            )
        object.__setattr__(self, "furnishing_capacity", furnishing)
        one_of("Envelope.mass_class", self.mass_class, MASS_CLASSES)

    @property
    def mass_class_index(self) -> int:
        """Index of :attr:`mass_class` in :data:`MASS_CLASSES`."""
        return MASS_CLASSES.index(self.mass_class)

    def geometry(self) -> Geometry:
        """Facade, window, opaque and roof areas, m²."""
        return block_geometry(self.floor_area, self.n_floors, self.aspect_ratio,
                              self.floor_to_floor_height, self.window_to_wall_ratio)

    def thermal_network(self) -> ThermalNetwork:
        """R1, R2, R_win (K/W), C, C_zone (J/K) and solar apertures (m²) of this envelope."""
        network = thermal_network(**self.array_arguments())
        return ThermalNetwork(*(np.asarray(v)[()] if np.ndim(v) == 0 else np.asarray(v)
                                for v in network))

    def array_arguments(self) -> dict[str, float]:
        """Keyword arguments of :func:`thermal_network` for this envelope."""
        names = ("floor_area", "n_floors", "aspect_ratio", "floor_to_floor_height",
                 "ceiling_height", "window_to_wall_ratio", "u_wall", "u_roof", "u_window",
                 "g_window", "frame_fraction", "shading_factor", "solar_absorptance",
                 "ventilation_rate", "furnishing_capacity")
        arguments = {name: getattr(self, name) for name in names}
        arguments["mass_class_index"] = self.mass_class_index
        return arguments
