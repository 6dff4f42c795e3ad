import numpy as np
import pytest

from cforce import HumanArm, ModelError, Scene, load_scene, render_depth
from cforce.resources import scene_path
from safe_brachistochrone.hardware.arm import load_arm

_CAMERA = """
[camera]
width = 16
height = 12
fx = 15.0
fy = 15.0
cx = 7.5
cy = 5.5
position = [2.0, 0.0, 1.0]
look_at = [0.0, 0.0, 0.4]
"""


def _write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_default_scene():
    s = load_scene("default")
    assert isinstance(s, Scene) and s.name == "default" and s.path == scene_path("default")
    cam = s.camera
    assert (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) == (
        160,
        120,
        150,
        150,
        79.5,
        59.5,
    )
    # 1.5-2.5 m from the arm's workspace centre, looking at it (it projects near the image centre).
    centre = np.array([0.3, 0.0, 0.4])
    assert 1.5 <= np.linalg.norm(cam.center - centre) <= 2.5
    uv, depth = cam.project(centre)
    assert depth[0] > 0 and abs(uv[0, 0] - cam.cx) < 40 and abs(uv[0, 1] - cam.cy) < 30
    assert s.grid_shape == (32, 32, 32) and s.eps == pytest.approx(0.02)
    humans = [o for o in s.obstacles if isinstance(o, HumanArm)]
    assert len(humans) == 1
    # The human arm is in view at the scene's time, and it moves.
    everything = s.render()
    human_depth = render_depth(cam, humans, s.time)
    assert np.isfinite(human_depth).sum() > 100
    assert not np.array_equal(human_depth, render_depth(cam, humans, 0.0))
    assert np.isfinite(everything).sum() > np.isfinite(human_depth).sum()
    # Its fingertip ends inside the robot's reach (0.69 m from the shoulder at z = 0.38 m).
    tip = humans[0].points(10.0)[-1]
    assert np.linalg.norm(tip - [0, 0, 0.38]) < 0.65
    # The grid spans the joint limits of the model.
    model = load_arm().model
    g = s.grid(model)
    assert g.shape == (32, 32, 32)
    assert np.array_equal(g.lower, model.lowerPositionLimit)
    with pytest.raises(Exception, match="joint limits"):
        s.grid()


def test_two_camera_scene():
    s = load_scene("two_cameras")
    assert len(s.cameras) == 2
    a, b = s.cameras
    assert np.linalg.norm(a.center - b.center) > 1.5
    # Both see the scene's obstacles.
    for k in range(2):
        assert np.isfinite(s.render(k)).sum() > 100


def test_load_by_path_with_grid_box_obstacles_and_sensor(tmp_path):
    p = _write(
        tmp_path,
        'name = "mine"\neps = 0.01\n'
        + _CAMERA
        + """
[grid]
shape = [4, 5]
lower = [-1.0, -1.0]
upper = [1.0, 0.5]
[[obstacle]]
type = "sphere"
radius = 0.1
position = [0.5, 0.0, 0.4]
[[obstacle]]
type = "capsule"
radius = 0.05
length = 0.3
position = [0.3, 0.2, 0.4]
axis = [1.0, 0.0, 0.0]
[[obstacle]]
type = "cylinder"
radius = 0.05
length = 0.3
position = [0.3, -0.2, 0.4]
rpy = [0.0, 1.5707963267948966, 0.0]
[[human]]
[human.pose]
shoulder = [0.8, 0.3, 0.6]
angles = [3.0, 0.3, 0.0, 0.5, 0.0]
[sensor]
noise_a = 0.001
dropout_rate = 0.01
""",
    )
    s = load_scene(p)
    assert s.name == "mine" and s.grid().shape == (4, 5)
    assert s.grid().upper.tolist() == [1.0, 0.5]
    kinds = [type(sh).__name__ for sh, _ in s.primitives()]
    assert kinds == ["Sphere", "Capsule", "Cylinder", "Capsule", "Capsule", "Capsule"]
    cap_axis = s.primitives()[1][1].rotation[:, 2]
    assert cap_axis == pytest.approx([1, 0, 0])
    assert s.sensor is not None and s.sensor.dropout_rate == 0.01
    assert s.primitives()[0][0].radius == 0.1


