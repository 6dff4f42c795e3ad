"""The repulsive C-forces of the paper's Section III, one module per variant."""

from cforce.forces.base import CForce, InverseDistance, Neighbours, inverse_distance
from cforce.forces.cog import ClusterTrack, COGCForce, cluster_centroids
from cforce.forces.md import MDCForce
from cforce.forces.pd import PDCForce
from cforce.forces.static import StaticCForce

__all__ = [
    "CForce",
    "COGCForce",
    "ClusterTrack",
    "InverseDistance",
    "MDCForce",
    "Neighbours",
    "PDCForce",
    "StaticCForce",
    "cluster_centroids",
    "inverse_distance",
]
