"""An articulated human arm and hand made of capsules, posed or moving in time.

The person the camera sees (paper, Section II and the experiments of Section
V) is modelled by three capsules: upper arm (shoulder to elbow), forearm
(elbow to wrist) and hand (wrist to fingertips, fingers extended). Each
capsule's axis runs between the two joint centres, so neighbouring capsules
overlap in a ball at the joint, as a real limb does.

Segment lengths are fractions of the body height ``H`` from Winter's
anthropometric table (D. A. Winter, *Biomechanics and Motor Control of Human
Movement*, 4th ed., Wiley 2009, Fig. 4.1, after Drillis and Contini 1966):
upper arm 0.186 H, forearm 0.146 H, hand 0.108 H (wrist axis to fingertip).
The radii are chosen, not read from a table: 0.045 m, 0.038 m and 0.030 m
model adult circumferences of about 28 cm (upper arm) and 24 cm (forearm) and
a hand 6 cm thick; the hand capsule's 6 cm diameter is narrower than an adult
hand's breadth (8-9.5 cm in anthropometric surveys such as DIN 33402-2, a
range not checked against the standard here), so a larger ``r_hand`` may be
chosen where the hand is seen palm-on.

The arm is posed by five angles at the shoulder frame (yaw and pitch of the
upper arm, its roll which sets the plane the elbow bends in, elbow flexion,
wrist flexion), or moves: piecewise-linear between pose waypoints in time, or
a straight-line reach of the fingertip at a constant speed solved by
closed-form two-link inverse kinematics. :meth:`HumanArm.primitives` builds
the three capsule placements from four points and costs a few tens of
microseconds: later simulations call it on every control step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError

WINTER_FRACTIONS = {"upper_arm": 0.186, "forearm": 0.146, "hand": 0.108}
"""Segment length / body height (Winter 2009, Fig. 4.1)."""


@dataclass(frozen=True)
class ArmDimensions:
    """Lengths (joint centre to joint centre, m) and capsule radii (m) of the arm model."""

    upper_arm: float
    forearm: float
    hand: float
    r_upper_arm: float = 0.045
    r_forearm: float = 0.038
    r_hand: float = 0.030

    def __post_init__(self) -> None:
        for name in ("upper_arm", "forearm", "hand", "r_upper_arm", "r_forearm", "r_hand"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InvalidInputError(
                    f"arm dimension {name} must be positive, got {v!r}", name=name, value=v
                )
        if self.hand <= self.r_hand:
            raise InvalidInputError(
                f"hand length {self.hand} m must exceed the hand radius {self.r_hand} m"
            )

    @classmethod
    def from_height(cls, height: float = 1.75) -> ArmDimensions:
        """Dimensions of a person of body height ``height`` (m) by Winter's fractions."""
        if not (np.isfinite(height) and 1.0 <= height <= 2.3):
            raise InvalidInputError(
                f"body height must lie in [1.0, 2.3] m, got {height!r}", name="height", value=height
            )
        return cls(*(f * height for f in WINTER_FRACTIONS.values()))

    @property
    def reach(self) -> float:
        """Shoulder centre to fingertip, arm and hand straight (m)."""
        return self.upper_arm + self.forearm + self.hand


POSE_NAMES = ("yaw", "pitch", "roll", "elbow", "wrist")
"""The five angles of a pose (rad), in the order of a pose vector."""


def pose_points(shoulder: ArrayLike, pose: ArrayLike, dims: ArmDimensions) -> NDArray[np.float64]:
    """Shoulder, elbow, wrist and fingertip positions (4, 3) in the world (m) for a pose.

    The upper arm points along ``R x``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``: at
    zero pose the arm is straight along world +x; a positive pitch lowers it
    (as the robot's shoulder); ``roll`` turns the bending plane about the
    upper arm. Elbow and wrist flexion rotate the distal segments about the
    bending plane's normal ``R z``, positive towards ``R y``.
    """
    s = np.asarray(shoulder, dtype=float).reshape(3)
    yaw, pitch, roll, elbow, wrist = np.asarray(pose, dtype=float).reshape(5)
    R = pin.utils.rotate("z", yaw) @ pin.utils.rotate("y", pitch) @ pin.utils.rotate("x", roll)
    x, y = R[:, 0], R[:, 1]
    fore = np.cos(elbow) * x + np.sin(elbow) * y
    hand = np.cos(elbow + wrist) * x + np.sin(elbow + wrist) * y
    e = s + dims.upper_arm * x
    w = e + dims.forearm * fore
    return np.stack([s, e, w, w + dims.hand * hand])