@pytest.mark.parametrize(
    "text, match",
    [
        ("[camera\n", "malformed TOML"),
        ("[grid]\nshape = [2]\n", "no \\[camera\\]"),
        (_CAMERA, "no \\[grid\\]"),
        (_CAMERA + "[grid]\nshape = [2, 0]\n", "shape"),
        (_CAMERA + "[grid]\nshape = [2]\nlower = [0.0]\n", "both 'lower' and 'upper'"),
        (_CAMERA + "[grid]\nshape = [2]\nlower = [1.0]\nupper = [0.0]\n", "upper must exceed"),
        (_CAMERA + "[grid]\nshape = [2]\ncolour = 3\n", "colour"),
        (_CAMERA + "[grid]\nshape = [2]\nfoo = 1\n", "foo"),
        ("bar = 1\n" + _CAMERA + "[grid]\nshape = [2]\n", "bar"),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[obstacle]]\ntype = 'cone'\nposition = [0,0,0]\n",
            "cone",
        ),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[obstacle]]\ntype = 'sphere'\nposition = [0,0,0]\n",
            "radius",
        ),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[obstacle]]\ntype = 'sphere'\nradius = -1.0\n"
            "position = [0,0,0]\n",
            "radius",
        ),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[obstacle]]\ntype = 'box'\nsize = [1, 1]\n"
            "position = [0,0,0]\n",
            "size",
        ),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[obstacle]]\ntype = 'box'\nsize = [1, 1, 1]\n"
            "position = [0,0,0]\nrpy = [0,0,0]\naxis = [0,0,1]\n",
            "at most one",
        ),
        (_CAMERA + "[grid]\nshape = [2]\n[obstacle]\ntype = 'box'\n", "array of tables"),
        (_CAMERA + "[grid]\nshape = [2]\n[[human]]\nheight = 1.7\n", "exactly one"),
        (_CAMERA + "[grid]\nshape = [2]\n[[human]]\n[human.reach]\nstart = [0,0,1]\n", "target"),
        (
            _CAMERA + "[grid]\nshape = [2]\n[[human]]\n[human.reach]\nstart = [0,0,1]\n"
            "target = [3,0,1]\nspeed = 1.0\n",
            "workspace",
        ),
        (_CAMERA + "[grid]\nshape = [2]\n[sensor]\ndropout_rate = 2.0\n", "dropout_rate"),
        (_CAMERA + "[grid]\nshape = [2]\n[sensor]\nwhatever = 2.0\n", "whatever"),
        (_CAMERA.replace("fx = 15.0", "fx = 0.0") + "[grid]\nshape = [2]\n", "fx"),
    ],
)
def test_bad_scene_files_name_the_file_and_the_key(tmp_path, text, match):
    p = _write(tmp_path, text, "broken.toml")
    with pytest.raises(ModelError, match=match) as info:
        load_scene(p)
    assert "broken.toml" in str(info.value)


def test_unknown_names_and_missing_files(tmp_path):
    with pytest.raises(ModelError, match="available: .*default"):
        load_scene("no_such_scene")
    with pytest.raises(ModelError, match="not found"):
        load_scene(tmp_path / "missing.toml")


@pytest.mark.parametrize("name", ["default", "two_cameras"])
def test_shipped_obstacles_stay_in_view(name):
    """Every camera sees every obstacle whole, all along the reach (see render.in_view)."""
    from cforce.geometry.render import in_view

    s = load_scene(name)
    for t in np.linspace(0.0, 2.0, 9):
        for cam in s.cameras:
            assert all(in_view(cam, shape, M) for shape, M in s.primitives(t)), (t, cam)
