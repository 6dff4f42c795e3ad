"""The slow, obvious references the fast paths are tested and benchmarked against.

Each function does the plainest thing the paper describes: Eq. 2 of Section
II-A by comparing every cell's full depth map with the image
(:mod:`~cforce.testing.cobstacle`), and the C-forces of Section III by Python
loops over the occupied cells and a breadth-first flood fill
(:mod:`~cforce.testing.forces`), and the rasterising of mesh triangles by
clipping each to each pixel (:mod:`~cforce.testing.mesh`), and the depth-space
clearance over every pixel (:mod:`~cforce.testing.depth_space`). They share no
computation with the fast paths of :mod:`cforce.cobstacle`, :mod:`cforce.forces`
and :mod:`cforce.geometry.mesh`, only the checks of their
arguments; the tests check that both agree and the benchmarks report speeds as
ratios to these.
"""

from cforce.testing.cobstacle import c_obstacle_naive
from cforce.testing.depth_space import depth_space_distances_brute_force
from cforce.testing.forces import (
    centroids_loop,
    cog_force_loop,
    label_bfs,
    md_force_loop,
    occupied_centres,
    pd_force_loop,
    static_force_loop,
)
from cforce.testing.mesh import rasterise_triangles_naive

__all__ = [
    "c_obstacle_naive",
    "centroids_loop",
    "cog_force_loop",
    "depth_space_distances_brute_force",
    "label_bfs",
    "md_force_loop",
    "occupied_centres",
    "pd_force_loop",
    "rasterise_triangles_naive",
    "static_force_loop",
]
