"""The exact C-obstacle: Coal's signed distances between the arm and the obstacles' shadows.

This is the ground truth the depth-map C-obstacle (Eq. 2) is checked against.
A camera cannot see behind what it sees, so the paper counts the "grey
points", the space an obstacle hides, as obstacle (Section II-A, Fig. 2).
For a convex obstacle ``K`` seen from the camera centre ``c`` that hidden
space together with ``K`` is the *shadow volume*

    ``S(K) = { c + l (s - c) : s in K, 1 <= l <= L }``,

which is convex and equals the convex hull of ``K`` and its copy scaled by
``L`` about ``c`` (derived here, docs "Sources": the midpoint of ``l1 s1`` and
``l2 s2`` is ``m s`` with ``m = (l1 + l2) / 2`` and ``s`` a convex
combination of ``s1, s2``). ``L`` is chosen so that the far copy lies beyond
``far`` (m, camera depth), a bound on the arm's depth
(:func:`cforce.geometry.armdepth.arm_depth_bound`, importable from here too).

Polytope error. Boxes are exact (8 corners). Round primitives are replaced
by polytopes that *contain* them: on a sphere of radius ``r`` sample points
``P`` (a Fibonacci lattice); the hull of ``P`` contains the ball of radius
``rho r``, ``rho`` the smallest facet-plane distance of the unit-sphere hull
(its support function is at least ``rho`` in every direction), so the hull
of ``P / rho`` contains the sphere and lies within ``r / rho`` of the centre:
it exceeds the sphere by at most ``r (1 / rho - 1)``. A capsule is the
segment swept by that ball (the two end copies of ``P / rho``), a cylinder
the segment swept by a regular ``n``-gon circumscribing its cap circle
(excess ``r (1 / cos(pi / n) - 1)``). The lattice size is chosen so that the
excess is at most ``tolerance`` (default 0.1 mm). The scaled far copy scales
the excess with it, so at camera depth ``z`` the shadow polytope exceeds the
exact shadow by at most ``tolerance * z / z_near`` (``z_near`` the obstacle's
nearest depth): a constant ``tolerance / z_near`` in angle, about 1 % of a
pixel for the default camera (fx = 150 px, obstacle at 1.5 m: 1e-4 m against
a 1 cm footprint). Signed distances to the polytope are therefore at most
that much smaller than to the exact shadow, never larger.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull

from cforce.configuration import check_joints, grid_configuration
from cforce.errors import InvalidInputError
from cforce.geometry.armdepth import arm_depth_bound
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import ObstacleLike, as_primitives
from cforce.grid import CGrid
from cforce.progress import track

_SPHERE_SIZES = tuple(64 * 2**k for k in range(9))  # 64 ... 16384 lattice points


@cache
def _unit_sphere(n: int) -> tuple[NDArray[np.float64], float]:
    """A Fibonacci lattice of ``n`` unit vectors and the inradius ``rho`` of its hull."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + np.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    pts = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    rho = float(np.min(-ConvexHull(pts).equations[:, 3]))
    pts.setflags(write=False)
    return pts, rho


def _sphere_cover(radius: float, tolerance: float) -> tuple[NDArray[np.float64], float]:
    """Points whose hull contains the ball of ``radius`` (m) centred at 0, and its excess (m)."""
    for n in _SPHERE_SIZES:
        pts, rho = _unit_sphere(n)
        excess = radius * (1.0 / rho - 1.0)
        if excess <= tolerance:
            break
    return pts * (radius / rho), excess


def _circle_cover(radius: float, tolerance: float) -> tuple[NDArray[np.float64], float]:
    """Vertices (x, y) of a regular polygon circumscribing the circle of ``radius``; excess (m)."""
    n = 8
    while radius * (1.0 / np.cos(np.pi / n) - 1.0) > tolerance and n < 4096:
        n *= 2
    R = radius / np.cos(np.pi / n)
    a = 2.0 * np.pi * np.arange(n) / n
    return np.stack([R * np.cos(a), R * np.sin(a)], axis=1), R - radius


