"""The repulsive C-forces of Section III against exact and obvious references."""

import numpy as np
import pytest

from cforce import CGrid, COGCForce, InvalidInputError, MDCForce, PDCForce, StaticCForce
from cforce.forces import InverseDistance, inverse_distance
from cforce.forces.cog import cluster_centroids
from cforce.forces.pd import MIN_FRAME_INTERVAL
from cforce.testing.forces import (
    centroids_loop,
    cog_force_loop,
    label_bfs,
    md_force_loop,
    occupied_centres,
    pd_force_loop,
    static_force_loop,
)

EPS = np.finfo(float).eps


def ellipsoid(grid, center, axes):
    c = grid.centers
    return ((((c - center) / axes) ** 2).sum(axis=1) <= 1.0).reshape(grid.shape)


@pytest.fixture
def grid2():
    return CGrid([-2.0, -2.0], [2.0, 2.0], (80, 80))


@pytest.fixture
def grid3():
    return CGrid([-np.pi] * 3, [np.pi] * 3, (32, 32, 32))


def single_cell(grid, index):
    occ = np.zeros(grid.shape, dtype=bool)
    occ[index] = True
    return occ, grid.center(index)


def test_points_away_from_a_cell_and_shrinks_with_distance(grid2):
    occ, c = single_cell(grid2, (40, 40))
    f = StaticCForce(grid2, K_S=0.5, radius=0.8)
    f.observe(occ, 0.0)
    u = np.array([0.6, 0.8])
    norms = []
    for r in [0.05, 0.1, 0.2, 0.4, 0.7]:
        F = f.force(c + r * u)
        # Exactly the default law K_S (1/r - 1/radius) along U = (q - C)/|q - C|.
        assert F == pytest.approx(0.5 * (1 / r - 1 / 0.8) * u, rel=1e-12)
        norms.append(np.linalg.norm(F))
    assert np.all(np.diff(norms) < 0)


def test_points_away_from_a_blob(grid2):
    occ = ellipsoid(grid2, [0.2, -0.1], [0.5, 0.3])
    f = StaticCForce(grid2, K_S=0.01, radius=0.6)
    f.observe(occ, 0.0)
    centres = occupied_centres(occ, grid2)
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(-1.5, 1.5, 2)
        F = f.force(q)
        near = centres[np.linalg.norm(centres - q, axis=1) <= 0.6]
        if len(near) == 0:
            assert np.all(F == 0)
        else:
            # Every cell pushes along q - C_i, so F has a positive component along each.
            assert np.all((q - near) @ F > 0) or np.linalg.norm(F) < 1e-12


def test_zero_when_nothing_is_near(grid2, grid3):
    f = StaticCForce(grid2, K_S=1.0, radius=0.3)
    f.observe(np.zeros(grid2.shape, dtype=bool), 0.0)
    assert np.all(f.force([0.1, 0.2]) == 0)
    occ, c = single_cell(grid2, (10, 10))
    f.observe(occ, 1.0)
    assert np.all(f.force(c + [0.31, 0.0]) == 0)
    assert np.all(f.force([50.0, -80.0]) == 0)  # far outside the grid
    assert np.all(f.force([1e300, -1e300]) == 0)  # no integer overflow
    assert np.linalg.norm(f.force(c + [0.2, 0.0])) > 0
    g = StaticCForce(grid3, K_S=1.0, radius=0.5)
    g.observe(ellipsoid(grid3, [0, 0, 0], [1, 1, 1]), 0.0)
    assert np.all(g.force([2.5, 2.5, 2.5]) == 0)


