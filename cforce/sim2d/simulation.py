"""The 2-D C-space simulator of the paper's Section V.

A point (the configuration ``q`` of a 2-dof arm, rad) runs a point-to-point
task while an elliptic C-obstacle, static or moving
(:class:`~cforce.sim2d.ellipse.EllipseObstacle`), shares the C-space. The
avoidance algorithm (one of the C-forces of :mod:`cforce.forces`) is told the
obstacle only every ``Delta t`` seconds, as a frame rasterised onto a
:class:`~cforce.grid.CGrid`; the last frame holds in between (paper, Section
V: "the obstacle avoidance algorithm knows the real position of the
C-Obstacle only every Delta t seconds").

Dynamics. The point has unit inertia, so torque is acceleration (rad/s^2).
The free-motion controller is a saturated attractor: it tracks the reference
velocity ``v_ref = sat(kp (target - q), max_speed)`` with
``tau_C = kd (v_ref - qdot)``. The applied acceleration is
``tau = tau_C + F_R(q, qdot, t)`` (paper, Section III), limited in norm to
``max_acceleration``; the velocity is then limited in norm to ``max_speed``
(the point's mobility) and the state advanced by semi-implicit Euler at the
control period ``dt``.

Stopping. The run stops when ``|q - target| <= tolerance`` (reached), when
the true, continuous ellipse contains ``q`` at a control instant (collided),
or at ``time_limit``. With ``through_collisions`` a collision is recorded and
the run goes on, as if the point could pass through the obstacle: its least
clearance is then how deep the C-force let it in (rad), the measure of a
collision that is not a graze.

Everything the paper calls user-customised (start, target, mobility, the
ellipse's axes, pose and motion, ``Delta t``, gains) is a field of
:class:`~cforce.sim2d.scenario.Scenario`, loaded from TOML by
:func:`~cforce.sim2d.scenario.load_scenario`. The figures are drawn by
:mod:`cforce.plotting.sim2d`.

Metrics (:class:`SimResult`):

* ``min_clearance``: least signed distance (rad) from ``q`` to the true
  ellipse over the run (negative after a collision).
* ``path_length``: length (rad) of the travelled path.
* ``smoothness``: integrated squared jerk ``int |d^3 q/dt^3|^2 dt``
  (rad^2/s^5), the jerk being the finite difference, over one control
  period, of the acceleration actually applied (after both limits). It
  depends on ``dt`` (a jump of the acceleration by ``a`` adds ``a^2/dt``), so
  compare runs at one ``dt``.
* ``direction_changes``: direction reversals, counted per velocity
  component with hysteresis: a component reverses when its sign flips
  between values beyond ``+-reversal_speed`` (default 5 % of ``max_speed``),
  summed over components.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from cforce.errors import InvalidInputError
from cforce.forces import CForce
from cforce.forces.method import Method
from cforce.sim2d.scenario import Scenario, load_scenario

__all__ = ["SimResult", "add_noise", "compare", "count_reversals", "simulate"]


@dataclass(frozen=True)
class SimResult:
    """One simulated run, with its trajectory, forces, frames and metrics.

    Attributes:
        scenario: the scenario run.
        method: the C-force used (static, cog, md, pd).
        t: control instants (s), shape ``(n,)``.
        q, qdot, qddot: configuration (rad), velocity (rad/s) and applied
            acceleration (rad/s^2) at each instant, shape ``(n, 2)``
            (``qddot[k] = (qdot[k+1] - qdot[k]) / dt``, after both limits; the
            last row repeats the one before).
        force: the C-force ``F_R`` (rad/s^2) at each instant, shape ``(n, 2)``.
        clearance: signed distance (rad) from ``q`` to the true ellipse.
        frame_times: the instants (s) frames were told to the C-force, ``(m,)``.
        frame_poses: the true obstacle pose at each frame: ``(x, y, angle)``, ``(m, 3)``.
        frames: the rasterised frames (with noise), shape ``(m, *grid.shape)``.
        collided, reached: how the run ended (both false: time limit); both
            true only when run ``through_collisions`` (the point entered the
            obstacle, went on and reached the target).
        time_to_target: time (s) the target was reached, ``None`` if not.
    """

    scenario: Scenario
    method: str
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qdot: NDArray[np.float64]
    qddot: NDArray[np.float64]
    force: NDArray[np.float64]
    clearance: NDArray[np.float64]
    frame_times: NDArray[np.float64]
    frame_poses: NDArray[np.float64]
    frames: NDArray[np.bool_]
    collided: bool
    reached: bool
    time_to_target: float | None

    @property
    def min_clearance(self) -> float:
        """Least signed distance (rad) to the true ellipse over the run."""
        return float(self.clearance.min())

    @property
    def path_length(self) -> float:
        """Length (rad) of the travelled path."""
        return float(np.sum(np.linalg.norm(np.diff(self.q, axis=0), axis=1)))

    @property
    def smoothness(self) -> float:
        """Integrated squared jerk (rad^2/s^5); lower is smoother (see the module docstring)."""
        if len(self.t) < 3:
            return 0.0
        acc = self.qddot[:-1]
        jerk = np.diff(acc, axis=0) / self.scenario.dt
        return float(np.sum(jerk**2) * self.scenario.dt)

    @property
    def direction_changes(self) -> int:
        """Velocity-component sign reversals beyond the hysteresis band (module docstring)."""
        eps = self.scenario.reversal_speed
        eps = 0.05 * self.scenario.max_speed if eps is None else eps
        return sum(count_reversals(self.qdot[:, k], eps) for k in range(self.q.shape[1]))

    def metrics(self) -> dict[str, Any]:
        """The figures printed by ``cforce sim2d --json``."""
        return {
            "scenario": self.scenario.name,
            "method": self.method,
            "collided": self.collided,
            "reached": self.reached,
            "time_to_target": self.time_to_target,
            "min_clearance": self.min_clearance,
            "path_length": self.path_length,
            "smoothness": self.smoothness,
            "direction_changes": self.direction_changes,
        }


def count_reversals(v: NDArray[np.float64], eps: float) -> int:
    """Sign flips of ``v`` between values beyond ``+-eps`` (values inside the band are ignored)."""
    s = np.sign(v[np.abs(v) > eps])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def add_noise(frame: NDArray[np.bool_], p: float, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Flip each boundary cell (occupied next to free, or the reverse) with probability ``p``."""
    if p == 0:
        return frame
    boundary = ndimage.binary_dilation(frame) & ~ndimage.binary_erosion(frame)
    flips = boundary & (rng.random(frame.shape) < p)
    return frame ^ flips