def covering_points(shape: coal.ShapeBase, tolerance: float = 1e-4) -> tuple[NDArray, float]:
    """Points (shape frame, m) whose convex hull contains ``shape``, and the hull's excess (m).

    The hull lies within ``excess <= tolerance`` of the shape (0 for a box).
    """
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return signs * h, 0.0
    if isinstance(shape, coal.Sphere):
        return _sphere_cover(float(shape.radius), tolerance)
    if isinstance(shape, coal.Capsule):
        pts, excess = _sphere_cover(float(shape.radius), tolerance)
        h = np.array([0.0, 0.0, float(shape.halfLength)])
        return np.vstack([pts - h, pts + h]), excess
    if isinstance(shape, coal.Cylinder):
        xy, excess = _circle_cover(float(shape.radius), tolerance)
        h = float(shape.halfLength)
        ring = np.hstack([xy, np.zeros((xy.shape[0], 1))])
        return np.vstack([ring - [0, 0, h], ring + [0, 0, h]]), excess
    raise InvalidInputError(
        "shadow volumes support coal.Sphere, coal.Capsule, coal.Cylinder, coal.Box; got "
        f"{type(shape).__module__}.{type(shape).__name__}"
    )


def _hull(points: NDArray[np.float64]) -> coal.ConvexBase:
    vec = coal.StdVec_Vec3s()
    vec.extend(list(np.ascontiguousarray(points, dtype=float)))
    return coal.Convex.convexHull(vec, False, "")


@dataclass(frozen=True, eq=False)
class ShadowVolume:
    """The shadow of one convex primitive as a Coal polytope, in world coordinates.

    Attributes:
        convex: the ``coal.ConvexBase`` (vertices in the world frame; place it
            with the identity transform). Keep this object alive while Coal uses it.
        excess: how far (m) the polytope may exceed the exact shadow at the
            obstacle's nearest depth ``z_near``; at depth ``z`` the bound is
            ``excess * z / z_near``.
        z_near: the obstacle's nearest camera depth (m).
        far: camera depth (m) beyond which the shadow is cut (the far copy's nearest depth).
    """

    convex: coal.ConvexBase
    excess: float
    z_near: float
    far: float


def shadow_volume(
    cam: PinholeCamera,
    shape: coal.ShapeBase,
    world_T_shape: pin.SE3,
    far: float,
    tolerance: float = 1e-4,
) -> ShadowVolume:
    """The shadow volume (obstacle plus all it hides from ``cam``) up to camera depth ``far`` (m).

    Raises :class:`InvalidInputError` when the obstacle reaches the camera
    plane (depth <= 0): its shadow would be unbounded.
    """
    local, excess = covering_points(shape, tolerance)
    R, t = np.asarray(world_T_shape.rotation), np.asarray(world_T_shape.translation)
    pw = local @ R.T + t
    c = cam.center
    depth = cam.to_camera(pw)[:, 2]
    z_near = float(depth.min())
    if z_near <= 1e-9:
        raise InvalidInputError(
            f"obstacle {type(shape).__name__} at {t.tolist()} reaches the camera plane "
            f"(nearest depth {z_near} m): its shadow is unbounded"
        )
    scale = max(float(far) / z_near, 1.0)
    pts = np.vstack([pw, c + scale * (pw - c)]) if scale > 1.0 else pw
    return ShadowVolume(_hull(pts), excess, z_near, z_near * scale)