class HumanArm:
    """A human arm and hand of three capsules whose joint points follow ``points_at(t)``.

    Build it with :meth:`posed`, :meth:`from_waypoints` or :meth:`reaching`.
    ``primitives(t)`` returns ``[(coal.Capsule, world_T_capsule), ...]`` for
    upper arm, forearm and hand (the :class:`cforce.geometry.render.Obstacle` protocol).
    The Coal capsules are created once and reused.
    """

    def __init__(
        self, points_at: Callable[[float], NDArray[np.float64]], dims: ArmDimensions
    ) -> None:
        self._points_at = points_at
        self.dims = dims
        self.t_end: float | None = None
        """Time (s) at which a reach arrives (``None`` for other motions)."""
        # Capsule axis lengths: joint to joint, except the hand, whose end ball
        # reaches the fingertip.
        self._capsules = (
            coal.Capsule(dims.r_upper_arm, dims.upper_arm),
            coal.Capsule(dims.r_forearm, dims.forearm),
            coal.Capsule(dims.r_hand, dims.hand - dims.r_hand),
        )

    # ------------------------------------------------------------ constructors
    @classmethod
    def posed(
        cls,
        shoulder: ArrayLike,
        pose: ArrayLike = (0, 0, 0, 0, 0),
        dims: ArmDimensions | None = None,
    ) -> HumanArm:
        """A motionless arm: shoulder centre (m, world) and the five :data:`POSE_NAMES` angles."""
        dims = dims or ArmDimensions.from_height()
        pts = pose_points(_vec3(shoulder, "shoulder"), _pose(pose), dims)
        pts.setflags(write=False)
        return cls(lambda t: pts, dims)

    @classmethod
    def from_waypoints(
        cls,
        shoulder: ArrayLike,
        times: Sequence[float],
        poses: ArrayLike,
        dims: ArmDimensions | None = None,
    ) -> HumanArm:
        """An arm moving piecewise-linearly in its five angles between timed poses.

        ``times`` (s) strictly increasing, ``poses`` shape ``(len(times), 5)``;
        before the first and after the last time the arm holds still.
        """
        dims = dims or ArmDimensions.from_height()
        s = _vec3(shoulder, "shoulder")
        tt = np.asarray(times, dtype=float).reshape(-1)
        P = np.asarray(poses, dtype=float)
        if P.shape != (tt.size, 5) or tt.size == 0:
            raise InvalidInputError(
                f"poses must have shape (len(times), 5) = ({tt.size}, 5), got {P.shape}"
            )
        if not (np.all(np.isfinite(tt)) and np.all(np.isfinite(P))):
            raise InvalidInputError("waypoint times and poses must be finite")
        if np.any(np.diff(tt) <= 0):
            raise InvalidInputError(f"waypoint times must increase strictly, got {tt.tolist()}")

        def points_at(t: float) -> NDArray[np.float64]:
            pose = [np.interp(t, tt, P[:, k]) for k in range(5)]
            return pose_points(s, pose, dims)

        return cls(points_at, dims)

    @classmethod
    def reaching(
        cls,
        start: ArrayLike,
        target: ArrayLike,
        speed: float,
        t_start: float = 0.0,
        *,
        shoulder: ArrayLike | None = None,
        dims: ArmDimensions | None = None,
        elbow_down: ArrayLike = (0.0, 0.0, -1.0),
    ) -> HumanArm:
        """A hand reaching along a straight line: fingertip from ``start`` to ``target`` (m).

        The fingertip holds at ``start`` until ``t_start`` (s), moves at
        ``speed`` (m/s) and stops at ``target``. The wrist is kept straight;
        the elbow follows from two-link inverse kinematics, on the side of
        ``elbow_down`` (the direction an elbow hangs, world ``-z``).

        ``shoulder`` (m, world) defaults to a point behind ``start`` on the
        reach line, so that the fingertip is at 40 % of the arm's reach from
        the shoulder at the start. Every point of the path must be reachable
        (distance from the shoulder between ``|L1 - L2|`` and ``L1 + L2``,
        L1 the upper arm, L2 forearm plus hand), else InvalidInputError.
        """
        dims = dims or ArmDimensions.from_height()
        a = _vec3(start, "start")
        b = _vec3(target, "target")
        if not (np.isfinite(speed) and speed > 0):
            raise InvalidInputError(f"reach speed must be positive (m/s), got {speed!r}")
        if not np.isfinite(t_start):
            raise InvalidInputError(f"t_start must be finite, got {t_start!r}")
        length = float(np.linalg.norm(b - a))
        if length == 0.0:
            raise InvalidInputError("reach start and target coincide")
        u = (b - a) / length
        L1, L2 = dims.upper_arm, dims.forearm + dims.hand
        s = a - 0.4 * (L1 + L2) * u if shoulder is None else _vec3(shoulder, "shoulder")
        down = _vec3(elbow_down, "elbow_down")
        # Reachability: the distance to the shoulder is convex along the segment.
        far = max(np.linalg.norm(a - s), np.linalg.norm(b - s))
        lam = np.clip((s - a) @ u, 0.0, length)
        near = float(np.linalg.norm(a + lam * u - s))
        if far > L1 + L2 or near < abs(L1 - L2) + 1e-6:
            raise InvalidInputError(
                f"reach from {a.tolist()} to {b.tolist()} leaves the arm's workspace around the "
                f"shoulder {s.tolist()}: distances {near:.3f}..{far:.3f} m, reachable "
                f"{abs(L1 - L2):.3f}..{L1 + L2:.3f} m"
            )
        duration = length / speed

        def points_at(t: float) -> NDArray[np.float64]:
            tip = a + min(max(t - t_start, 0.0), duration) * speed * u
            elbow = _elbow(s, tip, L1, L2, down)
            wrist = elbow + dims.forearm * (tip - elbow) / L2
            return np.stack([s, elbow, wrist, tip])

        arm = cls(points_at, dims)
        arm.t_end = t_start + duration
        return arm

    # ------------------------------------------------------------ queries
    def points(self, t: float = 0.0) -> NDArray[np.float64]:
        """Shoulder, elbow, wrist, fingertip at time ``t`` (s), shape (4, 3), m."""
        return np.asarray(self._points_at(float(t)), dtype=float)

    def primitives(self, t: float = 0.0) -> list[tuple[coal.Capsule, pin.SE3]]:
        """The three capsules (upper arm, forearm, hand) and their world placements at ``t``."""
        s, e, w, f = self.points(t)
        hand_dir = (f - w) / self.dims.hand
        hand_end = f - self.dims.r_hand * hand_dir
        segments = ((s, e), (e, w), (w, hand_end))
        return [
            (cap, _segment_placement(p, q))
            for cap, (p, q) in zip(self._capsules, segments, strict=True)
        ]


