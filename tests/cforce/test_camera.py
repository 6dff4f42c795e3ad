import numpy as np
import pinocchio as pin
import pytest

from cforce import InvalidInputError, ModelError, PinholeCamera
from cforce.geometry.camera import look_at_pose


def _cam(**kw):
    args = dict(width=160, height=120, fx=150.0, fy=140.0, cx=79.5, cy=59.5)
    args.update(kw)
    return PinholeCamera(**args)


def test_rays_follow_the_pinhole_formula():
    cam = _cam(width=5, height=4, fx=2.0, fy=4.0, cx=2.0, cy=1.5)
    r = cam.rays()
    assert r.shape == (4, 5, 3)
    assert np.all(r[..., 2] == 1.0)
    assert r[1, 3] == pytest.approx([(3 - 2.0) / 2.0, (1 - 1.5) / 4.0, 1.0])
    assert not r.flags.writeable


def test_project_round_trip_through_rays():
    rng = np.random.default_rng(1)
    pose = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    cam = _cam(pose=pose)
    # A point at depth z on the ray of pixel (u, v) projects back onto (u, v) with depth z.
    u = rng.uniform(0, cam.width - 1, 50)
    v = rng.uniform(0, cam.height - 1, 50)
    z = rng.uniform(0.2, 5.0, 50)
    pc = np.stack([(u - cam.cx) / cam.fx * z, (v - cam.cy) / cam.fy * z, z], axis=1)
    pw = (pose.rotation @ pc.T).T + pose.translation
    uv, depth = cam.project(pw)
    assert uv == pytest.approx(np.stack([u, v], axis=1), abs=1e-9)
    assert depth == pytest.approx(z, abs=1e-12)
    assert cam.to_camera(pw) == pytest.approx(pc, abs=1e-12)
    # camera_T_world is the inverse pose.
    assert cam.camera_T_world.act(pw[0]) == pytest.approx(pc[0], abs=1e-12)
    # Integer pixel (u, v) = rays()[v, u] scaled by depth.
    p = cam.rays()[7, 11] * 2.0
    uv1, _ = cam.project(pose.act(p))
    assert uv1[0] == pytest.approx([11.0, 7.0])


def test_points_behind_the_camera_have_no_image():
    cam = _cam()
    uv, depth = cam.project([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    assert np.all(np.isnan(uv[0])) and depth[0] == -1.0
    assert uv[1] == pytest.approx([cam.cx, cam.cy])


def test_look_at_axes_are_opencv():
    cam = PinholeCamera.look_at(
        [-2.0, 0.0, 0.5], [0.0, 0.0, 0.5], width=10, height=10, fx=10, fy=10, cx=4.5, cy=4.5
    )
    R = cam.pose.rotation
    assert R[:, 2] == pytest.approx([1, 0, 0])  # z forward
    assert R[:, 1] == pytest.approx([0, 0, -1])  # y down
    assert R[:, 0] == pytest.approx([0, -1, 0])  # x right (looking along +x, z up)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # A point above the target shows in the upper half of the image (smaller v).
    uv, _ = cam.project([[0.0, 0.0, 0.7]])
    assert uv[0, 1] < cam.cy
    with pytest.raises(InvalidInputError, match="parallel"):
        look_at_pose([0, 0, 0], [0, 0, 1], [0, 0, 1])


def test_key_and_equality():
    a, b = _cam(), _cam()
    assert a == b and hash(a) == hash(b) and a.key() == b.key()
    c = _cam(fx=150.0000001)
    assert a != c and a.key() != c.key()
    d = _cam(pose=pin.SE3(np.eye(3), np.array([0.0, 0.0, 1e-9])))
    assert a.key() != d.key()


def test_pose_is_copied():
    pose = pin.SE3.Identity()
    cam = _cam(pose=pose)
    pose.translation = np.array([1.0, 2.0, 3.0])
    assert cam.pose.translation == pytest.approx([0, 0, 0])


def test_pixel_footprint():
    cam = _cam(fx=150.0, fy=100.0)
    assert cam.pixel_footprint(2.0) == pytest.approx(0.02)
    assert cam.pixel_footprint(np.array([1.0, 3.0])) == pytest.approx([0.01, 0.03])


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(fx=0.0), "fx"),
        (dict(fy=-1.0), "fy"),
        (dict(width=0), "width"),
        (dict(height=2.5), "height"),
        (dict(cx=float("nan")), "cx"),
        (dict(pose=np.eye(4)), "SE3"),
        (dict(pose="identity"), "SE3"),
    ],
)
def test_bad_parameters_are_refused(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        _cam(**kw)


def test_non_rotation_pose_is_refused():
    bad = pin.SE3.Identity()
    bad.rotation = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(InvalidInputError, match="rotation"):
        _cam(pose=bad)


def test_from_toml_look_at_and_rotation(tmp_path):
    f = tmp_path / "cam.toml"
    f.write_text(
        "[camera]\nwidth = 160\nheight = 120\nfx = 150.0\nfy = 150.0\ncx = 79.5\ncy = 59.5\n"
        "position = [2.0, -1.0, 1.0]\nlook_at = [0.3, 0.0, 0.4]\n"
    )
    cam = PinholeCamera.from_toml(f)
    ref = PinholeCamera.look_at(
        [2.0, -1.0, 1.0], [0.3, 0.0, 0.4], width=160, height=120, fx=150, fy=150, cx=79.5, cy=59.5
    )
    assert cam == ref
    R = ref.pose.rotation
    table = dict(
        width=160,
        height=120,
        fx=150.0,
        fy=150.0,
        cx=79.5,
        cy=59.5,
        position=[2.0, -1.0, 1.0],
        rotation=R.tolist(),
    )
    assert PinholeCamera.from_table(table).pose.isApprox(ref.pose, 1e-12)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[camera]\nwidth = 160\n", "missing"),
        ("[camera\nwidth = 1", "malformed TOML"),
        ("[cam]\nwidth = 1\n", r"no \[camera\] table"),
        (
            "[camera]\nwidth = 16\nheight = 12\nfx = 1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\n"
            "position = [0, 0, 0]\nlook_at = [1, 0, 0]\nfocal = 3\n",
            "unknown camera key.*focal",
        ),
        (
            "[camera]\nwidth = 16\nheight = 12\nfx = 0.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\n"
            "position = [0, 0, 0]\nlook_at = [1, 0, 0]\n",
            "fx",
        ),
        (
            "[camera]\nwidth = 16\nheight = 12\nfx = 1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\n"
            "position = [0, 0]\nlook_at = [1, 0, 0]\n",
            "position",
        ),
        (
            "[camera]\nwidth = 16\nheight = 12\nfx = 1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\n"
            "position = [0, 0, 0]\n",
            "look_at",
        ),
    ],
)
def test_bad_camera_files_name_file_and_key(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ModelError, match=match) as info:
        PinholeCamera.from_toml(f)
    assert "bad.toml" in str(info.value)
