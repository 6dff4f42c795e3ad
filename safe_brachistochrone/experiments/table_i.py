"""The paper's Table I in simulation: five stiffness laws, a free step, a clamped collision.

Section VI-A of the paper.

The arm (:func:`~safe_brachistochrone.hardware.arm.load_arm`, McKibben joints of
:class:`~safe_brachistochrone.sim.simulator.ArmSimulator`) starts stretched out
horizontally at ``q = 0`` and the Arimoto controller (PD plus gravity
compensation, :class:`~safe_brachistochrone.control.free_motion.ArimotoController`)
steps the base yaw to ``q_ref``. The commanded stiffness is the column's
law; the simulated McKibben pairs realise torque and stiffness through their
pressure dynamics and only within their capacity (softer is weaker).

* **Free motion** (the paper's Fig. 9): nothing in the way, nothing seen,
  ``F_R = 0``. Overshoot (% of the step, of the stepped joint) and the mean
  configuration error ``mean_t ||q_ref - q(t)||`` (rad) over ``free_duration``.
* **Clamped collision** (Fig. 10): a force sensor
  (:func:`~safe_brachistochrone.sim.contact.ForceSensor`, a penalty contact of
  2e4 N/m, the soft end of a force plate behind a thin pad) stands on the
  forearm's path, short of the reference, so the arm hits it and then keeps
  pressing (the controller still wants ``q_ref``). Peak contact force (N) and
  the impulse over the 3 s after the first contact (N s, the paper's
  ``Impulse_3sec``). The vision system sees the sensor: its C-obstacle
  (:func:`cforce.exact_c_obstacle`, with the shadow seen by the shipped
  default scene's camera, on a coarse grid, cached per process) feeds the
  static C-force :class:`cforce.StaticCForce`, whose ``|F_R|`` drives CF-VST.
  ``F_R`` is not added to the torque: in the paper's VST tests the
  obstacle-avoidance module is off (Sec. VI: "the obstacle avoidance module
  is not executed").

Columns (the paper's Table I): MAX (100 %), MIN (68 %), V-VST (68-100 %),
CF-VSTa (68-100 %), CF-VSTb (30-100 %). Tuning, by rules rather than per
column (every number in :class:`Table1Setup`):

* Arimoto gains of the yaw ``Kp = 80 N m/rad``, ``Kd = 8 N m s/rad``: the step
  asks more torque than any stiffness can give, so acceleration, braking and
  clamping are all capacity-limited; at 100 % it overshoots 1.4 % (the
  paper's MAX: 1.48 %).
* V-VST's ``K1``: the law reaches its 68 % floor at ``v_design = 6.5 rad/s``
  (``K_sigma = 0.68 sigma_max v_design`` per joint), just above the step's
  top speed at 100 % (6.2 rad/s). It is then at 100 % below 4.4 rad/s and
  soft over the fast part of the step, and never quite at its floor. This
  choice matters and is a choice: with the floor at the top speed itself
  (6.2 rad/s) V-VST overshoots as much as MIN (7.0 % both); with it at
  7.5 rad/s V-VST overshoots 3.5 % but is still at 100 % when it hits the
  sensor, so it hits exactly as hard as MAX.
* CF-VST's ``K2``: it starts to soften once ``|F_R|`` exceeds ``F_soften``.
  The sensor's C-obstacle begins 0.28 rad of yaw ahead of the start (about
  15 cm at the forearm, less its margin ``eps``), inside the C-force's
  cut-off radius (0.35 rad), so CF-VST softens as soon as the arm sets off
  towards the sensor (``|F_R|`` passes 0.5 N m after 0.02 rad).

Why the pattern comes out (physics, not special cases): the softer the
joint, the less torque it has to brake, so it overshoots and lags more
(MIN); V-VST is soft only while fast, which is when it starts braking, so
it overshoots between MAX and MIN. The peak force at the impact is mostly
the link's momentum against the sensor's spring (the muscles cannot change
their pressures within the impact), so it falls with the speed at impact: a
joint that softened on the way (CF-VST seeing the sensor) has less torque to
accelerate and arrives slower. Afterwards the clamped joint stops, V-VST
stiffens back to 100 % and presses with its full capacity like MAX, while
CF-VST, inside the sensor's C-obstacle, stays soft and presses with 68 % (a)
or 30 % (b) of it. The simulated forces are larger than the paper's (about
350 N against 176 N for MAX: the yaw arrives at about 5 rad/s); the pattern,
not the numbers, is what a simulation of a chosen arm can reproduce.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from cforce.cobstacle.exact import exact_c_obstacle
from cforce.forces import StaticCForce
from cforce.grid import CGrid
from cforce.progress import track
from cforce.scene.scene_file import load_scene
from safe_brachistochrone.control.filter_activity import FilterSettings, FilterStage
from safe_brachistochrone.control.free_motion import ArimotoController
from safe_brachistochrone.control.laws import (
    CForceVST,
    MaxStiffness,
    MinStiffness,
    StiffnessLaw,
    VelocityVST,
)
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import Arm, load_arm
from safe_brachistochrone.sim.contact import ForceSensor
from safe_brachistochrone.sim.simulator import ArmSimulator, Command

COLUMNS = ("MAX", "MIN", "V-VST", "CF-VSTa", "CF-VSTb")

PAPER_TABLE_I = {
    "overshoot_pct": {"MAX": 1.48, "MIN": 19.17, "V-VST": 7.47, "CF-VSTa": 1.48, "CF-VSTb": 1.48},
    "mean_error_rad": {"MAX": 0.11, "MIN": 0.19, "V-VST": 0.11, "CF-VSTa": 0.11, "CF-VSTb": 0.11},
    "peak_force_N": {
        "MAX": 175.67,
        "MIN": 124.08,
        "V-VST": 143.17,
        "CF-VSTa": 146.95,
        "CF-VSTb": 104.92,
    },
    "impulse_3s_Ns": {
        "MAX": 20.54,
        "MIN": 12.19,
        "V-VST": 20.78,
        "CF-VSTa": 10.61,
        "CF-VSTb": 0.99,
    },
}
"""Table I of the paper (measured on the real arm), for side-by-side display."""


@dataclass(frozen=True)
class Table1Setup:
    """Task, gains and scenario of the simulated Table I (SI units; module docstring).

    Attributes:
        q_ref: the reference, rad (base yaw stepped, the rest held).
        Kp, Kd: Arimoto gains per joint, N m/rad and N m s/rad.
        v_design: the speed at which V-VST reaches its floor, rad/s.
        F_soften: CF-VST softens beyond this ``|F_R|``, N m.
        sensor_yaw: yaw angle of the sensor's centre seen from the base, rad.
        sensor_distance: its distance from the yaw axis, m.
        sensor_size: box edges, m.
        sensor_stiffness, sensor_damping: penalty contact, N/m and N s/m.
        free_duration: length of the free run, s.
        clamp_window: impulse window after the impact, s (the paper: 3 s).
        grid_shape: cells of the C-obstacle grid over the joint limits.
        eps: safety margin of Eq. 2, m.
        K_S, radius: static C-force gain (N m per 1/rad) and cut-off (rad).
        physics_dt: the simulator's step, s.
        safety_filter: the safety filter between each law and the actuators,
            under V-VST's bound ``K_sigma = 0.68 sigma_max v_design``
            (:class:`~safe_brachistochrone.control.filter_activity.FilterSettings`:
            on by default; ``enabled=False`` gives the paper's unfiltered columns).
    """

    q_ref: tuple[float, ...] = (1.0, 0.0, 0.0)
    Kp: tuple[float, ...] = (80.0, 40.0, 15.0)
    Kd: tuple[float, ...] = (8.0, 3.0, 1.0)
    v_design: float = 6.5
    F_soften: float = 0.5
    sensor_yaw: float = 0.45
    sensor_distance: float = 0.55
    sensor_size: tuple[float, float, float] = (0.06, 0.06, 0.12)
    sensor_stiffness: float = 2e4
    sensor_damping: float = 50.0
    free_duration: float = 3.0
    clamp_window: float = 3.0
    grid_shape: tuple[int, int, int] = (48, 12, 12)
    eps: float = 0.02
    K_S: float = 0.5
    radius: float = 0.35
    physics_dt: float = 2.5e-4
    shoulder_height: float = 0.38
    safety_filter: FilterSettings = field(default_factory=FilterSettings)


@dataclass(frozen=True)
class ColumnRun:
    """One column's two runs (simulator trajectories) and its four figures."""

    name: str
    law: StiffnessLaw
    free: object
    clamped: object
    overshoot_pct: float
    mean_error_rad: float
    peak_force_N: float
    impulse_3s_Ns: float
    impact_time: float
    filter_activity: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Table1Result:
    """The simulated Table I: columns in order, and each column's runs.

    Its figures (the paper's Figs. 9 and 10) are drawn by
    :func:`safe_brachistochrone.plotting.table1.plot_table1`.
    """

    setup: Table1Setup
    columns: dict[str, ColumnRun] = field(default_factory=dict)

    def to_json(self, with_paper: bool = True) -> dict:
        """The JSON of ``safe-brachistochrone table1``.

        ``{"columns", "overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns"}``,
        each keyed by column name, plus ``impact_time_s`` and (``with_paper``) ``paper``.
        """
        names = list(self.columns)
        out: dict = {"columns": names}
        for key in ("overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns"):
            out[key] = {n: float(getattr(self.columns[n], key)) for n in names}
        out["impact_time_s"] = {n: float(self.columns[n].impact_time) for n in names}
        out["safety_filter"] = {n: self.columns[n].filter_activity for n in names}
        if with_paper:
            out["paper"] = PAPER_TABLE_I
        return out


def sensor_body(setup: Table1Setup):
    """The force sensor: a contact body (simulator) and a ``(coal.Box, SE3)`` pair (vision)."""
    c, s = np.cos(setup.sensor_yaw), np.sin(setup.sensor_yaw)
    position = np.array(
        [setup.sensor_distance * c, setup.sensor_distance * s, setup.shoulder_height]
    )
    rotation = pin.utils.rpyToMatrix(0.0, 0.0, setup.sensor_yaw)
    body = ForceSensor(
        position,
        size=setup.sensor_size,
        stiffness=setup.sensor_stiffness,
        damping=setup.sensor_damping,
        rotation=rotation,
    )
    primitive = (coal.Box(*setup.sensor_size), pin.SE3(rotation, position))
    return body, primitive


@functools.lru_cache(maxsize=8)
def sensor_c_obstacle(arm_name: str, setup: Table1Setup) -> tuple[np.ndarray, CGrid]:
    """The sensor's exact C-obstacle seen by the default scene's camera, and its grid."""
    arm = load_arm(arm_name)
    grid = CGrid(arm.model.lowerPositionLimit, arm.model.upperPositionLimit, setup.grid_shape)
    camera = load_scene("default").camera
    _, primitive = sensor_body(setup)
    occupied = exact_c_obstacle(
        arm.model, arm.collision_model, camera, [primitive], grid, eps=setup.eps
    )
    occupied.setflags(write=False)
    return occupied, grid


def sensor_c_force(arm: Arm, setup: Table1Setup):
    """The static C-force of the sensor's C-obstacle seen by the default camera (cached)."""
    occupied, grid = sensor_c_obstacle(arm.name, setup)
    if not occupied.any():
        raise InvalidInputError(
            "the force sensor's C-obstacle is empty: it is out of the arm's reach"
        )
    force = StaticCForce(grid, K_S=setup.K_S, radius=setup.radius)
    force.observe(occupied, 0.0)
    return force


def make_laws(arm: Arm, setup: Table1Setup) -> dict[str, StiffnessLaw]:
    """The five columns' laws (module docstring for the tuning rules)."""
    kp = np.array([a.stiffness_per_pressure for a in arm.actuators])
    K_sigma = _K_sigma(arm, setup)
    K2 = setup.F_soften * arm.sigma_max / kp
    return {
        "MAX": MaxStiffness(arm),
        "MIN": MinStiffness(arm),
        "V-VST": VelocityVST.from_injury_bound(arm, K_sigma=K_sigma, lo=0.68, hi=1.0),
        "CF-VSTa": CForceVST.variant_a(arm, K2=K2),
        "CF-VSTb": CForceVST.variant_b(arm, K2=K2),
    }


def _K_sigma(arm: Arm, setup: Table1Setup) -> np.ndarray:
    """V-VST's injury bound, the columns' (module docstring), N m/s per joint."""
    return 0.68 * arm.sigma_max * setup.v_design


class LawController:
    """Arimoto torque and the law's stiffness; ``F_R`` from the C-force if one is given.

    Both go through the safety filter of ``setup.safety_filter`` before the
    actuators; its record is :attr:`activity`.
    """

    def __init__(self, arm: Arm, setup: Table1Setup, law: StiffnessLaw, cforce=None) -> None:
        self.arimoto = ArimotoController(
            arm, np.array(setup.q_ref), Kp=np.array(setup.Kp), Kd=np.array(setup.Kd)
        )
        self.law = law
        self.cforce = cforce
        self.zero = np.zeros(arm.nq)
        self.safety = FilterStage.for_arm(arm, _K_sigma(arm, setup), setup.safety_filter)

    @property
    def activity(self) -> dict:
        """What the safety filter did so far (``FilterActivity.as_dict``)."""
        return self.safety.activity.as_dict()

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> Command:
        """The command at ``t`` (s) for the state ``(q, qdot)`` (rad, rad/s)."""
        tau = self.arimoto(t, q, qdot).tau
        F_R = self.zero if self.cforce is None else self.cforce.force(q)
        tau, sigma = self.safety(tau, self.law.stiffness(qdot, F_R), qdot)
        return Command(tau=tau, sigma=sigma)


def run_column(
    arm: Arm,
    setup: Table1Setup,
    name: str,
    law: StiffnessLaw,
    cforce,
    clamp_duration: float | None = None,
) -> ColumnRun:
    """Both runs of one column and its figures."""
    q0 = np.zeros(arm.nq)
    q_ref = np.asarray(setup.q_ref, dtype=float)
    free_sim = ArmSimulator(arm, joint_model="mckibben", physics_dt=setup.physics_dt)
    free_control = LawController(arm, setup, law, None)
    free = free_sim.run(q0, setup.free_duration, free_control)
    moved = np.abs(q_ref - q0) > 1e-9
    overshoot = float(np.max(free.overshoot(q_ref)[moved]))
    mean_error = float(np.mean(np.linalg.norm(free.q - q_ref, axis=1)))
    body, _ = sensor_body(setup)
    clamp_sim = ArmSimulator(
        arm, joint_model="mckibben", physics_dt=setup.physics_dt, contacts=[body]
    )
    duration = clamp_duration if clamp_duration is not None else _clamp_duration(free, setup)
    clamp_control = LawController(arm, setup, law, cforce)
    clamped = clamp_sim.run(q0, duration, clamp_control)
    force = clamped.contact_force[:, 0]
    touching = np.nonzero(force > 0)[0]
    if touching.size == 0:
        raise InvalidInputError(
            f"{name}: the arm never touched the force sensor in {duration} s; move it onto the path"
        )
    impact = float(clamped.t[touching[0]])
    return ColumnRun(
        name=name,
        law=law,
        free=free,
        clamped=clamped,
        overshoot_pct=overshoot,
        mean_error_rad=mean_error,
        peak_force_N=float(clamped.peak_contact_force()[0]),
        impulse_3s_Ns=float(clamped.impulse(setup.clamp_window)[0]),
        impact_time=impact,
        filter_activity={"free": free_control.activity, "clamped": clamp_control.activity},
    )


def _clamp_duration(free, setup: Table1Setup) -> float:
    """Long enough for the arm to reach the sensor's angle (as in the free run) plus the window."""
    yaw = free.q[:, 0]
    past = np.nonzero(yaw >= setup.sensor_yaw - 0.1)[0]
    t_reach = float(free.t[past[0]]) if past.size else setup.free_duration
    return t_reach + setup.clamp_window + 0.05


def table1(
    setup: Table1Setup | None = None,
    arm: Arm | None = None,
    columns: Sequence[str] = COLUMNS,
    progress: bool = False,
) -> Table1Result:
    """Simulate Table I (module docstring): every column's free and clamped runs.

    ``progress`` reports the columns on standard error (:mod:`cforce.progress`).
    """
    setup = Table1Setup() if setup is None else setup
    arm = load_arm() if arm is None else arm
    unknown = [c for c in columns if c not in COLUMNS]
    if unknown:
        raise InvalidInputError(f"unknown columns {unknown}; available: {', '.join(COLUMNS)}")
    laws = make_laws(arm, setup)
    cforce = sensor_c_force(arm, setup)
    result = Table1Result(setup=setup)
    iterator = columns
    if progress:
        iterator = track(columns, "Table I", "column")
    for name in iterator:
        needs_vision = name.startswith("CF-VST")
        result.columns[name] = run_column(
            arm, setup, name, laws[name], cforce if needs_vision else None
        )
    return result
