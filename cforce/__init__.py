"""Active compliance from depth images: the depth-map C-obstacle and repulsive C-forces.

Implements Sections II and III of Schiavi, Flacco and Bicchi, "Integration of
Active and Passive Compliance Control for Safe Human-Robot Coexistence"
(ICRA 2009). Works for any robot given as a Pinocchio ``Model`` and
``GeometryModel``.

The top level holds the core types and functions: the camera and depth
rendering, the C-space grid, the manipulator depth atlas, the C-obstacle of
Eq. 2 and its exact counterpart, the C-forces of Section III, scenes and robots,
and the errors. The 2-D simulator of Section V is :mod:`cforce.sim2d`; the slow,
obvious references of the tests are :mod:`cforce.testing`.
"""

from cforce._version import __version__ as __version__
from cforce.atlas import ManipulatorDepthAtlas
from cforce.cobstacle import (
    DepthSpaceClearance,
    LocalCells,
    c_obstacle,
    depth_clearance,
    exact_c_obstacle,
    fused_c_obstacle,
    local_cells,
)
from cforce.errors import CacheError, CForceError, InvalidInputError, ModelError
from cforce.forces import CForce, COGCForce, MDCForce, PDCForce, StaticCForce
from cforce.geometry import PinholeCamera, bounding_geometry, render_depth
from cforce.grid import CGrid
from cforce.robot import load_robot
from cforce.scene import DepthSensor, HumanArm, Scene, load_scene, self_filter

__all__ = [
    "CForce",
    "CForceError",
    "CGrid",
    "COGCForce",
    "CacheError",
    "DepthSensor",
    "DepthSpaceClearance",
    "HumanArm",
    "InvalidInputError",
    "LocalCells",
    "MDCForce",
    "ManipulatorDepthAtlas",
    "ModelError",
    "PDCForce",
    "PinholeCamera",
    "Scene",
    "StaticCForce",
    "bounding_geometry",
    "c_obstacle",
    "depth_clearance",
    "exact_c_obstacle",
    "fused_c_obstacle",
    "load_robot",
    "load_scene",
    "local_cells",
    "render_depth",
    "self_filter",
]
