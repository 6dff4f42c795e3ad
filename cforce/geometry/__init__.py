"""Camera and arm geometry: the two depth maps of the paper's Section II-A.

The pinhole camera and its pixel rays (:mod:`~cforce.geometry.camera`), exact
ray casting of Coal shapes (:mod:`~cforce.geometry.raycast`), the conservative
rasterising of triangle meshes (:mod:`~cforce.geometry.mesh`), the observed
depth image ``O_dm`` of posed obstacles (:mod:`~cforce.geometry.render`) and the
arm's own near and far depth ``M_dm(q)`` at one configuration
(:mod:`~cforce.geometry.armdepth`; many configurations at once,
:mod:`~cforce.geometry.batchcast`), and the conservative bounding primitives
that make the atlas of a deep chain affordable (:mod:`~cforce.geometry.bounding`).
Depths are camera-frame z, metres.
"""

from cforce.geometry.armdepth import ArmDepth, arm_depth_bound, geometry_axes, merge_hits
from cforce.geometry.bounding import bounding_geometry
from cforce.geometry.camera import PinholeCamera, look_at_pose
from cforce.geometry.mesh import is_mesh, mesh_triangles, rasterise_triangles
from cforce.geometry.raycast import SUPPORTED_SHAPES, ray_intervals
from cforce.geometry.render import (
    Obstacle,
    ObstacleLike,
    Primitive,
    as_primitives,
    in_view,
    local_half_extents,
    pixel_window,
    render_depth,
)

__all__ = [
    "ArmDepth",
    "Obstacle",
    "ObstacleLike",
    "PinholeCamera",
    "Primitive",
    "SUPPORTED_SHAPES",
    "arm_depth_bound",
    "as_primitives",
    "bounding_geometry",
    "geometry_axes",
    "in_view",
    "is_mesh",
    "local_half_extents",
    "look_at_pose",
    "merge_hits",
    "mesh_triangles",
    "pixel_window",
    "rasterise_triangles",
    "ray_intervals",
    "render_depth",
]
