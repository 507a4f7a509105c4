"""Building thermal models: parameters, the 2R2C state space, clusters, archetypes, populations."""

from sccopt.buildings.cluster import BuildingCluster
from sccopt.buildings.parameters import BuildingParameters

__all__ = ["BuildingCluster", "BuildingParameters"]
