"""The observed world of the paper's Section II-A: scenes, the person, the sensor, the self-filter.

A scene file holds cameras, obstacles, a person's arm and a grid
(:mod:`~cforce.scene.scene_file`); the person's arm is a moving obstacle of
capsules (:mod:`~cforce.scene.human`); a depth sensor model adds noise,
dropouts and latency to the clean depth image (:mod:`~cforce.scene.sensor`);
the self-filter removes the arm's own surface from ``O_dm`` when the camera
sees the arm (:mod:`~cforce.scene.self_filtering`; not in the paper).
"""

from cforce.scene.human import POSE_NAMES, WINTER_FRACTIONS, ArmDimensions, HumanArm, pose_points
from cforce.scene.scene_file import Scene, load_scene
from cforce.scene.self_filtering import explained_pixels, self_filter
from cforce.scene.sensor import DepthSensor

__all__ = [
    "ArmDimensions",
    "DepthSensor",
    "HumanArm",
    "POSE_NAMES",
    "Scene",
    "WINTER_FRACTIONS",
    "explained_pixels",
    "load_scene",
    "pose_points",
    "self_filter",
]
