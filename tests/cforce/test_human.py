import coal
import numpy as np
import pytest

from cforce import HumanArm, InvalidInputError
from cforce.scene.human import WINTER_FRACTIONS, ArmDimensions, pose_points


def _seg_lengths(p):
    return np.linalg.norm(np.diff(p, axis=0), axis=1)


def test_winter_proportions():
    d = ArmDimensions.from_height(1.80)
    assert [d.upper_arm, d.forearm, d.hand] == pytest.approx(
        [0.186 * 1.8, 0.146 * 1.8, 0.108 * 1.8]
    )
    assert d.reach == pytest.approx(sum(WINTER_FRACTIONS.values()) * 1.8)
    with pytest.raises(InvalidInputError, match="height"):
        ArmDimensions.from_height(0.3)
    with pytest.raises(InvalidInputError, match="r_hand"):
        ArmDimensions(0.3, 0.25, 0.2, r_hand=-0.01)


def test_zero_pose_is_straight_along_x_and_pitch_lowers():
    d = ArmDimensions.from_height()
    s = np.array([0.1, 0.2, 1.3])
    p = pose_points(s, [0, 0, 0, 0, 0], d)
    assert p[-1] == pytest.approx(s + [d.reach, 0, 0])
    low = pose_points(s, [0, 0.5, 0, 0, 0], d)
    assert low[1, 2] < s[2]
    bent = pose_points(s, [0.3, -0.2, 1.0, 1.2, -0.4], d)
    assert _seg_lengths(bent) == pytest.approx([d.upper_arm, d.forearm, d.hand])
    # Elbow flexion of 90 degrees: forearm perpendicular to the upper arm.
    right = pose_points(s, [0, 0, 0, np.pi / 2, 0], d)
    assert (right[1] - right[0]) @ (right[2] - right[1]) == pytest.approx(0, abs=1e-12)


def test_capsules_run_between_the_joints():
    arm = HumanArm.posed([0, 0, 1.2], [0.4, 0.3, 0.5, 1.0, 0.3])
    s, e, w, f = arm.points()
    prims = arm.primitives()
    assert [type(c) for c, _ in prims] == [coal.Capsule] * 3
    ends = []
    for cap, M in prims:
        ends.append(
            (M.act(np.array([0, 0, -cap.halfLength])), M.act(np.array([0, 0, cap.halfLength])))
        )
    assert ends[0][0] == pytest.approx(s) and ends[0][1] == pytest.approx(e)
    assert ends[1][0] == pytest.approx(e) and ends[1][1] == pytest.approx(w)
    assert ends[2][0] == pytest.approx(w)
    # The hand capsule's end ball reaches the fingertip exactly.
    hand_cap = prims[2][0]
    assert np.linalg.norm(f - ends[2][1]) == pytest.approx(hand_cap.radius)
    # The same Coal objects are reused from call to call.
    assert all(a is b for (a, _), (b, _) in zip(prims, arm.primitives(3.0), strict=True))


def test_reaching_moves_the_fingertip_on_a_line_at_speed():
    start, target = np.array([0.85, 0.35, 0.45]), np.array([0.5, 0.15, 0.4])
    arm = HumanArm.reaching(start, target, speed=0.3, t_start=0.5, shoulder=[1.15, 0.45, 0.55])
    L = np.linalg.norm(target - start)
    assert arm.t_end == pytest.approx(0.5 + L / 0.3)
    assert arm.points(0.0)[-1] == pytest.approx(start)
    assert arm.points(0.5)[-1] == pytest.approx(start)
    assert arm.points(arm.t_end + 1.0)[-1] == pytest.approx(target)
    d = arm.dims
    for t in np.linspace(0.0, arm.t_end + 0.5, 15):
        p = arm.points(t)
        assert _seg_lengths(p) == pytest.approx([d.upper_arm, d.forearm, d.hand], abs=1e-9)
        # Fingertip on the segment; wrist straight (forearm and hand aligned).
        lam = (p[-1] - start) @ (target - start) / L**2
        assert p[-1] == pytest.approx(start + lam * (target - start), abs=1e-12)
        fore, hand = p[2] - p[1], p[3] - p[2]
        assert fore @ hand == pytest.approx(np.linalg.norm(fore) * np.linalg.norm(hand))
        # The elbow hangs below the shoulder-fingertip line.
        mid = p[0] + ((p[1] - p[0]) @ (p[3] - p[0])) / np.sum((p[3] - p[0]) ** 2) * (p[3] - p[0])
        assert p[1][2] < mid[2]
    dt = 1e-3
    v = (arm.points(1.0 + dt)[-1] - arm.points(1.0)[-1]) / dt
    assert np.linalg.norm(v) == pytest.approx(0.3, rel=1e-9)


def test_reaching_default_shoulder_and_bad_reaches():
    arm = HumanArm.reaching([0.0, 0.0, 1.0], [0.2, 0.0, 1.0], speed=0.5)
    assert np.linalg.norm(arm.points(0)[0] - [0, 0, 1.0]) == pytest.approx(0.4 * 0.77, rel=1e-3)
    with pytest.raises(InvalidInputError, match="workspace"):
        HumanArm.reaching([0.0, 0.0, 1.0], [0.9, 0.0, 1.0], speed=0.5)
    with pytest.raises(InvalidInputError, match="speed"):
        HumanArm.reaching([0.0, 0.0, 1.0], [0.1, 0.0, 1.0], speed=0.0)
    with pytest.raises(InvalidInputError, match="coincide"):
        HumanArm.reaching([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], speed=1.0)
    with pytest.raises(InvalidInputError, match="shoulder"):
        HumanArm.posed([0.0, 1.0], [0, 0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="five"):
        HumanArm.posed([0.0, 0.0, 1.0], [0, 0, 0])


def test_waypoints_interpolate_the_angles():
    poses = np.array([[0, 0, 0, 0, 0], [0.4, 0.2, 0.0, 1.0, 0.2]])
    arm = HumanArm.from_waypoints([0, 0, 1], [1.0, 3.0], poses)
    d = arm.dims
    assert arm.points(0.0) == pytest.approx(pose_points([0, 0, 1], poses[0], d))
    assert arm.points(2.0) == pytest.approx(pose_points([0, 0, 1], poses.mean(axis=0), d))
    assert arm.points(9.0) == pytest.approx(pose_points([0, 0, 1], poses[1], d))
    with pytest.raises(InvalidInputError, match="increase"):
        HumanArm.from_waypoints([0, 0, 1], [1.0, 1.0], poses)
    with pytest.raises(InvalidInputError, match="shape"):
        HumanArm.from_waypoints([0, 0, 1], [1.0, 2.0, 3.0], poses)
