"""The shipped arm is the arm README.md of models/softarm describes."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from safe_brachistochrone import ModelError, load_arm
from safe_brachistochrone.hardware import load_arm_from_files
from safe_brachistochrone.hardware.arm import ACTUATOR_FILE


def test_identity_by_dimensions_and_masses(arm):
    m = arm.model
    assert arm.joint_names == ["base_yaw", "shoulder_pitch", "elbow_pitch"]
    assert [m.joints[j].shortname() for j in range(1, 4)] == [
        "JointModelRZ",
        "JointModelRY",
        "JointModelRY",
    ]
    # Upper arm 0.35 m, forearm 0.30 m to the tool frame.
    assert m.jointPlacements[3].translation == pytest.approx([0.35, 0.0, 0.0])
    tool = m.frames[m.getFrameId("tool")]
    assert tool.placement.translation == pytest.approx([0.30, 0.0, 0.0])
    assert [m.inertias[j].mass for j in range(1, 4)] == pytest.approx([0.8, 1.2, 0.8])
    # Gravity torque at the shoulder, arm horizontal (README.md of models/softarm).
    g = pin.computeGeneralizedGravity(m, m.createData(), np.zeros(3))
    assert g[1] == pytest.approx(-6.23916, abs=1e-4)


def test_every_moving_link_carries_geometry_and_capsules(arm):
    shapes = {o.name: type(o.geometry) for o in arm.collision_model.geometryObjects}
    assert shapes["upper_arm_0"] is coal.Capsule
    assert shapes["forearm_0"] is coal.Capsule
    carried = {o.parentJoint for o in arm.collision_model.geometryObjects}
    assert {1, 2, 3} <= carried
    forearm = next(o for o in arm.collision_model.geometryObjects if o.name == "forearm_0")
    assert forearm.geometry.radius == pytest.approx(0.04)
    assert 2 * forearm.geometry.halfLength == pytest.approx(0.30)


def test_actuator_levels_and_ranges(arm):
    # README table: sigma at 100 % and the torque capacity, both from Tondu-Lopez.
    assert arm.sigma_max == pytest.approx([5.928, 11.208, 5.928], abs=1e-3)
    capacity = arm.sigma_max * arm.torque_per_stiffness
    assert capacity == pytest.approx([13.77, 26.04, 13.77], abs=0.01)
    # The paper's levels must be reachable: 30 % lies above the softest setting.
    assert np.all(arm.sigma_min <= arm.levels["cf_vst_b_floor"] * arm.sigma_max)
    assert arm.levels == {"max": 1.0, "min": 0.68, "cf_vst_b_floor": 0.30}


def test_unknown_name_lists_available():
    with pytest.raises(ModelError, match="available: softarm"):
        load_arm("nonexistent")


def _copy_arm(tmp_path, urdf_edit=None, toml_edit=None):
    arm = load_arm()
    urdf = arm.urdf_path.read_text()
    toml = (arm.urdf_path.parent / ACTUATOR_FILE).read_text()
    if urdf_edit:
        urdf = urdf_edit(urdf)
    if toml_edit:
        toml = toml_edit(toml)
    (tmp_path / "a.urdf").write_text(urdf)
    (tmp_path / "a.toml").write_text(toml)
    return tmp_path / "a.urdf", tmp_path / "a.toml"


def test_missing_and_broken_files_name_the_file(tmp_path):
    with pytest.raises(ModelError, match="nothere.urdf: URDF file not found"):
        load_arm_from_files(tmp_path / "nothere.urdf", tmp_path / "x.toml")
    urdf, toml = _copy_arm(tmp_path, urdf_edit=lambda s: s[: len(s) // 2])
    with pytest.raises(ModelError, match="a.urdf"):
        load_arm_from_files(urdf, toml)
    urdf, toml = _copy_arm(tmp_path, toml_edit=lambda s: s.replace("format = 1", "format = [1"))
    with pytest.raises(ModelError, match="a.toml: not valid TOML"):
        load_arm_from_files(urdf, toml)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("muscle_radius = 0.011", "muscle_radius = -0.011", "muscle_radius must be positive"),
        ("braid_angle_deg = 23.0\nrest", "braid_angle_deg = 60.0\nrest", "braid_angle_deg"),
        ("damping = 0.05", "damping = -1.0", "damping must be non-negative"),
        ("total_pressure_max = 5.0e5", "total_pressure_max = 9.0e5", "total_pressure_max"),
        ("rotor_inertia = 0.003", "rotr_inertia = 0.003", "unknown keys"),
    ],
)
def test_out_of_range_actuator_parameters_refused(tmp_path, old, new, message):
    urdf, toml = _copy_arm(tmp_path, toml_edit=lambda s: s.replace(old, new, 1))
    assert old in (load_arm().urdf_path.parent / ACTUATOR_FILE).read_text()
    with pytest.raises(ModelError, match=message):
        load_arm_from_files(urdf, toml)


def test_link_without_geometry_refused(tmp_path):
    def drop_forearm_collision(s):
        start = s.index('<collision name="forearm_capsule">')
        end = s.index("</collision>", start) + len("</collision>")
        return s[:start] + s[end:]

    urdf, toml = _copy_arm(
        tmp_path,
        urdf_edit=drop_forearm_collision,
        toml_edit=lambda s: s.replace(
            'capsule_links = ["upper_arm", "forearm"]', 'capsule_links = ["upper_arm"]'
        ),
    )
    with pytest.raises(ModelError, match="elbow_pitch"):
        load_arm_from_files(urdf, toml)
