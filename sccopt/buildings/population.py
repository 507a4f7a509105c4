"""Seeded, vectorised generator of building populations drawn around the archetypes.

Every parameter is drawn on arrays over buildings from one ``numpy.random.Generator``
(uniform distributions; ranges in :data:`RELATIVE_RANGES`, :data:`ABSOLUTE_RANGES` and
docs/buildings.md). The thermal-mass class moves to a neighbouring ISO 13790 class with
probability 1/4 each way. A randomised building whose HVAC peak electric power falls outside
its archetype's ``peak_electric_range`` is redrawn (all its parameters), so a population is
drawn from the documented ranges conditioned on that band; the band is not imposed when the
caller sets ``floor_area`` or ``peak_hvac_electric``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from sccopt.buildings import sizing
from sccopt.buildings.archetypes import Archetype, archetype
from sccopt.buildings.cluster import BuildingCluster
from sccopt.buildings.envelope import MASS_CLASSES, thermal_network
from sccopt.disturbances.spec import GainSpec
from sccopt.errors import SccoptInputError
from sccopt.validation import positive_finite_array

#: Uniform draw in ``nominal x [1 - h, 1 + h]`` for each field, h dimensionless.
RELATIVE_RANGES = MappingProxyType({
    "floor_area": 0.30, "u_wall": 0.20, "u_roof": 0.20, "u_window": 0.20,
    "window_to_wall_ratio": 0.20, "ventilation_rate": 0.30, "furnishing_capacity": 0.30,
    "people_gain_density": 0.20, "lighting_power_density": 0.20, "plug_power_density": 0.20,
    "cop": 0.10,
})
#: Uniform draw in ``nominal + [-h, h]`` (units of the field; fractions clipped to [0, 1]).
ABSOLUTE_RANGES = MappingProxyType({
    "lighting_base_fraction": 0.05, "plug_base_fraction": 0.10, "sizing_factor": 0.10,
    "schedule_shift": 45 * 60.0,
})
_CLUSTER_FIELDS = ("r1", "r2", "r_win", "c_wall", "c_zone", "cooling_capacity", "cop", "floor_area")
_GAIN_FIELDS = ("floor_area", "solar_aperture", "people_gain_density", "lighting_power_density",
                "plug_power_density", "lighting_base_fraction", "plug_base_fraction",
                "schedule_shift")
#: Maximum number of redraw rounds for buildings outside their peak-electric band.
MAX_REDRAW_ROUNDS = 200

_ENVELOPE_FIELDS = ("floor_area", "n_floors", "aspect_ratio", "floor_to_floor_height",
                    "ceiling_height", "window_to_wall_ratio", "u_wall", "u_roof", "u_window",
                    "g_window", "frame_fraction", "shading_factor", "solar_absorptance",
                    "ventilation_rate", "furnishing_capacity")
_ARCHETYPE_FIELDS = ("people_gain_density", "lighting_power_density", "plug_power_density",
                     "lighting_base_fraction", "plug_base_fraction", "cop", "sizing_factor")


@dataclass(frozen=True)
class Population:
    """A generated population of buildings.

    Attributes
    ----------
    cluster : BuildingCluster
        Thermal parameters, capacities (W), COPs and floor areas (m²); names like
        ``"medium_office_003"``.
    gains : GainSpec
        Per-building solar apertures and internal-gain inputs.
    design_cooling_load : (n,) W
        Steady-state design cooling load (thermal) of each building (module ``sizing``).
    parameters : Mapping[str, (n,) array]
        Every drawn per-building value (envelope fields in the units of
        :class:`~sccopt.buildings.envelope.Envelope`, ``mass_class_index`` into
        :data:`~sccopt.buildings.envelope.MASS_CLASSES`, gain densities, ``cop``,
        ``sizing_factor``, ``schedule_shift`` in s).
    """

    cluster: BuildingCluster
    gains: GainSpec
    design_cooling_load: np.ndarray
    parameters: Mapping[str, np.ndarray]

    @property
    def n_buildings(self) -> int:
        """Number of buildings."""
        return self.cluster.n_buildings


def generate_population(
    counts: Mapping[str, int] | Sequence[tuple[str, int]],
    seed: int | np.random.Generator,
    *,
    randomize: bool = True,
    floor_area: float | np.ndarray | None = None,
    peak_hvac_electric: float | np.ndarray | None = None,
) -> Population:
    """Draw a population of buildings around the archetypes.

    Parameters
    ----------
    counts : {archetype name: count} or [(archetype name, count), ...]
        How many buildings of each archetype (counts >= 0, at least one building in total).
    seed : int or numpy.random.Generator
        Seed (int >= 0) of, or the Generator used for, every random draw.
    randomize : bool
        False gives every building its archetype's nominal values.
    floor_area : float or (n,) array, optional
        Nominal floor area (m²) replacing the archetypes' own; with ``randomize`` the drawn
        areas scatter around it by the documented range.
    peak_hvac_electric : float or (n,) array, optional
        HVAC peak electric power in W; sets ``cooling_capacity = peak x COP`` (e.g. 200e3 for
        the paper's "200 kW building").

    Returns
    -------
    Population
    """
    groups = _parse_counts(counts)
    rng = _generator(seed)
    n = sum(count for _, count in groups)
    kinds = [archetype(name) for name, _ in groups]
    repeats = [count for _, count in groups]
    nominal = {key: np.repeat([_nominal(a, key) for a in kinds], repeats) for key in
               (*_ENVELOPE_FIELDS, "mass_class_index", *_ARCHETYPE_FIELDS, "schedule_shift")}
    band = np.repeat(np.array([a.peak_electric_range for a in kinds], dtype=float).reshape(-1, 2),
                     repeats, axis=0)
    fixed_area = None if floor_area is None else _per_building("floor_area", floor_area, n)
    peak = None if peak_hvac_electric is None else _per_building(
        "peak_hvac_electric", peak_hvac_electric, n)

    if fixed_area is not None:
        nominal["floor_area"] = fixed_area
    values = _draw(rng, nominal) if randomize else {k: v.copy() for k, v in nominal.items()}
    load, network = _design(values)
    if randomize and fixed_area is None and peak is None:
        for _ in range(MAX_REDRAW_ROUNDS):
            electric = sizing.cooling_capacity(load, values["sizing_factor"]) / values["cop"]
            bad = np.flatnonzero((electric < band[:, 0]) | (electric > band[:, 1]))
            if bad.size == 0:
                break
            redrawn = _draw(rng, {key: array[bad] for key, array in nominal.items()})
            for key, array in redrawn.items():
                values[key][bad] = array
            load, network = _design(values)
        else:
            raise SccoptInputError(
                f"could not draw {bad.size} buildings inside their peak_electric_range in "
                f"{MAX_REDRAW_ROUNDS} rounds; the archetype ranges are inconsistent"
            )
    if peak is None:
        capacity = sizing.cooling_capacity(load, values["sizing_factor"])
    else:
        capacity = peak * values["cop"]

    cluster = BuildingCluster(
        r1=network.r1, r2=network.r2, r_win=network.r_win, c_wall=network.c_wall,
        c_zone=network.c_zone, cooling_capacity=capacity, cop=values["cop"],
        floor_area=values["floor_area"], names=_names(groups),
        archetypes=tuple(np.repeat([name for name, _ in groups], repeats).tolist()),
    )
    gains = GainSpec(
        floor_area=values["floor_area"], solar_aperture=network.solar_aperture,
        **{key: values[key] for key in ("people_gain_density", "lighting_power_density",
                                        "plug_power_density", "lighting_base_fraction",
                                        "plug_base_fraction", "schedule_shift")},
    )
    for array in values.values():
        array.setflags(write=False)
    load.setflags(write=False)
    return Population(cluster, gains, load, MappingProxyType(values))


def concatenate_populations(populations: Sequence[Population]) -> Population:
    """One population holding the buildings of ``populations`` in order.

    Names are renumbered per archetype (``medium_office_001``, ...) so that they stay unique.
    """
    populations = list(populations)
    if not populations:
        raise SccoptInputError("populations = [] is not allowed; at least one is required")
    if len(populations) == 1:
        return populations[0]
    kinds = tuple(k for p in populations for k in p.cluster.archetypes)
    columns = {name: np.concatenate([getattr(p.cluster, name) for p in populations])
               for name in _CLUSTER_FIELDS}
    cluster = BuildingCluster(**columns, names=_names([(k, 1) for k in kinds]), archetypes=kinds)
    gains = GainSpec(**{name: np.concatenate([getattr(p.gains, name) for p in populations])
                        for name in _GAIN_FIELDS})
    load = np.concatenate([p.design_cooling_load for p in populations])
    keys = populations[0].parameters.keys()
    parameters = {key: np.concatenate([p.parameters[key] for p in populations]) for key in keys}
    return Population(cluster, gains, load, MappingProxyType(parameters))


def _draw(rng: np.random.Generator, nominal: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Randomised copy of the nominal per-building arrays (see module docstring)."""
    values = {key: np.array(array, dtype=float) for key, array in nominal.items()}
    size = values["floor_area"].shape
    for key, half in RELATIVE_RANGES.items():
        values[key] = nominal[key] * rng.uniform(1.0 - half, 1.0 + half, size)
    for key, half in ABSOLUTE_RANGES.items():
        values[key] = nominal[key] + rng.uniform(-half, half, size)
    for key in ("lighting_base_fraction", "plug_base_fraction"):
        values[key] = np.clip(values[key], 0.0, 1.0)
    step = rng.choice(np.array([-1, 0, 1]), size=size, p=[0.25, 0.5, 0.25])
    values["mass_class_index"] = np.clip(nominal["mass_class_index"] + step, 0,
                                         len(MASS_CLASSES) - 1).astype(float)
    return values


def _design(values: Mapping[str, np.ndarray]):
    """Design cooling load (W) and thermal network of per-building value arrays."""
    network = thermal_network(
        **{key: values[key] for key in _ENVELOPE_FIELDS},
        mass_class_index=values["mass_class_index"].astype(int),
    )
    solar = sizing.design_solar_gain(network.solar_aperture)
    internal = sizing.design_internal_gain(values["floor_area"], values["people_gain_density"],
                                           values["lighting_power_density"],
                                           values["plug_power_density"])
    load = sizing.design_cooling_load(network.r1, network.r2, network.r_win, solar, internal)
    return load, network


def _nominal(kind: Archetype, key: str) -> float:
    if key == "mass_class_index":
        return float(kind.envelope.mass_class_index)
    if key == "schedule_shift":
        return 0.0
    if key in _ENVELOPE_FIELDS:
        return float(getattr(kind.envelope, key))
    return float(getattr(kind, key))


def _parse_counts(counts) -> list[tuple[str, int]]:
    items = list(counts.items()) if isinstance(counts, Mapping) else list(counts)
    groups = []
    for item in items:
        try:
            name, count = item
        except (TypeError, ValueError):
            raise SccoptInputError(
                f"counts entry {item!r} is not allowed; (archetype name, count) is required"
            ) from None
        archetype(name)
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
            raise SccoptInputError(
                f"counts[{name!r}] = {count!r} is not allowed; an integer >= 0 is required"
            )
        groups.append((name, int(count)))
    if sum(count for _, count in groups) == 0:
        raise SccoptInputError(f"counts = {counts!r} gives no building; at least one is required")
    return groups


def _generator(seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SccoptInputError(
            f"seed = {seed!r} is not allowed; an integer >= 0 or a numpy Generator is required"
        )
    return np.random.default_rng(int(seed))


def _per_building(field: str, value, n: int) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if array.shape != (n,):
        raise SccoptInputError(
            f"{field} has shape {array.shape}; a number or a ({n},) array (one per building) "
            "is required"
        )
    return positive_finite_array(field, array).copy()


def _names(groups: Sequence[tuple[str, int]]) -> tuple[str, ...]:
    seen: dict[str, int] = {}
    names = []
    for name, count in groups:
        start = seen.get(name, 0)
        names.extend(f"{name}_{k:03d}" for k in range(start + 1, start + count + 1))
        seen[name] = start + count
    return tuple(names)