def test_finite_inside_and_on_a_cell(grid2, grid3):
    occ = ellipsoid(grid2, [0.0, 0.0], [0.6, 0.4])
    f = StaticCForce(grid2, K_S=0.02, radius=0.5)
    f.observe(occ, 0.0)
    for q in [[0.0, 0.0], grid2.center((40, 40)), [0.3, 0.1], grid2.center((45, 41)) + 1e-14]:
        assert np.all(np.isfinite(f.force(q)))
    # A lone cell exactly at q has no direction and contributes nothing; just off it the
    # distance is floored at min_distance (half a cell), so the force is bounded.
    lone, c = single_cell(grid2, (20, 20))
    f.observe(lone, 1.0)
    assert np.all(f.force(c) == 0)
    F = f.force(c + [1e-9, 0.0])
    assert F == pytest.approx([0.02 * (1 / f.min_distance - 1 / 0.5), 0.0], rel=1e-12)
    g = PDCForce(grid3, K_S=1.0, K=0.1, radius=0.6)
    g.observe(ellipsoid(grid3, [0, 0, 0], [1, 1, 1]), 0.0)
    assert np.all(np.isfinite(g.force([0.05, 0.0, -0.02])))


@pytest.mark.parametrize("law", ["default", "plain", "custom"])
def test_fast_path_matches_a_loop_over_all_cells(grid2, grid3, law):
    rng = np.random.default_rng(7)
    for grid, radius in [(grid2, 0.37), (grid3, 0.9)]:
        n = grid.ndim
        occ = ellipsoid(grid, rng.uniform(-0.3, 0.3, n), rng.uniform(0.5, 1.2, n))
        occ |= rng.random(grid.shape) < 0.02  # scattered cells, some on the grid's border
        magnitude = {
            "default": None,
            "plain": inverse_distance,
            "custom": lambda r: np.exp(-3 * r),
        }[law]
        f = StaticCForce(grid, K_S=0.3, radius=radius, magnitude=magnitude)
        f.observe(occ, 0.0)
        centres = occupied_centres(occ, grid)
        points = rng.uniform(grid.lower - 0.5, grid.upper + 0.5, (40, n))
        points[:5] = centres[rng.integers(len(centres), size=5)] + 1e-3  # on cells
        for q in points:
            ref = static_force_loop(centres, q, 0.3, radius, f.magnitude, f.min_distance)
            np.testing.assert_allclose(
                f.force(q), ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max())
            )


def test_potential_gradient_by_central_differences(grid2):
    occ = ellipsoid(grid2, [0.0, 0.0], [0.6, 0.4])
    f = StaticCForce(grid2, K_S=0.02, radius=0.5)
    f.observe(occ, 0.0)
    centres = occupied_centres(occ, grid2)
    h = EPS ** (1 / 3)
    rng = np.random.default_rng(3)
    checked = 0
    for q in rng.uniform(-1.0, 1.0, (60, 2)):
        r = np.linalg.norm(centres - q, axis=1)
        near = r[r <= 0.5]
        if near.size == 0 or near.min() < 0.05 or np.any(np.abs(near - 0.5) < 4 * h):
            continue  # keep the stencil off the floor and off the cut-off (kinks of Phi)
        grad = np.array(
            [(f.potential(q + h * e) - f.potential(q - h * e)) / (2 * h) for e in np.eye(2)]
        )
        # Central differences err by h^2/6 |Phi'''| + eps |Phi| / h. For phi(r) = ln(R/r) - (R-r)/R,
        # |d^3 phi/dr^3| <= 2/r^3 and the curvature of U adds at most 6/r^3 per cell.
        third = 0.02 * np.sum(8.0 / near**3)
        tol = h**2 / 6 * third + 4 * EPS * (abs(f.potential(q)) + 1) / h
        np.testing.assert_allclose(-grad, f.force(q), rtol=0, atol=tol)
        checked += 1
    assert checked > 20


def test_potential_needs_a_law_with_one(grid2):
    f = StaticCForce(grid2, K_S=1.0, radius=0.5, magnitude=inverse_distance)
    f.observe(np.zeros(grid2.shape, dtype=bool), 0.0)
    with pytest.raises(InvalidInputError, match="potential"):
        f.potential([0.0, 0.0])
    assert InverseDistance(0.5).potential(np.array([0.5]))[0] == 0.0


