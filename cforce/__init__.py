"""Active compliance from depth images: the depth-map C-obstacle and repulsive C-forces.

Implements Sections II and III of Schiavi, Flacco and Bicchi, "Integration of
Active and Passive Compliance Control for Safe Human-Robot Coexistence"
(ICRA 2009). Works for any robot given as a Pinocchio ``Model`` and
``GeometryModel``.
"""

from cforce.camera import PinholeCamera
from cforce.errors import CacheError, CForceError, InvalidInputError, ModelError
from cforce.grid import CGrid
from cforce.raycast import ray_intervals

__all__ = [
    "CForceError",
    "CGrid",
    "CacheError",
    "InvalidInputError",
    "ModelError",
    "PinholeCamera",
    "ray_intervals",
]
