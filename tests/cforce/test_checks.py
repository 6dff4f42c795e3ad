"""The shared argument checks: numbers, sizes and depth images, each refusal naming the value.

Integer depth images (uint16 millimetres, 0 = no return, as depth cameras give
them) are refused without a scale and, with ``depth_scale``, give exactly the
C-obstacle of the same image in metres, at every entry point that takes an image.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cforce.checks import as_depth_metres, at_most, finite_number, nonnegative, positive
from cforce.cobstacle.depth_map import c_obstacle, depth_clearance
from cforce.cobstacle.fusion import fused_c_obstacle
from cforce.cobstacle.local import local_cells
from cforce.errors import InvalidInputError, ModelError
from cforce.geometry.camera import PinholeCamera
from cforce.geometry.render import render_depth
from cforce.grid import CGrid
from cforce.resources import models_dir
from cforce.scene.scene_file import load_scene
from cforce.scene.self_filtering import self_filter
from cforce.scene.sensor import DepthSensor
from cforce.testing.cobstacle import c_obstacle_naive

PROPERTY = settings(max_examples=60, deadline=None, derandomize=True)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, True, False, "1", None, [1.0]])
def test_finite_number_refuses_and_names(bad):
    with pytest.raises(InvalidInputError, match="gain") as info:
        finite_number("gain", bad)
    assert info.value.name == "gain"


@pytest.mark.parametrize("check", [positive, nonnegative])
def test_sign_checks_refuse_negatives(check):
    with pytest.raises(InvalidInputError, match="-5"):
        check("sigma", -5)


def test_positive_allows_inf_only_when_asked():
    assert positive("T", math.inf, allow_inf=True) == math.inf
    with pytest.raises(InvalidInputError, match="inf"):
        positive("T", math.inf)
    with pytest.raises(InvalidInputError, match="0"):
        positive("T", 0.0)


def test_at_most_names_value_and_limit():
    with pytest.raises(InvalidInputError, match=r"N = 1e\+06 exceeds the limit 100000"):
        at_most("N", 10**6, 10**5)
    assert at_most("N", 10, 10) == 10


@PROPERTY
@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(10**9), 10**9))
def test_property_positive_accepts_exactly_the_positive_finite(x):
    """Any real: accepted iff finite and > 0, and then returned unchanged as a float."""
    ok = math.isfinite(float(x)) and x > 0
    if ok:
        assert positive("x", x) == float(x)
    else:
        with pytest.raises(InvalidInputError, match="x"):
            positive("x", x)


@PROPERTY
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=6, max_size=6))
def test_property_depth_image_refused_iff_negative(values):
    """Any float image: refused iff a depth is negative, the first such pixel named."""
    image = np.array(values).reshape(2, 3)
    if np.any(image < 0):
        k = int(np.argmax(image < 0))
        with pytest.raises(InvalidInputError, match=f"row {k // 3}, col {k % 3}"):
            as_depth_metres(image)
    else:
        np.testing.assert_array_equal(as_depth_metres(image), image.reshape(-1))


def test_integer_image_needs_a_scale():
    with pytest.raises(InvalidInputError, match="depth_scale.*0.001 for millimetres"):
        as_depth_metres(np.zeros((2, 3), dtype=np.uint16))
    for bad in (0.0, -0.001, math.nan, True):
        with pytest.raises(InvalidInputError, match="depth_scale"):
            as_depth_metres(np.zeros((2, 3), dtype=np.uint16), depth_scale=bad)
    with pytest.raises(InvalidInputError, match="dtype bool"):
        as_depth_metres(np.zeros((2, 3), dtype=bool))


@pytest.fixture(scope="module")
def images(default_scene, small_camera):
    """The default scene seen by the small camera as a uint16 millimetre image, 0 = no return.

    Pixels that see nothing and a regular pattern of dropouts read 0, as a depth
    camera reports them.
    """
    clean = render_depth(small_camera, default_scene.obstacles)
    mm = np.where(np.isfinite(clean), np.round(clean * 1000.0), 0).astype(np.uint16)
    mm[::7, ::5] = 0
    return mm


def test_uint16_millimetres_agree_with_metres(small_atlas, images):
    """0 in a millimetre image is no return: the same C-obstacle as NaN in a metre image."""
    mm = images
    metres = mm * 0.001
    metres[mm == 0] = np.nan
    expected = c_obstacle(small_atlas, metres, eps=0.01)
    assert expected.any()
    got = c_obstacle(small_atlas, mm, eps=0.01, depth_scale=0.001)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(
        c_obstacle_naive(small_atlas, mm, 0.01, depth_scale=0.001), expected
    )
    np.testing.assert_array_equal(
        depth_clearance(small_atlas, mm, depth_scale=0.001), depth_clearance(small_atlas, metres)
    )
    np.testing.assert_array_equal(
        fused_c_obstacle([(small_atlas, mm)], 0.01, depth_scale=0.001), expected
    )
    q = small_atlas.grid.center((2, 1, 3))
    local = local_cells(small_atlas, mm, q, radius=1.0, eps=0.01, depth_scale=0.001)
    for idx in local.indices:
        assert expected[tuple(idx)]


@pytest.mark.parametrize(
    "call",
    [
        lambda atlas, mm: c_obstacle(atlas, mm),
        lambda atlas, mm: depth_clearance(atlas, mm),
        lambda atlas, mm: c_obstacle_naive(atlas, mm),
        lambda atlas, mm: fused_c_obstacle([(atlas, mm)]),
        lambda atlas, mm: local_cells(atlas, mm, atlas.grid.center((0, 0, 0)), radius=0.5),
        lambda atlas, mm: self_filter(atlas, mm, atlas.grid.center((0, 0, 0))),
        lambda atlas, mm: DepthSensor().measure(mm),
    ],
    ids=["c_obstacle", "clearance", "naive", "fused", "local", "self_filter", "sensor"],
)
def test_every_entry_point_refuses_an_unscaled_integer_image(small_atlas, images, call):
    mm = images
    with pytest.raises(InvalidInputError, match="integer dtype uint16: give depth_scale"):
        call(small_atlas, mm)


def test_self_filter_scales_integer_images(small_atlas, images):
    mm = images
    q = small_atlas.grid.center((0, 0, 0))
    metres = mm * 0.001
    np.testing.assert_array_equal(
        self_filter(small_atlas, mm, q, depth_scale=0.001), self_filter(small_atlas, metres, q)
    )


def test_size_limits_refuse_before_allocating():
    """A 100000 x 100000 camera, a grid of 1e12 cells: refused at once, value and limit named."""
    with pytest.raises(InvalidInputError, match=r"width \* height = 1e\+10 exceeds the limit"):
        PinholeCamera(width=100_000, height=100_000, fx=500.0, fy=500.0, cx=0.0, cy=0.0)
    with pytest.raises(InvalidInputError, match=r"grid cells = 1e\+12 exceeds the limit 1e\+08"):
        CGrid([0.0] * 3, [1.0] * 3, (10_000,) * 3)
    grid = CGrid([0.0] * 3, [1.0] * 3, (8, 8, 8))
    with pytest.raises(InvalidInputError, match=r"radius = 1e\+09 rad"):
        grid.neighborhood_offsets(1e9)


def _random_image(rng, shape, scale_mm: bool):
    """Depths 0.2 to 4 m with a share of no-return (0 or NaN) and nothing-seen (inf) pixels."""
    depth = rng.uniform(0.2, 4.0, shape)
    depth[rng.random(shape) < 0.1] = np.inf
    if scale_mm:
        mm = np.where(np.isfinite(depth), np.round(depth * 1000.0), 0).astype(np.uint16)
        mm[rng.random(shape) < 0.05] = 0
        return mm, 0.001
    depth[rng.random(shape) < 0.05] = np.nan
    depth[rng.random(shape) < 0.05] = 0.0
    return depth, None


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**31),
    eps=st.floats(0.0, 0.2),
    invalid=st.sampled_from(["occupied", "free"]),
    scale_mm=st.booleans(),
)
def test_property_the_c_obstacle_never_misses_a_naive_cell(
    small_atlas, seed, eps, invalid, scale_mm
):
    """The shipped arm's atlas, random images (metres or uint16 millimetres): every cell the
    naive per-cell loop marks is marked by c_obstacle (they are equal), and by local_cells
    within its radius."""
    rng = np.random.default_rng(seed)
    depth, scale = _random_image(rng, small_atlas.image_shape, scale_mm)
    naive = c_obstacle_naive(small_atlas, depth, eps, invalid, depth_scale=scale)
    fast = c_obstacle(small_atlas, depth, eps, invalid, depth_scale=scale)
    assert not np.any(naive & ~fast)  # never a missed cell
    np.testing.assert_array_equal(fast, naive)
    grid = small_atlas.grid
    q = rng.uniform(grid.lower, grid.upper)
    local = local_cells(small_atlas, depth, q, 0.8, eps, invalid, depth_scale=scale)
    centres = grid.centers.reshape(-1, grid.ndim)
    near = np.linalg.norm(centres - q, axis=1) <= 0.8
    want = {tuple(np.unravel_index(i, grid.shape)) for i in np.flatnonzero(near & naive.ravel())}
    assert {tuple(i) for i in local.indices} == want


@pytest.mark.parametrize(
    "old, new, match",
    [
        (
            "width = 160\nheight = 120",
            "width = 100000\nheight = 100000",
            r"height = 1e\+10 exceeds",
        ),
        ("shape = [32, 32, 32] ", "shape = [10000, 10000, 10000] ", r"1e\+12 cells, more than"),
        ("shape = [32, 32, 32] ", "shape = [true, 32, 32] ", "positive integers"),
    ],
)
def test_scene_files_past_the_size_limits_are_refused(tmp_path, old, new, match):
    text = (models_dir() / "scenes" / "default.toml").read_text()
    assert old in text
    path = tmp_path / "scene.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ModelError, match=match):
        load_scene(path)


def test_a_local_query_of_huge_radius_is_refused(small_atlas, images):
    q = small_atlas.grid.center((0, 0, 0))
    with pytest.raises(InvalidInputError, match=r"radius = 1e\+09 rad reaches"):
        local_cells(small_atlas, images, q, radius=1e9, depth_scale=0.001)