def exact_c_obstacle(
    model: pin.Model,
    collision_model: pin.GeometryModel,
    cam: PinholeCamera,
    obstacles: Sequence[ObstacleLike],
    grid: CGrid,
    eps: float = 0.0,
    shadow: bool = True,
    return_distance: bool = False,
    *,
    t: float = 0.0,
    far: float | None = None,
    tolerance: float = 1e-4,
    progress: bool = False,
    cells: ArrayLike | None = None,
) -> NDArray[np.bool_] | tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Coal's exact C-obstacle on ``grid``: cells whose arm comes within ``eps`` of a shadow.

    For each cell centre ``q``: Pinocchio forward kinematics and
    ``updateGeometryPlacements``, then ``coal.distance`` (signed: negative
    when penetrating) between every collision object of ``collision_model``
    and every obstacle's shadow volume (:func:`shadow_volume`), or the
    obstacle itself with ``shadow=False``. The cell is occupied when the
    smallest signed distance is ``<= eps`` (m).

    Args:
        model, collision_model: the robot (any Pinocchio model; every geometry
            object counts, including those fixed to the world).
        cam: the camera whose shadows are used.
        obstacles: ``(shape, world_T_shape)`` pairs and obstacle objects
            (posed at time ``t``, s); spheres, capsules, cylinders, boxes.
        grid: the C-space grid (one axis per degree of freedom, ``model.nv``;
            :func:`cforce.configuration.grid_configuration`).
        eps: safety margin (m), as in Eq. 2.
        shadow: use shadow volumes (the paper's C-obstacle) or the bare obstacles.
        return_distance: also return the signed distances (m), shape ``grid.shape``.
        far: depth (m) to which shadows reach; default :func:`arm_depth_bound`.
        tolerance: largest excess (m) of the polytope over a round primitive.
        progress: report progress on standard error (:mod:`cforce.progress`).
        cells: flat indices of the cells to check (a subsample of a large
            grid); default all. The others get the distance ``+inf`` (free).

    Returns:
        ``occupied`` (bool, ``grid.shape``), or ``(occupied, distance)``. With no
        obstacle every distance is ``+inf``.

    The shadow is the obstacle's whole geometric shadow; a depth image sees
    only what lies in the field of view, so compare with the depth-map
    C-obstacle on obstacles fully in view (:func:`cforce.geometry.render.in_view`).

    Accuracy: with ``shadow=True`` the distances are at most the polytope
    excess (module docstring) below the exact shadow's; Coal's GJK/EPA run at
    tolerance 1e-8 m. (Coal 3.0.3's penetration depth of a point deep inside
    a ``Cylinder`` can be the lateral depth even near a cap: negative values
    are reliable in sign, not always in size.)
    """
    check_joints(model)
    if grid.ndim != model.nv:
        raise InvalidInputError(
            f"grid has {grid.ndim} axes, the model has nv = {model.nv} degrees of freedom "
            f"(nq = {model.nq} configuration coordinates)"
        )
    if not (np.isfinite(eps) and eps >= 0):
        raise InvalidInputError(
            f"eps must be finite and >= 0 (m), got {eps!r}", name="eps", value=eps
        )
    prims = as_primitives(obstacles, t)
    # `volumes` keeps a Python reference to every shape handed to Coal.
    volumes: list[tuple[coal.ShapeBase, coal.Transform3s]] = []
    if shadow:
        depth_far = arm_depth_bound(model, collision_model, cam) if far is None else float(far)
        for shape, placement in prims:
            sv = shadow_volume(cam, shape, placement, depth_far, tolerance)
            volumes.append((sv.convex, coal.Transform3s()))
    else:
        for shape, placement in prims:
            covering_points(shape)  # refuses unsupported types with the same message
            volumes.append((shape, coal.Transform3s(placement.rotation, placement.translation)))

    data = model.createData()
    gdata = pin.GeometryData(collision_model)
    geoms = [g.geometry for g in collision_model.geometryObjects]
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = 1e-8
    request.epa_tolerance = 1e-8
    result = coal.DistanceResult()
    dist = np.full(grid.n_cells, np.inf)
    centers = grid.centers
    iterator = range(grid.n_cells) if cells is None else _cell_list(cells, grid)
    if progress:
        iterator = track(iterator, "exact C-obstacle", "cell")
    if volumes:
        for k in iterator:
            q = grid_configuration(model, centers[k])
            pin.updateGeometryPlacements(model, data, collision_model, gdata, q)
            best = np.inf
            for i, geom in enumerate(geoms):
                M = gdata.oMg[i]
                Tg = coal.Transform3s(M.rotation, M.translation)
                for vol, Tv in volumes:
                    result.clear()
                    d = coal.distance(geom, Tg, vol, Tv, request, result)
                    if d < best:
                        best = d
            dist[k] = best
    occupied = (dist <= eps).reshape(grid.shape)
    if return_distance:
        return occupied, dist.reshape(grid.shape)
    return occupied


def _cell_list(cells: ArrayLike, grid: CGrid) -> list[int]:
    """``cells`` as a list of flat indices of ``grid``; refuses indices outside it."""
    flat = np.asarray(cells, dtype=np.int64).reshape(-1)
    if flat.size and (flat.min() < 0 or flat.max() >= grid.n_cells):
        raise InvalidInputError(
            f"cells must be flat indices in 0..{grid.n_cells - 1}, got {flat.min()}..{flat.max()}",
            name="cells",
            value=cells,
        )
    return flat.tolist()


__all__ = [
    "ShadowVolume",
    "arm_depth_bound",
    "covering_points",
    "exact_c_obstacle",
    "shadow_volume",
]