def test_pd_equals_static_once_frames_repeat(grid2):
    occ = ellipsoid(grid2, [0.1, 0.0], [0.5, 0.3])
    pd = PDCForce(grid2, K_S=0.02, K=0.4, radius=0.5)
    st = StaticCForce(grid2, K_S=0.02, radius=0.5)
    for t in [0.0, 0.1, 0.2]:
        pd.observe(occ, t)
        st.observe(occ, t)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1, 1, (30, 2)):
        np.testing.assert_array_equal(pd.force(q, rng.normal(size=2)), st.force(q))
        assert np.all(pd.derivative(q) == 0)


def test_pd_is_static_plus_derivative_of_two_frames(grid2):
    a = ellipsoid(grid2, [0.1, 0.0], [0.5, 0.3])
    b = ellipsoid(grid2, [0.0, -0.05], [0.5, 0.3])
    pd = PDCForce(grid2, K_S=0.02, K=0.4, radius=0.5)
    pd.observe(a, 0.0)
    pd.observe(b, 0.25)
    ca, cb = occupied_centres(a, grid2), occupied_centres(b, grid2)
    for q in np.random.default_rng(2).uniform(-1, 1, (30, 2)):
        ref = pd_force_loop(ca, cb, 0.25, q, 0.02, 0.4, 0.5, pd.magnitude, pd.min_distance)
        np.testing.assert_allclose(pd.force(q), ref, rtol=0, atol=1e-12 * max(1, np.abs(ref).max()))


def test_md_matches_a_loop_reference_and_repels_an_approach(grid2):
    a = ellipsoid(grid2, [0.6, 0.0], [0.4, 0.3])
    b = ellipsoid(grid2, [0.45, 0.0], [0.4, 0.3])  # moved toward the origin by 0.15 rad
    md = MDCForce(grid2, K_S=0.02, K=1.5, radius=0.5)
    md.observe(a, 0.0)
    md.observe(b, 0.1)
    rng = np.random.default_rng(5)
    for q in rng.uniform(-0.5, 1.2, (40, 2)):
        qd = rng.normal(size=2)
        ref = md_force_loop(
            occupied_centres(a, grid2),
            occupied_centres(b, grid2),
            0.1,
            q,
            qd,
            0.02,
            1.5,
            0.5,
            md.magnitude,
            md.min_distance,
        )
        np.testing.assert_allclose(
            md.force(q, qd), ref, rtol=0, atol=1e-12 * max(1, np.abs(ref).max())
        )
    q = np.array([-0.1, 0.0])
    extra = md.force(q) - md.static_force(q)
    assert extra[0] < 0 and np.linalg.norm(extra) > 0.1  # pushed away from the approaching cells
    recede = MDCForce(grid2, K_S=0.02, K=1.5, radius=0.5)
    recede.observe(b, 0.0)
    recede.observe(a, 0.1)
    np.testing.assert_allclose(
        recede.force(q), recede.static_force(q), rtol=1e-14, atol=1e-15
    )  # approach_only


def test_cluster_labels_and_centroids_match_a_flood_fill(grid3):
    rng = np.random.default_rng(4)
    occ = ellipsoid(grid3, [1.0, 0, 0], [0.8, 0.6, 0.5]) | ellipsoid(
        grid3, [-1.5, 1, 0], [0.5, 0.5, 0.9]
    )
    occ |= rng.random(grid3.shape) < 0.01
    f = COGCForce(grid3, K_S=1, K=1, radius=0.5)
    labels, cogs, sizes = cluster_centroids(occ, grid3, f._structure)
    ref_labels, n = label_bfs(occ)
    assert labels.max() == n
    # Same partition (labels may be numbered differently): a one-to-one label map.
    pairs = set(zip(labels[occ].tolist(), ref_labels[occ].tolist(), strict=True))
    assert len(pairs) == n
    ref_cogs = centroids_loop(ref_labels, n, grid3)
    order = {a: b for a, b in pairs}
    for k in range(n):
        np.testing.assert_allclose(cogs[k], ref_cogs[order[k + 1] - 1], rtol=0, atol=1e-12)
    assert sizes.sum() == occ.sum()


