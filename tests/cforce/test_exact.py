"""exact_c_obstacle and the shadow volumes, against analytic geometry and independent code."""

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cforce import CGrid, InvalidInputError, PinholeCamera, exact_c_obstacle
from cforce.cobstacle.exact import arm_depth_bound, covering_points, shadow_volume
from cforce.geometry import ray_intervals
from safe_brachistochrone.hardware.arm import load_arm

CAM = PinholeCamera.look_at(
    [0.0, -2.0, 0.5], [0.0, 0.0, 0.5], width=40, height=30, fx=40.0, fy=40.0, cx=19.5, cy=14.5
)
_POINT = coal.Sphere(1e-12)


def _dist(vol, T, p):
    T2 = coal.Transform3s(np.eye(3), np.asarray(p, dtype=float))
    req = coal.DistanceRequest()
    req.gjk_tolerance = 1e-9
    return coal.distance(vol, T, _POINT, T2, req, coal.DistanceResult())


def _at(p, R=None):
    return pin.SE3(np.eye(3) if R is None else R, np.asarray(p, dtype=float))


@pytest.mark.parametrize(
    "shape, R",
    [
        (coal.Sphere(0.15), None),
        (coal.Capsule(0.06, 0.3), pin.utils.rotate("x", 0.7)),
        (coal.Cylinder(0.08, 0.25), pin.utils.rotate("y", 1.1)),
        (coal.Box(0.2, 0.1, 0.3), pin.exp3(np.array([0.3, -0.5, 0.8]))),
    ],
)
def test_shadow_contains_everything_the_obstacle_hides(shape, R):
    placement = _at([0.1, -0.6, 0.55], R)
    sv = shadow_volume(CAM, shape, placement, far=3.0)
    assert sv.far == pytest.approx(3.0) and sv.excess <= 1e-4
    T = coal.Transform3s()
    rng = np.random.default_rng(0)
    cam_T_shape = CAM.camera_T_world * placement
    centre_px, _ = CAM.project(placement.translation)
    # Rays around the obstacle's image; points along them at depths 0.5 ... 2.9 m.
    d = np.column_stack(
        [
            (centre_px[0, 0] + rng.uniform(-8, 8, 300) - CAM.cx) / CAM.fx,
            (centre_px[0, 1] + rng.uniform(-8, 8, 300) - CAM.cy) / CAM.fy,
            np.ones(300),
        ]
    )
    near, far = ray_intervals(shape, cam_T_shape, d)
    hits = np.isfinite(near)
    assert 30 < hits.sum() < 280
    n_in = n_out = 0
    for k in range(300):
        for z in rng.uniform(0.5, 2.9, 5):
            p = CAM.pose.act(z * d[k])
            dist = _dist(sv.convex, T, p)
            if hits[k] and z >= near[k]:
                # In the true shadow: inside the (containing) polytope.
                assert dist <= 1e-8
                n_in += 1
            elif not hits[k] or z < near[k] - 1e-3:
                n_out += 0 if dist <= 0 else 1
    assert n_in > 100 and n_out > 100


def test_sphere_shadow_is_tight():
    """Signed distance to a sphere's shadow, outside its cone, is |p| sin(angle - half angle)."""
    m = np.array([0.0, 1.2, 0.0])  # sphere centre, camera frame, camera at the origin
    r = 0.2
    pose = pin.SE3(np.eye(3), np.zeros(3))
    cam = PinholeCamera(
        40, 30, 40.0, 40.0, 19.5, 14.5, pose=pin.SE3(pin.utils.rotate("x", -np.pi / 2), np.zeros(3))
    )
    assert cam.to_camera(m)[0, 2] == pytest.approx(1.2)
    sv = shadow_volume(cam, coal.Sphere(r), _at(m), far=4.0)
    half = np.arcsin(r / np.linalg.norm(m))
    rng = np.random.default_rng(1)
    n_checked = 0
    for _ in range(200):
        # A point beyond the tangent circle, at angle theta > half from the cone axis.
        theta = half + rng.uniform(0.01, 0.4)
        rho = rng.uniform(1.3, 3.0)
        phi = rng.uniform(0, 2 * np.pi)
        axis = m / np.linalg.norm(m)
        e1 = np.array([1.0, 0, 0])
        e2 = np.cross(axis, e1)
        p = rho * (np.cos(theta) * axis + np.sin(theta) * (np.cos(phi) * e1 + np.sin(phi) * e2))
        if rho * np.cos(theta - half) < np.sqrt(m @ m - r * r):
            continue  # the nearest shadow point would be on the sphere itself
        exact = rho * np.sin(theta - half)
        got = _dist(sv.convex, coal.Transform3s(), pose.act(p))
        bound = sv.excess * rho / sv.z_near  # the polytope may exceed the shadow by this
        assert exact - bound - 1e-7 <= got <= exact + 1e-7
        n_checked += 1
    assert n_checked > 100


