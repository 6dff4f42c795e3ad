"""The mesh rasteriser against exact per-pixel clipping, ray sampling and the primitives."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce import CGrid, ManipulatorDepthAtlas, PinholeCamera
from cforce.geometry.armdepth import ArmDepth
from cforce.geometry.mesh import is_mesh, mesh_triangles, rasterise_triangles
from cforce.testing.mesh import rasterise_triangles_naive

W, H = 12, 9
K = (10.0, 11.0, 5.3, 3.9)
# Relative float tolerance between the bound and the exact depths: both are
# the same plane depths computed in a different order (a few ulps of 1 m).
REL = 1e-9


def random_triangles(seed: int, n: int, size: float) -> np.ndarray:
    """``n`` random triangles (camera frame, m) in front of a W x H camera, about ``size`` wide."""
    rng = np.random.default_rng(seed)
    centre = np.column_stack(
        [rng.uniform(-0.6, 0.6, n), rng.uniform(-0.45, 0.45, n), rng.uniform(0.8, 1.6, n)]
    )
    return centre[:, None, :] + rng.normal(0.0, size, (n, 3, 3))


def dense(pix, near, far):
    near_img = np.full(W * H, np.inf)
    far_img = np.full(W * H, -np.inf)
    near_img[pix], far_img[pix] = near, far
    return near_img.reshape(H, W), far_img.reshape(H, W)


@pytest.mark.parametrize(("seed", "size"), [(0, 0.02), (1, 0.15), (2, 0.4)])
def test_rasteriser_bounds_the_exact_depth_over_each_pixel(seed: int, size: float) -> None:
    tri = random_triangles(seed, 12, size)
    near, far = dense(*rasterise_triangles(tri, W, H, K))
    exact_near, exact_far = rasterise_triangles_naive(tri, W, H, K)
    # The same pixels are covered (random triangles touch no pixel edge exactly).
    np.testing.assert_array_equal(np.isfinite(far), np.isfinite(exact_far))
    on = np.isfinite(exact_far)
    assert on.any()
    assert np.all(far[on] >= exact_far[on] * (1 - REL))
    assert np.all(near[on] <= exact_near[on] * (1 + REL))
    # Never looser than the triangles' own depth range.
    assert far[on].max() <= tri[:, :, 2].max() * (1 + REL)


def test_rasteriser_is_exact_on_pixels_inside_one_plane() -> None:
    # One large triangle, tilted in depth, covering the whole image: on pixels
    # whose square lies inside it the bound is the plane's exact range.
    tri = np.array([[[-3.0, -3.0, 1.0], [3.0, -3.0, 1.6], [0.0, 3.0, 1.3]]])
    near, far = dense(*rasterise_triangles(tri, W, H, K))
    exact_near, exact_far = rasterise_triangles_naive(tri, W, H, K)
    np.testing.assert_allclose(far, exact_far, rtol=REL)
    np.testing.assert_allclose(near, exact_near, rtol=REL)


def test_every_ray_through_a_pixel_meets_the_triangles_within_its_bounds() -> None:
    """Moller-Trumbore on a 7 x 7 lattice of rays inside every pixel."""
    tri = random_triangles(3, 10, 0.2)
    near, far = dense(*rasterise_triangles(tri, W, H, K))
    fx, fy, cx, cy = K
    offsets = np.linspace(-0.5, 0.5, 7)
    cols, rows, du, dv = np.meshgrid(np.arange(W), np.arange(H), offsets, offsets, indexing="ij")
    d = np.stack(
        [((cols + du - cx) / fx).ravel(), ((rows + dv - cy) / fy).ravel(), np.ones(cols.size)], 1
    )
    pixel_row, pixel_col = rows.ravel(), cols.ravel()
    n_hits = 0
    for a, b, c in tri:  # Moller-Trumbore, the ray origin being the camera centre
        e1, e2 = b - a, c - a
        p = np.cross(d, e2)
        det = p @ e1
        x = (p @ -a) / det
        qv = np.cross(-a, e1)
        y = (d @ qv) / det
        z = (e2 @ qv) / det
        hit = (np.abs(det) > 1e-14) & (x >= 0) & (y >= 0) & (x + y <= 1)
        n_hits += int(hit.sum())
        lo, hi = near[pixel_row[hit], pixel_col[hit]], far[pixel_row[hit], pixel_col[hit]]
        assert np.all(lo * (1 - REL) <= z[hit]) and np.all(z[hit] <= hi * (1 + REL))
    assert n_hits > 100


def test_degenerate_triangles_cover_their_segment_only() -> None:
    # Edge-on (the plane contains the camera centre): its image is the segment
    # from (5.3, 3.9) to (11.3, 8.85) px, whose bounding box holds 7 x 5 = 35 pixels.
    edge_on = np.array([[[0.0, 0.0, 1.0], [0.6, 0.45, 1.0], [1.2, 0.9, 2.0]]])
    pix, near, far = rasterise_triangles(edge_on, W, H, K)
    col, row = pix % W, pix // W
    # A pixel square meets the line when its centre is within (|n_u| + |n_v|) / 2
    # of it (n the unit normal): every covered pixel does, and every such pixel
    # of the box is covered.
    d = np.array([6.0, 4.95]) / np.hypot(6.0, 4.95)
    n = np.array([-d[1], d[0]])
    cols, rows = np.meshgrid(np.arange(5, 12), np.arange(4, 9))
    offset = (cols - 5.3) * n[0] + (rows - 3.9) * n[1]
    expected = np.abs(offset) <= 0.5 * (abs(n[0]) + abs(n[1]))
    assert set(zip(col.tolist(), row.tolist(), strict=True)) == set(
        zip(cols[expected].tolist(), rows[expected].tolist(), strict=True)
    )
    assert pix.size < 20  # not the box
    assert np.all(near >= 1.0 * (1 - REL)) and np.all(far <= 2.0 * (1 + REL))


def test_triangle_through_the_camera_plane_covers_the_image() -> None:
    tri = np.array([[[0.0, 0.0, -0.5], [0.1, 0.0, 1.0], [0.0, 0.1, 1.2]]])
    pix, near, far = rasterise_triangles(tri, W, H, K)
    assert pix.size == W * H and np.all(near == 0.0) and np.all(far == 1.2)


def box_mesh(half: np.ndarray) -> coal.BVHModelOBBRSS:
    """The 12 triangles of a box of half sides ``half`` (m) as a Coal mesh."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    faces = [
        (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
        (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
    ]  # fmt: skip
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(faces), len(corners))
    for a, b, c in faces:
        mesh.addTriangle(corners[a], corners[b], corners[c])
    mesh.endModel()
    return mesh