def test_cluster_velocity_recovers_a_translation(grid2):
    f = COGCForce(grid2, K_S=0.01, K=1.0, radius=0.5)
    v = np.array([2.1, -0.93])  # rad/s: 4.2 and 1.86 cells per 0.1 s frame, not whole cells
    dt = 0.1
    for k in range(6):
        f.observe(ellipsoid(grid2, np.array([-1.0, 0.8]) + v * k * dt, [0.5, 0.35]), k * dt)
        if k < 2:  # consistent_frames = 2: the gate opens on the second displacement
            assert np.all(f.cluster_velocities == 0)
        else:
            (V,) = f.cluster_velocities
            # The centre of a rasterised ellipse of ~220 cells is off its true centre by up
            # to ~0.06 cell, so one frame's Delta B errs by up to ~0.12 cell: under 3 % of
            # this 4.6-cell step (a sub-cell step per frame would be read much more loosely).
            assert np.linalg.norm(V - v) / np.linalg.norm(v) < 0.03
    assert len(f.tracks) == 1 and f.tracks[0].id == 0


def test_jitter_gate_holds_for_a_noisy_static_obstacle(grid2):
    from scipy import ndimage

    rng = np.random.default_rng(11)
    base = ellipsoid(grid2, [0.0, 0.0], [0.5, 0.35])
    boundary = ndimage.binary_dilation(base) & ~ndimage.binary_erosion(base)
    gated = COGCForce(grid2, K_S=0.01, K=2.0, radius=0.6)
    ungated = COGCForce(grid2, K_S=0.01, K=2.0, radius=0.6, jitter=0.0, consistent_frames=1)
    st = StaticCForce(grid2, K_S=0.01, radius=0.6)
    q = np.array([0.75, 0.1])
    moved = 0
    for k in range(60):
        frame = base ^ (boundary & (rng.random(grid2.shape) < 0.3))
        for f in (gated, ungated, st):
            f.observe(frame, 0.1 * k)
        assert np.all(gated.cluster_velocities == 0)
        np.testing.assert_array_equal(gated.force(q), st.force(q))
        moved += bool(np.any(ungated.cluster_velocities != 0))
    assert moved > 30  # without the gate, the jitter does read as motion


def test_cog_force_matches_a_loop_reference(grid3):
    f = COGCForce(grid3, K_S=0.5, K=1.5, radius=0.8)
    rng = np.random.default_rng(8)
    for k in range(4):
        occ = ellipsoid(grid3, [-1.0 + 0.5 * k, 0.2, 0.0], [0.9, 0.7, 0.6])
        occ |= ellipsoid(grid3, [2.0, -1.2 + 0.4 * k, 1.8], [0.5, 0.5, 0.5])  # apart from the first
        f.observe(occ, 0.1 * k)
    assert np.count_nonzero(np.linalg.norm(f.cluster_velocities, axis=1)) == 2
    flat = np.flatnonzero(occ.reshape(-1))
    labels = f._labels.reshape(f._padded_shape)[f._inner].reshape(-1)[flat]
    for q in rng.uniform(-2.5, 2.5, (30, 3)):
        qd = rng.normal(size=3)
        ref = cog_force_loop(
            grid3.centers[flat],
            labels,
            f.cluster_cogs,
            f.cluster_velocities,
            q,
            qd,
            0.5,
            1.5,
            0.8,
            f.magnitude,
            f.min_distance,
        )
        np.testing.assert_allclose(
            f.force(q, qd), ref, rtol=0, atol=1e-12 * max(1, np.abs(ref).max())
        )


