"""A person's intrusion into the arm's task: the hand reaches in, holds, and withdraws.

The paper's experiment VI-C has "a human [entering] the task space during the
task execution" with the hand (Fig. 12). An :class:`Intrusion` is that event
as plain data (picklable, so a campaign can ship it to a worker): the
fingertip moves on a straight line from ``start`` to ``target`` at ``speed``,
arriving at ``t_arrive``, holds for ``hold`` seconds, then retraces its path
at the same speed. :meth:`Intrusion.human` builds the
:class:`cforce.scene.human.HumanArm` (three capsules) that the camera sees and the
simulator collides with.

:func:`sample_intrusions` draws intrusions from a seeded distribution around
the arm's path (the distribution is stated in its docstring).

Body regions and contact stiffness: ISO/TS 15066
(upper arm 30 N/mm, lower arm 40 N/mm, hand 75 N/mm); contact damping gives
the damping ratio :data:`CONTACT_DAMPING_RATIO` with the region's effective
mass (upper arm 3 kg, lower arm 2 kg, hand 0.6 kg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from cforce.scene.human import ArmDimensions, HumanArm
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.ground_truth import TrueDistance
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import load_arm

#: ISO/TS 15066 regions of the person's three capsules: (name, stiffness N/m, effective mass kg).
PERSON_CONTACT_PARTS = (("upper_arm", 30e3, 3.0), ("forearm", 40e3, 2.0), ("hand", 75e3, 0.6))
CONTACT_DAMPING_RATIO = 0.1
#: Smallest horizontal distance (m) of a sampled hand target from the base axis.
MIN_RADIUS = 0.2


@dataclass(frozen=True)
class Intrusion:
    """The person's hand reaching into the workspace (SI units, world frame).

    Attributes:
        start: fingertip at rest before the reach, m.
        target: where the fingertip stops, m.
        speed: fingertip speed along the line, m/s.
        t_arrive: time the fingertip reaches ``target``, s.
        hold: time it stays there before withdrawing, s (``inf``: stays).
        height: the person's body height, m (sets the segment lengths).
    """

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    speed: float
    t_arrive: float
    hold: float = 1.0
    height: float = 1.75

    def __post_init__(self) -> None:
        for name in ("start", "target"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(float(x)) for x in v):
                raise InvalidInputError(
                    f"Intrusion.{name} must be three finite coordinates (m), got {v!r}"
                )
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise InvalidInputError(
                f"Intrusion.speed must be a positive speed (m/s), got {self.speed!r}"
            )
        if not math.isfinite(self.t_arrive):
            raise InvalidInputError(f"Intrusion.t_arrive must be finite (s), got {self.t_arrive!r}")
        if not self.hold >= 0:
            raise InvalidInputError(f"Intrusion.hold must be >= 0 s, got {self.hold!r}")
        if self.length == 0:
            raise InvalidInputError("Intrusion.start and target coincide")

    @property
    def length(self) -> float:
        """Length of the reach, m."""
        return float(np.linalg.norm(np.subtract(self.target, self.start)))

    @property
    def t_start(self) -> float:
        """Time the hand starts moving in, s (may be negative: already moving at 0)."""
        return self.t_arrive - self.length / self.speed

    @property
    def t_leave(self) -> float:
        """Time the hand starts withdrawing, s."""
        return self.t_arrive + self.hold

    @property
    def t_end(self) -> float:
        """Time the hand is back at ``start``, s (``inf`` if it never withdraws)."""
        return self.t_leave + self.length / self.speed

    def fingertip(self, t: float) -> np.ndarray:
        """Fingertip position at time ``t`` (s), m."""
        a, b = np.asarray(self.start), np.asarray(self.target)
        return a + self._progress(t) * (b - a)

    def fingertip_speed(self, t: float) -> float:
        """Fingertip speed at time ``t`` (s), m/s."""
        moving = self.t_start < t < self.t_arrive or self.t_leave < t < self.t_end
        return self.speed if moving else 0.0

    def _progress(self, t: float) -> float:
        """Fraction of the path covered at ``t``: 0 at ``start``, 1 at ``target``."""
        duration = self.length / self.speed
        if t <= self.t_leave:
            return min(max((t - self.t_start) / duration, 0.0), 1.0)
        return min(max(1.0 - (t - self.t_leave) / duration, 0.0), 1.0)

    def human(self):
        """The :class:`cforce.scene.human.HumanArm` performing this intrusion.

        The reach is :meth:`HumanArm.reaching` (two-link inverse kinematics,
        elbow hanging down, the shoulder behind ``start``); the withdrawal
        replays it backwards in time.
        """
        dims = ArmDimensions.from_height(self.height)
        reach = HumanArm.reaching(self.start, self.target, self.speed, self.t_start, dims=dims)
        duration = self.length / self.speed

        def points_at(t: float) -> np.ndarray:
            return reach.points(self.t_start + self._progress(t) * duration)

        human = HumanArm(points_at, dims)
        human.t_end = self.t_end
        return human


def planned_points(config: ClosedLoopConfig, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shoulder, elbow and tool positions (m) of the arm at its reference at time ``t`` (s).

    The reference is the closed loop's minimum-jerk set point
    (:meth:`safe_brachistochrone.closed_loop.config.TaskConfig.reference`): where
    the arm will be if nothing pushes it away.
    """
    arm = load_arm(config.task.arm)
    model, data = arm.model, arm.model.createData()
    pin.framesForwardKinematics(model, data, config.task.reference(t))
    tool = data.oMf[model.getFrameId("tool")].translation.copy()
    return data.oMi[2].translation.copy(), data.oMi[3].translation.copy(), tool


