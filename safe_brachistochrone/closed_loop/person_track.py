"""The person's capsule placements of a whole run, computed at once on the control ticks.

A closed-loop run asks for the person's three capsules (upper arm, forearm,
hand) at every control tick: for the true distance, the simulator's contact
broad phase and the camera. :meth:`cforce.scene.human.HumanArm.primitives`
answers one time at a time (inverse kinematics of the elbow and three
placements, about 40 small NumPy calls). :class:`PersonTrack` computes the
same placements for every tick ``k * control_dt`` of the run in a few
vectorised operations, following the same formulas:

* the fingertip moves on the line of :class:`~safe_brachistochrone.closed_loop.intrusion.Intrusion`
  by its progress (0 at ``start``, 1 at ``target``), the shoulder fixed behind
  ``start`` at 40 % of the arm's reach (:meth:`HumanArm.reaching`);
* the elbow from two-link inverse kinematics, bent towards world ``-z``;
* each capsule's local z along its segment, centred at the segment's midpoint.

The test suite holds the track to ``HumanArm.primitives`` (to 1e-12 m and
1e-12 in the rotations) at every tick of sampled intrusions; off the ticks
(the simulator's ``t +- h`` for a contact's velocity) the person is asked directly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from cforce.scene.human import ArmDimensions

__all__ = ["PersonTrack"]

#: The direction an elbow hangs (world frame), as :meth:`HumanArm.reaching`'s default.
ELBOW_DOWN = np.array([0.0, 0.0, -1.0])


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _elbows(s: np.ndarray, tip: np.ndarray, L1: float, L2: float) -> np.ndarray:
    """Elbow positions (n, 3) of two-link chains from ``s`` to each ``tip`` row, bent down."""
    d_vec = tip - s
    d = np.linalg.norm(d_vec, axis=1, keepdims=True)
    n = d_vec / d
    along = (L1 * L1 - L2 * L2 + d * d) / (2.0 * d)
    radius = np.sqrt(np.maximum(L1 * L1 - along * along, 0.0))
    w = ELBOW_DOWN - (n @ ELBOW_DOWN)[:, None] * n
    side = np.linalg.norm(w, axis=1) < 1e-9  # reach line along "down": bend sideways
    if np.any(side):
        helper = np.where(
            np.abs(n[side, :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
        )
        w[side] = np.cross(n[side], helper)
    return s + along * n + radius * _unit_rows(w)


def _placements(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (n, 3, 3) whose local z runs along ``q - p`` and the midpoints (n, 3)."""
    z = q - p
    length = np.linalg.norm(z, axis=1, keepdims=True)
    z = np.where(length > 0, z / np.where(length > 0, length, 1.0), np.array([0.0, 0.0, 1.0]))
    helper = np.where(np.abs(z[:, :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    x = _unit_rows(np.cross(helper, z))
    R = np.stack([x, np.cross(z, x), z], axis=2)
    return R, 0.5 * (p + q)


class PersonTrack:
    """The person's capsule placements at the ticks ``k * dt``, ``k = 0 .. n - 1``.

    Args:
        intrusion: the :class:`~safe_brachistochrone.closed_loop.intrusion.Intrusion`.
        dt: the tick, s (the control step).
        n: number of ticks.
    """

    def __init__(self, intrusion, dt: float, n: int) -> None:
        self.dt = float(dt)
        self.n = int(n)
        dims = ArmDimensions.from_height(intrusion.height)
        a = np.asarray(intrusion.start, dtype=float)
        b = np.asarray(intrusion.target, dtype=float)
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        L1, L2 = dims.upper_arm, dims.forearm + dims.hand
        s = a - 0.4 * (L1 + L2) * u
        duration = length / intrusion.speed
        t = np.arange(self.n) * self.dt
        progress = np.where(
            t <= intrusion.t_leave,
            np.clip((t - intrusion.t_start) / duration, 0.0, 1.0),
            np.clip(1.0 - (t - intrusion.t_leave) / duration, 0.0, 1.0),
        )
        t_reach = intrusion.t_start + progress * duration
        travel = np.minimum(np.maximum(t_reach - intrusion.t_start, 0.0), duration)
        tip = a + (travel * intrusion.speed)[:, None] * u
        elbow = _elbows(s, tip, L1, L2)
        wrist = elbow + dims.forearm * (tip - elbow) / L2
        hand_end = tip - dims.r_hand * (tip - wrist) / dims.hand
        shoulder = np.broadcast_to(s, tip.shape)
        segments = ((shoulder, elbow), (elbow, wrist), (wrist, hand_end))
        parts = [_placements(p, q) for p, q in segments]
        self.rotations = np.stack([R for R, _ in parts], axis=1)  # (n, 3, 3, 3)
        self.translations = np.stack([c for _, c in parts], axis=1)  # (n, 3, 3)

    def tick(self, t: float) -> int | None:
        """The tick ``k`` with ``k * dt == t`` exactly (``None``: ``t`` is off the ticks)."""
        k = int(round(t / self.dt))
        return k if 0 <= k < self.n and k * self.dt == t else None

    def placements(self, k: int) -> list[pin.SE3]:
        """The three capsules' world placements at tick ``k``."""
        R, p = self.rotations[k], self.translations[k]
        return [pin.SE3(R[j], p[j]) for j in range(R.shape[0])]