def one_joint_arm(shape: coal.ShapeBase) -> tuple[pin.Model, pin.GeometryModel]:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j")
    model.lowerPositionLimit[:] = -np.pi
    model.upperPositionLimit[:] = np.pi
    geometry = pin.GeometryModel()
    placement = pin.SE3(pin.utils.rpyToMatrix(0.3, -0.2, 0.1), np.array([0.4, 0.0, 0.0]))
    geometry.addGeometryObject(pin.GeometryObject("link", joint, placement, shape))
    return model, geometry


def test_a_box_as_mesh_contains_the_box_and_exceeds_it_by_under_a_pixel() -> None:
    half = np.array([0.15, 0.08, 0.05])
    cam = PinholeCamera.look_at(
        [1.2, -1.0, 0.8], [0.2, 0.0, 0.0], width=64, height=48, fx=60.0, fy=60.0, cx=31.5, cy=23.5
    )
    mesh_arm = ArmDepth(*one_joint_arm(box_mesh(half)), cam)
    box_arm = ArmDepth(*one_joint_arm(coal.Box(*(2 * half))), cam)
    assert is_mesh(mesh_arm.shapes[0]) and mesh_triangles(mesh_arm.shapes[0]).shape == (12, 3, 3)
    for q in (-2.0, 0.0, 0.7):
        m_near, m_far = mesh_arm.intervals([q])
        b_near, b_far = box_arm.intervals([q])
        on = np.isfinite(b_far)
        assert on.any()
        assert np.all(np.isfinite(m_far[on]))
        # Rounding direction: the mesh's bounds hold the box's exact centre-ray depths.
        assert np.all(m_far[on] >= b_far[on] - 1e-12) and np.all(m_near[on] <= b_near[on] + 1e-12)
        # Extra pixels only on the silhouette: each touches a pixel of the box.
        extra = np.isfinite(m_far) & ~on
        grown = on.copy()
        grown[1:] |= on[:-1]
        grown[:-1] |= on[1:]
        grown[:, 1:] |= grown[:, :-1].copy()
        grown[:, :-1] |= grown[:, 1:].copy()
        assert not np.any(extra & ~grown)


def test_atlas_of_a_mesh_arm_builds_and_is_keyed_by_its_triangles(tmp_path) -> None:
    cam = PinholeCamera.look_at(
        [1.2, -1.0, 0.8], [0.2, 0.0, 0.0], width=32, height=24, fx=30.0, fy=30.0, cx=15.5, cy=11.5
    )
    grid = CGrid([-np.pi], [np.pi], (8,))
    small = ManipulatorDepthAtlas.build(
        *one_joint_arm(box_mesh(np.array([0.1, 0.05, 0.05]))), cam, grid, cache_dir=tmp_path
    )
    large = ManipulatorDepthAtlas.build(
        *one_joint_arm(box_mesh(np.array([0.2, 0.05, 0.05]))), cam, grid, cache_dir=tmp_path
    )
    assert small.key != large.key
    assert large.n_entries > small.n_entries > 0
