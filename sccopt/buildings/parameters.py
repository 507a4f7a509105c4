"""Validated parameters of one 2R2C "super-zone" building (the paper's Eq. 1).

Thermal network (Fig. 1 of the paper)::

    T_amb --R2-- T_wall --R1-- T_zone --R_win-- T_amb
                   |             |
                   C           C_zone

``C`` lumps walls, roof and interior mass; ``C_zone`` is the zone air plus furnishings.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from sccopt.validation import positive_finite


@dataclass(frozen=True)
class BuildingParameters:
    """Physical parameters of one building.

    Attributes
    ----------
    r1 : float
        Resistance between the lumped wall/mass node and the zone air, K/W.
    r2 : float
        Resistance between ambient air and the wall/mass node, K/W.
    r_win : float
        Resistance between ambient air and the zone air through windows and
        infiltration/ventilation, K/W.
    c_wall : float
        Lumped heat capacity of walls, roof and interior mass (the paper's ``C``), J/K.
    c_zone : float
        Heat capacity of the zone air and furnishings (the paper's ``C_zone``), J/K.
    cooling_capacity : float
        Maximum thermal cooling power of the HVAC system, W (thermal).
    cop : float
        Coefficient of performance: thermal cooling power / electric power, dimensionless.
    floor_area : float
        Conditioned floor area, m².
    """

    r1: float
    r2: float
    r_win: float
    c_wall: float
    c_zone: float
    cooling_capacity: float
    cop: float
    floor_area: float

    def __post_init__(self) -> None:
        for field in fields(self):
            value = positive_finite(f"BuildingParameters.{field.name}", getattr(self, field.name))
            object.__setattr__(self, field.name, value)

    @property
    def peak_electric_power(self) -> float:
        """Electric power of the HVAC at full cooling capacity, W."""
        return self.cooling_capacity / self.cop