@dataclass
class _Log:
    """What :func:`simulate` records at each control instant and at each frame."""

    t: list[float] = field(default_factory=list)
    q: list[NDArray[np.float64]] = field(default_factory=list)
    qdot: list[NDArray[np.float64]] = field(default_factory=list)
    qddot: list[NDArray[np.float64]] = field(default_factory=list)
    force: list[NDArray[np.float64]] = field(default_factory=list)
    frame_times: list[float] = field(default_factory=list)
    frame_poses: list[list[float]] = field(default_factory=list)
    frames: list[NDArray[np.bool_]] = field(default_factory=list)

    def frame(self, sc: Scenario, cforce: CForce, t: float, rng: np.random.Generator) -> None:
        """Rasterise the true obstacle at ``t`` (s), add the noise, tell ``cforce``, record it."""
        ob = sc.obstacle
        frame = add_noise(ob.rasterise(sc.grid, t, sc.inflate), sc.flip_probability, rng)
        cforce.observe(frame, t)
        c, a = ob.pose(t)
        self.frame_times.append(t)
        self.frame_poses.append([c[0], c[1], a])
        self.frames.append(frame)


def _command(
    sc: Scenario, q: NDArray[np.float64], qd: NDArray[np.float64], F: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The applied acceleration ``kd (v_ref - qdot) + F_R`` (rad/s^2), limited in norm."""
    v_ref = sc.kp * (sc.target - q)
    nv = np.linalg.norm(v_ref)
    if nv > sc.max_speed:
        v_ref *= sc.max_speed / nv
    u = sc.kd * (v_ref - qd) + F
    nu = np.linalg.norm(u)
    if nu > sc.max_acceleration:
        u *= sc.max_acceleration / nu
    return u


def _speed_limited(sc: Scenario, qd: NDArray[np.float64]) -> NDArray[np.float64]:
    """``qd`` (rad/s) scaled down to the point's speed limit when beyond it."""
    nv = np.linalg.norm(qd)
    if nv > sc.max_speed:
        qd *= sc.max_speed / nv
    return qd


def _as_scenario(scenario: Scenario | str | Path) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def simulate(
    scenario: Scenario | str | Path,
    method: Method | str = Method.STATIC,
    force: CForce | None = None,
    through_collisions: bool = False,
) -> SimResult:
    """Run ``scenario`` with the C-force ``method`` (or a ready ``force`` object).

    With ``through_collisions`` the run does not stop at the first contact
    (``collided`` still records it; see the module docstring).

    Frame ``k`` is observed at the first control instant at or after
    ``k delta_t`` (exactly at it when ``delta_t`` is a multiple of ``dt``);
    between frames the last one holds. A ``method`` name that is not one of
    :class:`~cforce.forces.method.Method` raises InvalidInputError.
    """
    sc = _as_scenario(scenario)
    method = Method.parse(method)
    cforce = sc.make_force(method) if force is None else force
    if cforce.grid != sc.grid:
        raise InvalidInputError(
            f"the force's grid {cforce.grid!r} is not the scenario's {sc.grid!r}"
        )
    rng = np.random.default_rng(sc.seed)
    n_max = int(np.floor(sc.time_limit / sc.dt + 1e-9))
    next_frame = 0.0
    q, qd = sc.start.copy(), np.zeros(2)
    log = _Log()
    collided = reached = False
    t_reach = None
    for k in range(n_max + 1):
        t = round(k * sc.dt, 12)
        if t >= next_frame - 1e-9 * sc.dt:
            next_frame += sc.delta_t
            log.frame(sc, cforce, t, rng)
        F = cforce.force(q, qd, t)
        u = _command(sc, q, qd, F)
        log.t.append(t)
        log.q.append(q.copy())
        log.qdot.append(qd.copy())
        log.force.append(F)
        if not collided and bool(sc.obstacle.contains(q, t)[0]):
            collided = True
            if not through_collisions:
                break
        if np.linalg.norm(sc.target - q) <= sc.tolerance:
            reached, t_reach = True, t
            break
        if k == n_max:
            break
        qd_next = _speed_limited(sc, qd + u * sc.dt)
        log.qddot.append((qd_next - qd) / sc.dt)  # the acceleration actually applied
        qd = qd_next
        q = q + qd * sc.dt
    label = method.value if force is None else type(force).__name__
    return _result(sc, label, log, collided, reached, t_reach)


def _result(
    sc: Scenario, label: str, log: _Log, collided: bool, reached: bool, t_reach: float | None
) -> SimResult:
    """The :class:`SimResult` of a finished run from its log."""
    t_arr = np.array(log.t)
    q_arr = np.array(log.q)
    qdds = log.qddot
    qdd = np.array(qdds + ([qdds[-1]] if qdds else [np.zeros(2)]))
    return SimResult(
        scenario=sc,
        method=label,
        t=t_arr,
        q=q_arr,
        qdot=np.array(log.qdot),
        qddot=qdd,
        force=np.array(log.force),
        clearance=sc.obstacle.signed_distance(q_arr, t_arr),
        frame_times=np.array(log.frame_times),
        frame_poses=np.array(log.frame_poses),
        frames=np.array(log.frames),
        collided=collided,
        reached=reached,
        time_to_target=t_reach,
    )


def compare(
    scenario: Scenario | str | Path, methods: Iterable[Method | str] = tuple(Method)
) -> dict[str, SimResult]:
    """Run ``scenario`` with each method; results by method name (``"static"``, ...)."""
    sc = _as_scenario(scenario)
    chosen = [Method.parse(m) for m in methods]
    return {m.value: simulate(sc, m) for m in chosen}