def sample_intrusions(
    rng: np.random.Generator,
    n: int,
    config: ClosedLoopConfig | None = None,
    speed_range: tuple[float, float] = (0.05, 1.0),
) -> list[Intrusion]:
    """``n`` intrusions into the arm's task, drawn from ``rng`` (a seeded Generator).

    The distribution, for the task of ``config`` (a
    :class:`~safe_brachistochrone.closed_loop.config.ClosedLoopConfig`; default its defaults):

    * the hand starts from rest at ``t >= 0``: the arrival time ``t_arrive``
      is uniform in ``[0.5, task.move_time + 0.5]`` s (the arm on its way) or, if
      later, the reach's duration plus a uniform ``[0, 0.3]`` s (a slow hand
      arrives late, when the arm is parked at its target);
    * the fingertip's target aims at the arm: a point on the arm's axis at its
      reference configuration at ``t_arrive`` (the forearm with probability
      0.75, else the upper arm, uniformly along the outer 80 % of the link),
      moved by a uniform random offset of at most 0.12 m in a uniformly drawn
      direction, and kept at least 0.1 m above the table; targets closer than
      :data:`MIN_RADIUS` (0.2 m) to the base's vertical axis are redrawn:
      the turret and the shoulder sit there, and no motion of the arm can
      move them away from a hand that presses on them;
    * the hand comes from outside: the reach direction is the outward
      horizontal radial direction at the target, turned by a uniform
      ``[-0.6, 0.6]`` rad in azimuth and ``[-0.2, 0.6]`` rad in elevation,
      over a length uniform in ``[0.25, 0.42]`` m;
    * the speed is uniform in ``speed_range`` (m/s); the hold uniform in ``[0.5, 2.0]`` s.

    Draws that the human arm model cannot reach, or whose person starts
    closer than 0.15 m to the arm, are redrawn.
    """
    config = ClosedLoopConfig() if config is None else config
    lo, hi = speed_range
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise InvalidInputError(f"speed_range must satisfy 0 < lo <= hi (m/s), got {speed_range!r}")
    if n < 0:
        raise InvalidInputError(f"n must be >= 0, got {n}")
    out: list[Intrusion] = []
    while len(out) < n:
        speed = float(rng.uniform(lo, hi))
        length = float(rng.uniform(0.25, 0.42))
        t_arrive = float(rng.uniform(0.5, config.task.move_time + 0.5))
        t_arrive = max(t_arrive, length / speed + float(rng.uniform(0.0, 0.3)))
        shoulder, elbow, tool = planned_points(config, t_arrive)
        a, b = (elbow, tool) if rng.random() < 0.75 else (shoulder, elbow)
        on_arm = a + rng.uniform(0.2, 1.0) * (b - a)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        target = on_arm + rng.uniform(0.0, 0.12) * direction
        target[2] = max(target[2], 0.1)
        if math.hypot(target[0], target[1]) < MIN_RADIUS:
            continue  # on the turret or the shoulder: no motion of the arm can clear it
        azimuth = math.atan2(target[1], target[0]) + rng.uniform(-0.6, 0.6)
        elevation = rng.uniform(-0.2, 0.6)
        u = np.array(
            [
                math.cos(elevation) * math.cos(azimuth),
                math.cos(elevation) * math.sin(azimuth),
                math.sin(elevation),
            ]
        )
        start = target + length * u
        intrusion = Intrusion(
            start=tuple(start),
            target=tuple(target),
            speed=speed,
            t_arrive=t_arrive,
            hold=float(rng.uniform(0.5, 2.0)),
        )
        try:
            human = intrusion.human()
        except InvalidInputError:
            continue
        if _initial_distance(config, human) < 0.15:
            continue
        out.append(intrusion)
    return out


def _initial_distance(config: ClosedLoopConfig, human) -> float:
    """True distance (m) between the arm at ``q0`` and the person at ``t = 0``."""
    arm = load_arm(config.task.arm)
    return TrueDistance(arm.model, arm.collision_model)(
        np.asarray(config.task.q0, dtype=float), human.primitives(0.0)
    )[0]


def contact_parameters() -> list[tuple[str, float, float]]:
    """``(name, stiffness N/m, damping N s/m)`` of the person's three capsules (ISO/TS 15066)."""
    return [
        (name, k, 2.0 * CONTACT_DAMPING_RATIO * math.sqrt(k * m))
        for name, k, m in PERSON_CONTACT_PARTS
    ]
