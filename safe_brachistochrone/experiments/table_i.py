"""The paper's Table I in simulation: five stiffness laws, a free step, a clamped collision.

Section VI-A of the paper; the paper's table and its pattern, claim by claim,
are in :mod:`~safe_brachistochrone.experiments.table_i_pattern`.

The arm (:func:`~safe_brachistochrone.hardware.arm.load_arm`, McKibben joints of
:class:`~safe_brachistochrone.sim.simulator.ArmSimulator`) starts stretched out
horizontally at ``q = 0`` under the Arimoto controller (PD plus gravity
compensation, :class:`~safe_brachistochrone.control.free_motion.ArimotoController`).
The commanded stiffness is the column's law; the simulated McKibben pairs
realise torque and stiffness through their pressure dynamics and only within
their capacity, which is proportional to the total pressure (softer is weaker).

* **Free motion** (the paper's Fig. 9): the base yaw steps to ``q_ref``;
  nothing in the way, nothing seen, ``F_R = 0``. Overshoot (% of the step,
  of the stepped joint) and the mean configuration error
  ``mean_t ||q_ref - q(t)||`` (rad) over ``free_duration``.
* **Clamped collision** (Fig. 10): the shoulder lifts towards
  ``clamp_q_ref`` into a force sensor
  (:func:`~safe_brachistochrone.sim.contact.ForceSensor`, a penalty contact of
  2e4 N/m, the soft end of a force plate behind a thin pad, and 100 N s/m,
  about a third of critical damping for the lifting arm's 0.95 kg effective
  mass at the contact: the pad gives back about a third of the impact speed)
  fixed above the
  arm, short of the reference, so the arm hits it and then keeps pressing up
  (the controller still wants ``clamp_q_ref``). Peak contact force (N) and
  the impulse over the 3 s after the first contact (N s, the paper's
  ``Impulse_3sec``). The vision system sees the sensor: its C-obstacle
  (:func:`cforce.exact_c_obstacle`, with the shadow seen by the shipped
  default scene's camera, on a coarse grid, cached per process) feeds the
  static C-force :class:`cforce.StaticCForce`, whose ``|F_R|`` drives CF-VST.
  ``F_R`` is not added to the torque: in the paper's VST tests the
  obstacle-avoidance module is off (Sec. VI: "the obstacle avoidance module
  is not executed").

Why the clamp lifts the arm (the soft arm yields under gravity): see
:mod:`~safe_brachistochrone.experiments.table_i_pattern`.

Columns (the paper's Table I): MAX (100 %), MIN (68 %), V-VST (68-100 %),
CF-VSTa (68-100 %), CF-VSTb (30-100 %). Tuning, by rules rather than per
column (every number in :class:`Table1Setup`):

* Arimoto gains ``Kp = 80 N m/rad``, ``Kd = 8 N m s/rad`` on the yaw and the
  shoulder: the steps ask more torque than any stiffness can give, so
  acceleration, braking and clamping are all capacity-limited; at 100 % the
  yaw step overshoots 1.4 % (the paper's MAX: 1.48 %).
* V-VST's ``K1``: the injury bound the rest of the package plans with,
  ``sigma |qdot| <= K_sigma = 6 N m/s`` per joint (Eq. 1 with
  ``LinearSafety(K_sigma=6)``, as in the laws' comparison). The law is then
  at 68 % above 1.5 rad/s on the yaw (0.8 rad/s on the shoulder) and at 100 %
  only while the joint starts and stops. Its peak force comes out 0.80 of
  MAX's (the paper's 0.82), but it overshoots slightly more than MIN in the
  free step (8.1 % against 7.0 %; the paper's V-VST overshoots 7.5 % against
  MIN's 19.2 %): it starts stiff, so it is faster than MIN when it must brake
  with MIN's 68 %. The paper tuned its own ``K1``. Tuned instead to reach
  its floor just above the yaw step's top speed (``K_sigma = 0.68 sigma_max
  6.5 rad/s``, 26 N m/s on the yaw, four times the package's bound), V-VST
  overshoots less than MIN (6.2 % against 7.0 %), but it is still at 93 %
  stiffness when it hits and hits as hard as MAX (0.996 of its peak force,
  in a clamp by the yaw).
* CF-VST's ``K2``: it starts to soften once ``|F_R|`` exceeds ``F_soften``.
  The sensor's C-obstacle (with its shadow seen by the camera) lies within
  the C-force's cut-off radius (0.35 rad) of the start, so CF-VST softens as
  soon as the arm sets off towards the sensor.

Why the pattern comes out, physics rather than special cases: see
:mod:`~safe_brachistochrone.experiments.table_i_pattern`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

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
from safe_brachistochrone.experiments.one_joint import CompareScenario
from safe_brachistochrone.experiments.table_i_pattern import (
    METRICS,
    PAPER_TABLE_I,
    RATIO_METRICS,
    PatternClaim,
    pattern_sentences,
    ratios_to_max,
    table1_pattern,
)
from safe_brachistochrone.hardware.arm import Arm, load_arm
from safe_brachistochrone.sim.contact import ForceSensor
from safe_brachistochrone.sim.simulator import ArmSimulator, Command

COLUMNS = ("MAX", "MIN", "V-VST", "CF-VSTa", "CF-VSTb")

__all__ = [
    "COLUMNS",
    "METRICS",
    "PAPER_TABLE_I",
    "RATIO_METRICS",
    "ColumnRun",
    "LawController",
    "PatternClaim",
    "Table1Result",
    "Table1Setup",
    "clamped_column",
    "make_laws",
    "pattern_sentences",
    "ratios_to_max",
    "run_column",
    "sensor_body",
    "sensor_c_force",
    "sensor_c_obstacle",
    "table1",
    "table1_pattern",
]


@dataclass(frozen=True)
class Table1Setup:
    """Task, gains and scenario of the simulated Table I (SI units; module docstring).

    Attributes:
        q_ref: the free run's reference, rad (the base yaw stepped, the rest held).
        clamp_q_ref: the clamped run's reference, rad (the shoulder lifted, the
            rest held): the arm lifts into a sensor above it.
        Kp, Kd: Arimoto gains per joint, N m/rad and N m s/rad.
        K_sigma: V-VST's injury bound ``sigma |qdot| <= K_sigma`` per joint, N m/s:
            the linear bound of Eq. 1 that the rest of the package plans with
            (``LinearSafety(K_sigma=6)``, the laws' comparison of
            :class:`~safe_brachistochrone.experiments.one_joint.CompareScenario`).
        F_soften: CF-VST softens beyond this ``|F_R|``, N m.
        sensor_pitch: elevation of the sensor's centre seen from the shoulder, rad.
        sensor_distance: its distance from the shoulder axis, m.
        sensor_size: box edges, m (along the arm, across it, along the motion).
        sensor_stiffness, sensor_damping: penalty contact, N/m and N s/m.
        free_duration: length of the free run, s.
        clamp_window: impulse window after the impact, s (the paper: 3 s).
        approach_limit: the clamped run lasts this plus ``clamp_window``, s; a
            column that has not touched the sensor by then raises.
        grid_shape: cells of the C-obstacle grid over the joint limits.
        eps: safety margin of Eq. 2, m.
        K_S, radius: static C-force gain (N m per 1/rad) and cut-off (rad).
        physics_dt: the simulator's step, s.
        shoulder_height: height of the shoulder axis, m (the shipped arm's).
        safety_filter: the safety filter between each law and the actuators,
            under V-VST's bound ``K_sigma``
            (:class:`~safe_brachistochrone.control.filter_activity.FilterSettings`).
            Off by default: Table I is the paper's laws as they are. With it on
            (the ablation, ``table1 --filter``) every column keeps V-VST's bound
            over the actuators' whole range, so MIN and MAX are capped below
            their own stiffness while the arm is fast and the columns converge.
    """

    q_ref: tuple[float, ...] = (1.0, 0.0, 0.0)
    clamp_q_ref: tuple[float, ...] = (0.0, -1.0, 0.0)
    Kp: tuple[float, ...] = (80.0, 80.0, 15.0)
    Kd: tuple[float, ...] = (8.0, 8.0, 1.0)
    K_sigma: float = CompareScenario.K_sigma
    F_soften: float = 0.5
    sensor_pitch: float = 0.45
    sensor_distance: float = 0.55
    sensor_size: tuple[float, float, float] = (0.06, 0.12, 0.06)
    sensor_stiffness: float = 2e4
    sensor_damping: float = 100.0
    free_duration: float = 3.0
    clamp_window: float = 3.0
    approach_limit: float = 0.6
    grid_shape: tuple[int, int, int] = (12, 48, 12)
    eps: float = 0.02
    K_S: float = 0.5
    radius: float = 0.35
    physics_dt: float = 2.5e-4
    shoulder_height: float = 0.38
    safety_filter: FilterSettings = field(default_factory=lambda: FilterSettings(enabled=False))

    @property
    def clamp_joint(self) -> int:
        """The joint the clamped run moves (and presses with): the shoulder."""
        return int(np.argmax(np.abs(np.asarray(self.clamp_q_ref, dtype=float))))


@dataclass(frozen=True)
class ColumnRun:
    """One column's two runs (simulator trajectories) and its four figures.

    ``free`` is None (and its two figures NaN) for a column run by
    :func:`clamped_column` alone.
    """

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

    def figures(self) -> dict:
        """``{metric: {column: value}}`` for the four metrics of Table I."""
        return {
            key: {n: float(getattr(c, key)) for n, c in self.columns.items()} for key in METRICS
        }

    def to_json(self, with_paper: bool = True) -> dict:
        """The JSON of ``safe-brachistochrone table1``.

        ``{"columns", "overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns"}``,
        each keyed by column name; ``impact_time_s``; ``ratio_to_MAX`` (peak force
        and impulse over MAX's, when MAX is a column); ``pattern``, the paper's
        pattern claim by claim (:func:`table1_pattern`); and (``with_paper``)
        ``paper`` and ``paper_ratio_to_MAX``, the paper's Table I and its ratios.
        """
        out: dict = {"columns": list(self.columns), **self.figures()}
        out["impact_time_s"] = {n: float(c.impact_time) for n, c in self.columns.items()}
        if "MAX" in self.columns:
            out["ratio_to_MAX"] = ratios_to_max(out)
        out["pattern"] = [claim.to_json() for claim in table1_pattern(out)]
        out["safety_filter"] = {n: c.filter_activity for n, c in self.columns.items()}
        if with_paper:
            out["paper"] = PAPER_TABLE_I
            out["paper_ratio_to_MAX"] = ratios_to_max(PAPER_TABLE_I)
        return out


def sensor_body(setup: Table1Setup):
    """The force sensor: a contact body (simulator) and a ``(coal.Box, SE3)`` pair (vision).

    A box above the arm, its centre ``sensor_distance`` from the shoulder axis
    at the elevation ``sensor_pitch``, its faces square to the lifting arm.
    """
    c, s = np.cos(setup.sensor_pitch), np.sin(setup.sensor_pitch)
    r = setup.sensor_distance
    position = np.array([r * c, 0.0, setup.shoulder_height + r * s])
    rotation = pin.utils.rpyToMatrix(0.0, -setup.sensor_pitch, 0.0)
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
    K2 = setup.F_soften * arm.sigma_max / kp
    return {
        "MAX": MaxStiffness(arm),
        "MIN": MinStiffness(arm),
        "V-VST": VelocityVST.from_injury_bound(arm, K_sigma=setup.K_sigma, lo=0.68, hi=1.0),
        "CF-VSTa": CForceVST.variant_a(arm, K2=K2),
        "CF-VSTb": CForceVST.variant_b(arm, K2=K2),
    }


class LawController:
    """Arimoto torque and the law's stiffness; ``F_R`` from the C-force if one is given.

    The stiffness is the law's hook
    (:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.stiffness_at`), the law made
    for this run's motion (:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.for_motion`,
    from ``q = 0`` to ``q_ref``), with the C-force's fixed C-obstacle as the one perceived.
    Both go through the safety filter of ``setup.safety_filter`` before the
    actuators; its record is :attr:`activity`.
    """

    def __init__(
        self, arm: Arm, setup: Table1Setup, law: StiffnessLaw, cforce=None, q_ref=None
    ) -> None:
        self.q_ref = np.array(setup.q_ref if q_ref is None else q_ref, dtype=float)
        self.arimoto = ArimotoController(
            arm, self.q_ref, Kp=np.array(setup.Kp), Kd=np.array(setup.Kd)
        )
        self.law = law.for_motion(np.zeros(arm.nq), self.q_ref)
        self.cforce = cforce
        self.occupied = None if cforce is None else cforce.occupied
        self.zero = np.zeros(arm.nq)
        K_sigma = np.full(arm.nq, float(setup.K_sigma))  # V-VST's bound, the filter's, N m/s
        self.safety = FilterStage.for_arm(arm, K_sigma, setup.safety_filter)

    @property
    def activity(self) -> dict:
        """What the safety filter did so far (``FilterActivity.as_dict``), and what the law
        counted (:meth:`~safe_brachistochrone.control.laws.StiffnessLaw.figures`, MPC-VST's)
        under ``"mpc"`` when it counts anything."""
        record, figures = self.safety.activity.as_dict(), self.law.figures()
        return record if figures is None else {**record, "mpc": figures}

    def __call__(self, t: float, q: np.ndarray, qdot: np.ndarray) -> Command:
        """The command at ``t`` (s) for the state ``(q, qdot)`` (rad, rad/s)."""
        tau = self.arimoto(t, q, qdot).tau
        F_R = self.zero if self.cforce is None else self.cforce.force(q)
        sigma = self.law.stiffness_at(t, q, qdot, F_R, self.occupied)
        if (plan := self.law.set_point_at(t)) is not None:  # a planning law's motion
            tau = plan.torque(tau, self.q_ref, self.arimoto.Kp, self.arimoto.Kd)
        tau, sigma = self.safety(tau, sigma, qdot)
        return Command(tau=tau, sigma=sigma)


def run_column(arm: Arm, setup: Table1Setup, name: str, law: StiffnessLaw, cforce) -> ColumnRun:
    """Both runs of one column and its four figures."""
    q0 = np.zeros(arm.nq)
    q_ref = np.asarray(setup.q_ref, dtype=float)
    free_sim = ArmSimulator(arm, joint_model="mckibben", physics_dt=setup.physics_dt)
    free_control = LawController(arm, setup, law, None)
    free = free_sim.run(q0, setup.free_duration, free_control)
    moved = np.abs(q_ref - q0) > 1e-9
    overshoot = float(np.max(free.overshoot(q_ref)[moved]))
    mean_error = float(np.mean(np.linalg.norm(free.q - q_ref, axis=1)))
    clamped = clamped_column(arm, setup, name, law, cforce)
    activity = {"free": free_control.activity, "clamped": clamped.filter_activity["clamped"]}
    return replace(
        clamped,
        free=free,
        overshoot_pct=overshoot,
        mean_error_rad=mean_error,
        filter_activity=activity,
    )


def clamped_column(arm: Arm, setup: Table1Setup, name: str, law: StiffnessLaw, cforce) -> ColumnRun:
    """The clamped run alone: the arm lifts into the sensor and keeps pressing.

    Returns a :class:`ColumnRun` without its free run (``free`` None, its
    figures NaN).

    Raises:
        InvalidInputError: the arm did not touch the sensor within
            ``setup.approach_limit`` s.
    """
    body, _ = sensor_body(setup)
    clamp_sim = ArmSimulator(
        arm, joint_model="mckibben", physics_dt=setup.physics_dt, contacts=[body]
    )
    duration = setup.approach_limit + setup.clamp_window
    controller = LawController(arm, setup, law, cforce, q_ref=setup.clamp_q_ref)
    clamped = clamp_sim.run(np.zeros(arm.nq), duration, controller)
    touching = np.nonzero(clamped.contact_force[:, 0] > 0)[0]
    impact = float(clamped.t[touching[0]]) if touching.size else math.inf
    if impact > setup.approach_limit:
        raise InvalidInputError(
            f"{name}: the arm did not touch the force sensor within approach_limit = "
            f"{setup.approach_limit} s (first contact at {impact} s); move it onto the path"
        )
    return ColumnRun(
        name=name,
        law=law,
        free=None,
        clamped=clamped,
        overshoot_pct=math.nan,
        mean_error_rad=math.nan,
        peak_force_N=float(clamped.peak_contact_force()[0]),
        impulse_3s_Ns=float(clamped.impulse(setup.clamp_window)[0]),
        impact_time=impact,
        filter_activity={"free": None, "clamped": controller.activity},
    )


def table1(
    setup: Table1Setup | None = None,
    arm: Arm | None = None,
    columns: Sequence[str] = COLUMNS,
    progress: bool = False,
    free_run: bool = True,
) -> Table1Result:
    """Simulate Table I (module docstring): every column's free and clamped runs.

    ``progress`` reports the columns on standard error (:mod:`cforce.progress`);
    ``free_run=False`` runs the clamped collisions alone (the overshoot and
    mean error are then NaN).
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
        run = run_column if free_run else clamped_column
        result.columns[name] = run(arm, setup, name, laws[name], cforce if needs_vision else None)
    return result