def test_cog_force_pushes_away_from_an_approaching_cluster(grid2):
    f = COGCForce(grid2, K_S=0.01, K=2.0, radius=0.6)
    for k in range(3):
        f.observe(ellipsoid(grid2, [0.9 - 0.1 * k, 0.0], [0.3, 0.3]), 0.1 * k)
    q = np.array([0.0, 0.0])
    extra = f.force(q) - f.static_force(q)
    # V = (-1, 0) rad/s toward q; I = (q - B)/|q - B| = (-1, 0): |V_REL| = 1, extra = K * 1 * I.
    np.testing.assert_allclose(extra, [-2.0, 0.0], atol=0.05)
    # Moving toward the cluster adds the arm's share (Eq. 4); moving away cancels it.
    assert f.force(q, [0.5, 0.0])[0] < f.force(q)[0]
    np.testing.assert_allclose(f.force(q, [-1.2, 0.0]), f.static_force(q), atol=1e-12)


def test_bad_inputs(grid2):
    f = MDCForce(grid2, K_S=0.1, K=1.0, radius=0.5)
    with pytest.raises(InvalidInputError, match="before the first observe"):
        f.force([0, 0])
    with pytest.raises(InvalidInputError, match=r"\(10, 10\).*\(80, 80\)"):
        f.observe(np.zeros((10, 10), dtype=bool), 0.0)
    with pytest.raises(InvalidInputError, match="boolean"):
        f.observe(np.zeros(grid2.shape), 0.0)
    f.observe(np.zeros(grid2.shape, dtype=bool), 1.0)
    with pytest.raises(InvalidInputError, match="time order"):
        f.observe(np.zeros(grid2.shape, dtype=bool), 1.0)
    with pytest.raises(InvalidInputError, match="finite"):
        f.force([np.nan, 0.0])
    with pytest.raises(InvalidInputError, match="qdot"):
        f.force([0.0, 0.0], [np.inf, 0.0])
    with pytest.raises(InvalidInputError, match="3 values"):
        f.force([0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match="before the last frame"):
        f.force([0.0, 0.0], None, 0.5)
    with pytest.raises(InvalidInputError, match="number"):
        f.force([0.0, 0.0], None, "soon")
    for kwargs, word in [
        ({"K_S": -1.0, "K": 1.0, "radius": 0.5}, "K_S"),
        ({"K_S": 1.0, "K": -1.0, "radius": 0.5}, "K"),
        ({"K_S": 1.0, "K": 1.0, "radius": -0.5}, "radius"),
        ({"K_S": 1.0, "K": 1.0, "radius": 0.0}, "radius"),
        ({"K_S": np.nan, "K": 1.0, "radius": 0.5}, "K_S"),
        ({"K_S": 1.0, "K": 1.0, "radius": 0.5, "min_distance": 0.6}, "min_distance"),
        ({"K_S": 1.0, "K": 1.0, "radius": 0.5, "magnitude": 3.0}, "callable"),
    ]:
        with pytest.raises(InvalidInputError, match=word):
            MDCForce(grid2, **kwargs)
    with pytest.raises(InvalidInputError, match="consistent_frames"):
        COGCForce(grid2, K_S=1, K=1, radius=0.5, consistent_frames=0)
    with pytest.raises(InvalidInputError, match="CGrid"):
        StaticCForce("grid", K_S=1, radius=0.5)


@pytest.mark.parametrize("dt", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.05, 0.2])
def test_pd_force_is_bounded_for_any_frame_interval(grid2, dt):
    """Frames 1 us to 0.2 s apart: the derivative divides by max(dt, min_interval), so the
    force never exceeds ``(1 + K / min_interval) |F_RS(t)| + (K / min_interval) |F_RS(t - dt)|``
    and, at or above ``min_interval``, is the paper's law exactly (the loop reference)."""
    a = ellipsoid(grid2, [0.1, 0.0], [0.5, 0.3])
    b = ellipsoid(grid2, [0.0, -0.05], [0.5, 0.3])
    K, min_interval = 0.4, MIN_FRAME_INTERVAL
    pd = PDCForce(grid2, K_S=0.02, K=K, radius=0.5)
    assert pd.min_interval == min_interval
    st_a, st_b = (
        StaticCForce(grid2, K_S=0.02, radius=0.5),
        StaticCForce(grid2, K_S=0.02, radius=0.5),
    )
    pd.observe(a, 1.0)
    pd.observe(b, 1.0 + dt)
    st_a.observe(a, 0.0)
    st_b.observe(b, 0.0)
    ca, cb = occupied_centres(a, grid2), occupied_centres(b, grid2)
    c = K / min_interval
    for q in np.random.default_rng(3).uniform(-1, 1, (30, 2)):
        F = pd.force(q)
        now, before = np.linalg.norm(st_b.force(q)), np.linalg.norm(st_a.force(q))
        # one rounding per term of the weighted sum: 1e-12 relative
        assert np.linalg.norm(F) <= ((1 + c) * now + c * before) * (1 + 1e-12) + 1e-15
        ref = pd_force_loop(
            ca, cb, dt, q, 0.02, K, 0.5, pd.magnitude, pd.min_distance, min_interval
        )
        np.testing.assert_allclose(F, ref, rtol=0, atol=1e-12 * max(1, np.abs(ref).max()))


