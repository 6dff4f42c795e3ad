"""Active compliance from depth images: the depth-map C-obstacle and repulsive C-forces.

Implements Sections II and III of Schiavi, Flacco and Bicchi, "Integration of
Active and Passive Compliance Control for Safe Human-Robot Coexistence"
(ICRA 2009). Works for any robot given as a Pinocchio ``Model`` and
``GeometryModel``.
"""

from cforce.camera import PinholeCamera
from cforce.exact import exact_c_obstacle
from cforce.errors import CacheError, CForceError, InvalidInputError, ModelError
from cforce.grid import CGrid
from cforce.human import HumanArm
from cforce.raycast import ray_intervals
from cforce.render import render_depth
from cforce.scene import Scene, load_scene
from cforce.sensor import DepthSensor

__all__ = [
    "CForceError",
    "CGrid",
    "CacheError",
    "DepthSensor",
    "HumanArm",
    "InvalidInputError",
    "ModelError",
    "PinholeCamera",
    "Scene",
    "exact_c_obstacle",
    "load_scene",
    "ray_intervals",
    "render_depth",
]
