"""The repulsive C-forces of the paper's Section III, one module per variant.

The occupied cells near the configuration push it away: the static C-force
``F_RS`` (:mod:`~cforce.forces.static`), the cluster (centre-of-gravity)
C-force of Sections III-A and III-B with Eqs. 3 and 4 (:mod:`~cforce.forces.cog`),
and the MD and PD C-forces of Section III-C (:mod:`~cforce.forces.md`,
:mod:`~cforce.forces.pd`), on the common base of :mod:`~cforce.forces.base` (the static term
``F_RS`` of Section III, summed over the occupied cells near ``q``); each chosen by name
through :class:`~cforce.forces.method.Method`.
"""

from cforce.forces.base import CForce, InverseDistance, Neighbours, inverse_distance
from cforce.forces.cog import ClusterTrack, COGCForce, cluster_centroids
from cforce.forces.md import MDCForce
from cforce.forces.method import METHODS, Method
from cforce.forces.pd import PDCForce
from cforce.forces.static import StaticCForce

__all__ = [
    "CForce",
    "COGCForce",
    "ClusterTrack",
    "InverseDistance",
    "MDCForce",
    "METHODS",
    "Method",
    "Neighbours",
    "PDCForce",
    "StaticCForce",
    "cluster_centroids",
    "inverse_distance",
]