def test_pd_min_interval_is_checked(grid2):
    for bad in (0.0, -0.01, np.nan, True):
        with pytest.raises(InvalidInputError, match="min_interval"):
            PDCForce(grid2, K_S=0.02, K=0.4, radius=0.5, min_interval=bad)


def test_gains_refuse_booleans_and_radii_past_the_size_limit(grid2):
    with pytest.raises(InvalidInputError, match="K_S"):
        StaticCForce(grid2, K_S=True, radius=0.5)
    with pytest.raises(InvalidInputError, match=r"radius = 1e\+09 rad reaches .* the limit 1e\+08"):
        StaticCForce(grid2, K_S=0.02, radius=1e9)


@pytest.mark.parametrize("cls", [StaticCForce, MDCForce, PDCForce, COGCForce])
def test_remembered_neighbourhoods_give_the_same_forces_bit_for_bit(grid3, cls):
    """The gather remembered per frame and base cell against a gather at every call.

    A walk of small steps (many calls per cell, as at control rate between two
    frames) over moving obstacles: every force equal, bit for bit (the same
    operations on the same numbers), and the memory used.
    """
    rng = np.random.default_rng(11)
    gains = {} if cls is StaticCForce else {"K": 0.5}
    forces = [cls(grid3, K_S=0.4, radius=0.9, **gains) for _ in range(2)]
    forces[1].remember_neighbours = False
    q, qdot, hits = np.array([0.1, -0.2, 0.3]), np.array([0.3, -0.1, 0.2]), 0
    for frame in range(6):
        occ = ellipsoid(grid3, [0.6 + 0.1 * frame, 0.0, 0.4], [0.5, 0.7, 0.4])
        for f in forces:
            f.observe(occ, 0.03 * frame)
        for k in range(60):
            q = q + rng.normal(scale=0.01, size=3)
            t = 0.03 * frame + 1e-4 * k
            got, want = (f.force(q, qdot, t) for f in forces)
            assert np.array_equal(got, want), (frame, k)
            hits += len(forces[0]._gathered) > 0
    assert np.any(forces[0].force(q, qdot) != 0)  # the obstacles were in reach
    assert hits > 0 and not forces[1]._gathered


def test_a_frame_that_may_change_is_gathered_anew(grid3):
    """Only read-only frames are remembered: a caller's writeable array is read every time."""
    force = StaticCForce(grid3, K_S=1.0, radius=0.9)
    occ, centre = single_cell(grid3, (16, 16, 16))
    force.observe(occ, 0.0)
    frame = force.pad(single_cell(grid3, (16, 16, 17))[0])
    q = centre + 0.01
    before = force.neighbours(q, frame)
    frame[:] = False
    assert before.dist.size == 1 and force.neighbours(q, frame).dist.size == 0
