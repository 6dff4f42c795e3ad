"""Robot and actuator descriptions out of their physical range are refused, the element named.

Each case mutates one value of the shipped files, writes the copy to a
temporary folder and loads it: URDF parsers accept a negative mass, a joint
with ``lower > upper`` or a zero axis, and drop a link with a NaN mass; TOML
reads ``true`` where a number belongs.
"""

from __future__ import annotations

import re

import pytest

from cforce.errors import ModelError
from cforce.resources import models_dir
from cforce.robot import read_urdf
from safe_brachistochrone import VSAJoint
from safe_brachistochrone.hardware.arm import load_arm_from_files

URDF = (models_dir() / "softarm" / "softarm.urdf").read_text()
ACTUATORS = (models_dir() / "softarm" / "actuators.toml").read_text()


def _once(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "old, new, match",
    [
        ('<mass value="0.8"/>', '<mass value="-0.8"/>', r"link 'turret' <mass value> = -0.8"),
        ('<mass value="3.0"/>', '<mass value="nan"/>', r"link 'base_link' <mass value> = nan"),
        ('ixx="0.0251"', 'ixx="-1"', r"<inertia ixx> = -1 must be finite and >= 0"),
        (
            'lower="-1.5" upper="1.5"',
            'lower="1.5" upper="-1.5"',
            r"joint 'base_yaw'.*lower <= upper",
        ),
        (
            'lower="-1.5" upper="1.5"',
            'lower="nan" upper="1.5"',
            r"joint 'base_yaw'.*lower <= upper",
        ),
        ('radius="0.06"', 'radius="-0.06"', r"<cylinder radius> = -0.06 must be finite and > 0"),
        ('length="0.28"', 'length="0"', r"<cylinder length> = 0 must be finite and > 0"),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', r"joint 'base_yaw' <axis xyz='0 0 0'>"),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 x"/>', r"<axis xyz> = '0 0 x' is not a number"),
    ],
)
def test_urdf_values_out_of_range_are_refused(tmp_path, old, new, match):
    path = tmp_path / "arm.urdf"
    path.write_text(_once(URDF, old, new))
    with pytest.raises(ModelError, match=match) as info:
        read_urdf(path)
    assert info.value.path == path


def test_the_shipped_urdf_passes(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(URDF)
    model, _ = read_urdf(path)
    assert model.nq == 3


def _actuators_with(tmp_path, text: str):
    urdf, toml = tmp_path / "arm.urdf", tmp_path / "actuators.toml"
    urdf.write_text(URDF)
    toml.write_text(text)
    return lambda: load_arm_from_files(urdf, toml)


@pytest.mark.parametrize(
    "old, new, match",
    [
        (
            "pulley_radius = 0.025          # r, m",
            "pulley_radius = true",
            "pulley_radius must be a",
        ),
        ("pulley_radius = 0.025          # r, m", "pulley_radius = 1e-300", "sigma_min = 0.0"),
        ("damping = 0.05                 #", "damping = false #", "damping must be a"),
        ("min = 0.68", "min = 0.9\nmax_ = 1", r"must hold exactly"),
        (
            "max = 1.0",
            "max = 0.5",
            r"need cf_vst_b_floor <= min <= max, got min = 0.68 > max = 0.5",
        ),
        ("cf_vst_b_floor = 0.30", "cf_vst_b_floor = 0.9", r"cf_vst_b_floor = 0.9 > min = 0.68"),
        ("max = 1.0", "max = true", r"\[levels\] max must be a fraction"),
    ],
)
def test_actuator_values_out_of_range_are_refused(tmp_path, old, new, match):
    load = _actuators_with(tmp_path, _once(ACTUATORS, old, new))
    with pytest.raises(ModelError, match=match):
        load()


def test_the_shipped_actuators_pass(tmp_path):
    arm = _actuators_with(tmp_path, ACTUATORS)()
    assert len(arm.actuators) == 3


GOOD = dict(link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0)


@pytest.mark.parametrize(
    "field", ["link_inertia", "rotor_inertia", "torque_max", "sigma_min", "sigma_max", "damping"]
)
def test_vsa_joint_refuses_booleans(field):
    with pytest.raises(ModelError, match=rf"VSAJoint.{field} must be a number, got True"):
        VSAJoint(**(GOOD | {field: True}))
    with pytest.raises(ModelError, match=re.escape("VSAJoint.sigma_rate_max")):
        VSAJoint(**(GOOD | {"sigma_rate_max": False}))