def _one_link_robot(length=0.5, radius=0.05):
    """A single revolute joint about z at the origin with a capsule link along +x."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "yaw")
    model.lowerPositionLimit[:] = -np.pi
    model.upperPositionLimit[:] = np.pi
    gm = pin.GeometryModel()
    placement = pin.SE3(pin.utils.rotate("y", np.pi / 2), np.array([length / 2, 0, 0]))
    gm.addGeometryObject(pin.GeometryObject("link", j, placement, coal.Capsule(radius, length)))
    return model, gm


def test_no_shadow_equals_analytic_capsule_sphere_distance():
    model, gm = _one_link_robot()
    grid = CGrid([-np.pi], [np.pi], (24,))
    centre, rs = np.array([0.4, 0.3, 0.1]), 0.1
    occ, dist = exact_c_obstacle(
        model, gm, CAM, [(coal.Sphere(rs), _at(centre))], grid, shadow=False, return_distance=True
    )
    for k, (q,) in enumerate(grid.centers):
        a, b = np.zeros(3), 0.5 * np.array([np.cos(q), np.sin(q), 0])
        lam = np.clip((centre - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        exact = np.linalg.norm(centre - (a + lam * (b - a))) - 0.05 - rs
        assert dist[k] == pytest.approx(exact, abs=1e-6)
    assert np.array_equal(occ, dist <= 0)
    assert 0 < occ.sum() < 24
    occ2 = exact_c_obstacle(
        model, gm, CAM, [(coal.Sphere(rs), _at(centre))], grid, eps=0.05, shadow=False
    )
    assert np.array_equal(occ2, dist <= 0.05)


def test_softarm_no_shadow_equals_pinocchio_compute_distances():
    arm = load_arm()
    grid = CGrid(arm.model.lowerPositionLimit, arm.model.upperPositionLimit, (3, 4, 3))
    obstacles = [
        (coal.Sphere(0.1), _at([0.45, -0.1, 0.4])),
        (coal.Box(0.2, 0.2, 0.2), _at([0.2, 0.4, 0.2], pin.utils.rotate("z", 0.4))),
    ]
    _, dist = exact_c_obstacle(
        arm.model, arm.collision_model, CAM, obstacles, grid, shadow=False, return_distance=True
    )
    # Independent path: the obstacles added to a copy of the geometry model, all
    # arm-obstacle pairs, and Pinocchio's computeDistances.
    gm = arm.collision_model.copy()
    n_arm = gm.ngeoms
    ids = [
        gm.addGeometryObject(pin.GeometryObject(f"obs{k}", 0, M, s))
        for k, (s, M) in enumerate(obstacles)
    ]
    for i in range(n_arm):
        for j in ids:
            gm.addCollisionPair(pin.CollisionPair(i, j))
    data, gdata = arm.model.createData(), pin.GeometryData(gm)
    for k, q in enumerate(grid.centers):
        pin.computeDistances(arm.model, data, gm, gdata, q)
        ref = min(r.min_distance for r in gdata.distanceResults)
        assert dist.reshape(-1)[k] == pytest.approx(ref, abs=1e-5)


def test_shadow_is_a_superset_and_the_arm_hides_behind_obstacles():
    model, gm = _one_link_robot(length=0.6)
    cam = PinholeCamera.look_at(
        [0.0, -2.0, 0.0], [0.0, 0.0, 0.0], width=40, height=30, fx=40.0, fy=40.0, cx=19.5, cy=14.5
    )
    grid = CGrid([-np.pi], [np.pi], (72,))
    # A sphere between the camera and the arm's circle, not touching the arm; its
    # shadow cone (half angle 0.078 rad) runs along (0.2, 1, 0) through (0.4, 0, 0).
    obstacles = [(coal.Sphere(0.08), _at([0.2, -1.0, 0.0]))]
    occ_o, d_o = exact_c_obstacle(
        model, gm, cam, obstacles, grid, shadow=False, return_distance=True
    )
    occ_s, d_s = exact_c_obstacle(model, gm, cam, obstacles, grid, return_distance=True)
    assert not occ_o.any()
    assert np.all(d_s <= d_o + 1e-9)
    # The link (length 0.6, radius 0.05) pointing at angle q crosses the cone near
    # q = 0 and stays clear of it at q = +-pi/2 and pi.
    q = grid.axes[0]
    assert occ_s[np.argmin(np.abs(q))]
    for q_free in (-np.pi / 2, np.pi / 2, np.pi):
        assert not occ_s[np.argmin(np.abs(q - q_free))]
    # Independent check: a cell is occupied iff some point of the link lies in the
    # shadow, i.e. its camera ray meets the sphere at or before the point's depth.
    # Cells within 5 mm of the boundary are skipped (the sampling is 2000 points).
    rng = np.random.default_rng(2)
    box = rng.uniform([-0.05, -0.05, -0.05], [0.65, 0.05, 0.05], (6000, 3))
    seg = np.clip(box[:, 0], 0.0, 0.6)
    inside = np.hypot(box[:, 0] - seg, np.hypot(box[:, 1], box[:, 2])) <= 0.05
    body = box[inside][:2000]
    sphere, where = obstacles[0]
    checked = 0
    for k, qk in enumerate(q):
        if abs(d_s[k]) < 5e-3:
            continue
        pts = body @ pin.utils.rotate("z", qk).T
        pc = cam.to_camera(pts)
        near, _ = ray_intervals(sphere, cam.camera_T_world * where, pc / pc[:, 2:])
        hidden = bool(np.any(near <= pc[:, 2]))
        assert hidden == occ_s[k], (qk, d_s[k])
        checked += 1
    assert checked > 60


def test_far_bound_covers_the_arm():
    arm = load_arm()
    bound = arm_depth_bound(arm.model, arm.collision_model, CAM)
    data, gdata = arm.model.createData(), pin.GeometryData(arm.collision_model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for q in rng.uniform(arm.model.lowerPositionLimit, arm.model.upperPositionLimit, (50, 3)):
        pin.updateGeometryPlacements(arm.model, data, arm.collision_model, gdata, q)
        for g, M in zip(arm.collision_model.geometryObjects, gdata.oMg, strict=True):
            pts, _ = covering_points(g.geometry, 1e-3)
            worst = max(worst, CAM.to_camera(pts @ M.rotation.T + M.translation)[:, 2].max())
    assert worst < bound < worst + 3.0


def test_bad_input():
    model, gm = _one_link_robot()
    grid = CGrid([-1.0], [1.0], (4,))
    ok = [(coal.Sphere(0.1), _at([0.4, 0.3, 0.1]))]
    with pytest.raises(InvalidInputError, match="nq"):
        exact_c_obstacle(model, gm, CAM, ok, CGrid([-1, -1], [1, 1], (2, 2)))
    with pytest.raises(InvalidInputError, match="eps"):
        exact_c_obstacle(model, gm, CAM, ok, grid, eps=-0.1)
    with pytest.raises(InvalidInputError, match="Ellipsoid"):
        exact_c_obstacle(model, gm, CAM, [(coal.Ellipsoid(1, 1, 1), _at([0, 0, 0]))], grid)
    with pytest.raises(InvalidInputError, match="Ellipsoid"):
        exact_c_obstacle(
            model, gm, CAM, [(coal.Ellipsoid(1, 1, 1), _at([0, 0, 0]))], grid, shadow=False
        )
    with pytest.raises(InvalidInputError, match="camera plane"):
        exact_c_obstacle(model, gm, CAM, [(coal.Sphere(0.5), _at([0.0, -2.0, 0.5]))], grid)
    occ, dist = exact_c_obstacle(model, gm, CAM, [], grid, return_distance=True)
    assert not occ.any() and np.all(np.isinf(dist))


def _depth_map_c_obstacle(model, gm, cam, obstacles, grid):
    """Eq. 2 with eps = 0 by brute ray casting: the arm's far depth against the rendered O_dm.

    Also returns, per cell, the arm's largest depth (m), for the validation band.
    """
    from cforce import render_depth

    O = render_depth(cam, obstacles).reshape(-1)
    rays = cam.rays().reshape(-1, 3)
    data, gdata = model.createData(), pin.GeometryData(gm)
    occ = np.zeros(grid.n_cells, bool)
    zmax = np.zeros(grid.n_cells)
    for k, q in enumerate(grid.centers):
        pin.updateGeometryPlacements(model, data, gm, gdata, q)
        M = np.full(rays.shape[0], -np.inf)
        for i, g in enumerate(gm.geometryObjects):
            _, far = ray_intervals(g.geometry, cam.camera_T_world * gdata.oMg[i], rays)
            M = np.maximum(M, far)
        occ[k] = np.any(M >= O)
        zmax[k] = M[np.isfinite(M)].max() if np.isfinite(M).any() else 0.0
    return occ.reshape(grid.shape), zmax.reshape(grid.shape)


@settings(max_examples=8, deadline=None)
@given(
    kinds=st.lists(st.sampled_from(["sphere", "capsule", "box"]), min_size=1, max_size=3),
    seed=st.integers(0, 10_000),
)
def test_random_scenes_agree_with_the_ray_cast_depth_map_outside_the_band(kinds, seed):
    """Coal on shadow polytopes vs analytic ray casting (Eq. 2, eps = 0): no miss and no
    false alarm on cells whose exact distance exceeds two pixel footprints at the arm's
    largest depth (pixel centres sample the image, so thin regions fall between them)."""
    arm = load_arm()
    rng = np.random.default_rng(seed)
    cam = PinholeCamera.look_at(
        [0.5 + rng.uniform(-0.3, 0.3), -1.8, 1.1],
        [0.35, 0.0, 0.35],
        width=48,
        height=36,
        fx=45.0,
        fy=45.0,
        cx=23.5,
        cy=17.5,
    )
    obstacles = []
    for kind in kinds:
        centre = rng.uniform([0.25, -0.6, 0.1], [0.7, 0.2, 0.7])
        R = pin.exp3(rng.normal(size=3))
        size = rng.uniform(0.04, 0.12, 3)
        if kind == "sphere":
            shape = coal.Sphere(size[0])
        elif kind == "capsule":
            shape = coal.Capsule(size[0] / 2, 3 * size[1])
        else:
            shape = coal.Box(*(2 * size))
        obstacles.append((shape, _at(centre, R)))
    grid = CGrid(arm.model.lowerPositionLimit, arm.model.upperPositionLimit, (4, 5, 4))
    occ, dist = exact_c_obstacle(
        arm.model, arm.collision_model, cam, obstacles, grid, return_distance=True
    )
    dm, zmax = _depth_map_c_obstacle(arm.model, arm.collision_model, cam, obstacles, grid)
    outside = np.abs(dist) > 2 * cam.pixel_footprint(zmax)
    assert np.array_equal(occ[outside], dm[outside])


def test_default_scene_agrees_with_the_ray_cast_depth_map():
    """The same check on the shipped scene (160 x 120 camera, human arm, box), 6^3 cells."""
    from cforce import load_scene

    arm = load_arm()
    scene = load_scene("default")
    grid = CGrid(arm.model.lowerPositionLimit, arm.model.upperPositionLimit, (6, 6, 6))
    obstacles = scene.primitives()
    occ, dist = exact_c_obstacle(
        arm.model, arm.collision_model, scene.camera, obstacles, grid, return_distance=True
    )
    dm, zmax = _depth_map_c_obstacle(arm.model, arm.collision_model, scene.camera, obstacles, grid)
    outside = np.abs(dist) > 2 * scene.camera.pixel_footprint(zmax)
    assert np.array_equal(occ[outside], dm[outside])
    assert outside.mean() > 0.8
    assert occ[outside].sum() > 5 and (~occ[outside]).sum() > 100
