"""The C-obstacle from depth maps: the paper's Eq. 2 (Section II-A) and its grey areas.

A configuration ``q`` is in the C-obstacle when ``M_dm(q) >= O_dm - eps`` on
some pixel. :mod:`~cforce.cobstacle.depth_map` evaluates Eq. 2 over the whole
grid (and the depth clearance ``min O_dm - M_dm(q)``),
:mod:`~cforce.cobstacle.local` near one configuration,
:mod:`~cforce.cobstacle.fusion` over several cameras (the grey-area reduction
Section VII proposes), :mod:`~cforce.cobstacle.exact` by Coal's signed distances to
the obstacles' shadows (the ground truth), and
:mod:`~cforce.cobstacle.validation` compares the two.
:mod:`~cforce.cobstacle.depth_space` gives the whole arm, at any number of
joints, a clearance from the depth image itself and repulsive joint torques
(after Flacco et al., ICRA 2012).
"""

from cforce.cobstacle.depth_map import (
    INVALID_POLICIES,
    c_obstacle,
    check_eps,
    depth_clearance,
    observed_depth,
    threshold_levels,
)
from cforce.cobstacle.depth_space import (
    Clearance,
    ControlPoint,
    DepthSpaceClearance,
    ObservedPoints,
    control_points_along,
)
from cforce.cobstacle.exact import ShadowVolume, covering_points, exact_c_obstacle, shadow_volume
from cforce.cobstacle.fusion import fused_c_obstacle, grey_area_cells, grey_area_reduction
from cforce.cobstacle.local import LocalCells, local_cells
from cforce.cobstacle.validation import Agreement, cell_max_depth, compare_with_exact

__all__ = [
    "Agreement",
    "Clearance",
    "ControlPoint",
    "DepthSpaceClearance",
    "INVALID_POLICIES",
    "LocalCells",
    "ObservedPoints",
    "ShadowVolume",
    "c_obstacle",
    "cell_max_depth",
    "check_eps",
    "compare_with_exact",
    "control_points_along",
    "covering_points",
    "depth_clearance",
    "exact_c_obstacle",
    "fused_c_obstacle",
    "grey_area_cells",
    "grey_area_reduction",
    "local_cells",
    "observed_depth",
    "shadow_volume",
    "threshold_levels",
]