def _segment_placement(p: NDArray, q: NDArray) -> pin.SE3:
    """Placement whose local z runs along ``q - p``, centred at the midpoint."""
    z = q - p
    n = np.linalg.norm(z)
    z = z / n if n > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.empty((3, 3))
    R[:, 0], R[:, 1], R[:, 2] = x, _cross(z, x), z
    return pin.SE3(R, 0.5 * (p + q))


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """Cross product of two 3-vectors (``np.cross`` costs ~20 us a call; this ~2 us)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _elbow(s: NDArray, tip: NDArray, L1: float, L2: float, down: NDArray) -> NDArray:
    """Elbow of a two-link chain (lengths L1, L2) from ``s`` to ``tip``, bent towards ``down``."""
    d_vec = tip - s
    d = float(np.linalg.norm(d_vec))
    n = d_vec / d
    along = (L1 * L1 - L2 * L2 + d * d) / (2.0 * d)
    radius = np.sqrt(max(L1 * L1 - along * along, 0.0))
    w = down - (down @ n) * n
    if np.linalg.norm(w) < 1e-9:  # reach line along `down`: bend sideways
        w = _cross(n, np.array([1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]))
    w = w / np.linalg.norm(w)
    return s + along * n + radius * w


def _vec3(v: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{name} must be three finite numbers (m), got {v!r}")
    return a


def _pose(v: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size != 5 or not np.all(np.isfinite(a)):
        raise InvalidInputError(f"a pose is five finite angles {POSE_NAMES} (rad), got {v!r}")
    return a


__all__ = ["POSE_NAMES", "WINTER_FRACTIONS", "ArmDimensions", "HumanArm", "pose_points"]
