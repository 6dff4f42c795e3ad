"""What a closed-loop run returns: the logs, the contact measures, the summary for a campaign.

:class:`ClosedLoopResult` is one run (Sec. VI-C), :class:`TrialSummary` its
small picklable digest that a campaign
(:mod:`safe_brachistochrone.experiments.campaign`) collects, and
:func:`contact_metrics` the peak force, impulse and HIC of one contact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.intrusion import Intrusion
from safe_brachistochrone.closed_loop.outcome import Outcome
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.injury.head_injury import hic

STANDARD_GRAVITY = 9.80665  # m/s^2, to express accelerations in g for HIC


@dataclass(frozen=True)
class TrialSummary:
    """What one closed-loop trial reports to the campaign (small, picklable, JSON-ready).

    The enums of the run are stored by their names (``.value``), as the JSON prints them.

    Attributes:
        index: trial number within the campaign.
        method: C-force method (``static``, ``cog``, ``md``, ``pd``).
        law: stiffness law name.
        fault: name of the injected fault (``none`` without one).
        fallback: whether the degraded-perception fallback was enabled.
        speed: the person's hand speed, m/s.
        outcome: ``reached``, ``collided``, ``stalled_balance``,
            ``target_unreachable`` or ``timeout`` (:class:`Outcome` values).
        collided: the arm touched the person (Coal distance < 0 at some step).
        min_distance: smallest true distance arm-person, m (negative: penetration).
        peak_force: largest contact force magnitude, N (0 without contact).
        impulse: integral of the contact force over the 3 s after first contact, N s.
        hic: HIC of the contact (0 without contact; ``nan`` if not computed).
        reached: the target was reached.
        time_to_target: s, ``nan`` if not reached.
        sim_time: simulated time, s.
        wall_time_s: wall time of the trial, s.
        detection_delay: fault start to the watchdog's first alarm, s (``nan``: none).
        max_sigma_speed: largest ``sigma |qdot|`` over joints and time, N m/s
            (the paper's linear injury measure, Eq. 1).
        failure: the first failure mode declared (``stalled_balance``,
            ``target_unreachable``), also when the run went on; ``""`` for none.
        filter_enabled: the safety filter sat between the law and the actuators.
        filter_active_fraction: control steps where it changed the command.
        filter_torque_change_max, filter_torque_change_mean: its largest
            torque change over the joints of a step, maximum and mean over the
            steps, N m.
        filter_stiffness_change_max: its largest stiffness change, N m/rad.
        mpc_resolves, mpc_fallbacks: MPC-VST's re-solves and those that left their joint
            on V-VST, failed or late (0 for the other laws).
        mpc_resolve_ms_median, mpc_resolve_ms_p99: their CPU time, ms (``nan`` without).
    """

    index: int
    method: str
    law: str
    fault: str
    fallback: bool
    speed: float
    outcome: str
    collided: bool
    min_distance: float
    peak_force: float
    impulse: float
    hic: float
    reached: bool
    time_to_target: float
    sim_time: float
    wall_time_s: float
    detection_delay: float = math.nan
    max_sigma_speed: float = math.nan
    failure: str = ""
    filter_enabled: bool = True
    filter_active_fraction: float = math.nan
    filter_torque_change_max: float = math.nan
    filter_torque_change_mean: float = math.nan
    filter_stiffness_change_max: float = math.nan
    mpc_resolves: int = 0
    mpc_fallbacks: int = 0
    mpc_resolve_ms_median: float = math.nan
    mpc_resolve_ms_p99: float = math.nan

    def to_dict(self) -> dict:
        """The summary as a JSON-ready dictionary (field name to value)."""
        return asdict(self)


@dataclass(frozen=True)
class ClosedLoopResult:
    """One closed-loop run, logged at every control step.

    Arrays have one row per control step: ``t`` (s), ``q``, ``qdot`` (rad,
    rad/s), ``tau_C``, ``F_R``, ``tau`` (N m), ``sigma`` (N m/rad),
    ``distance`` (Coal's true distance arm-person, m), ``degraded`` (the
    watchdog's alarm), ``fallback`` (fallback acting), ``contact_force``
    (N, magnitude of the force of each of the person's capsules, upper arm,
    forearm, hand, computed with the simulator's contact model). Scalars
    summarise: ``peak_force`` is the largest force on one capsule, ``impulse``
    the sum over capsules of the impulse over ``impulse_window`` after each
    one's first contact, ``hic`` the largest over capsules. The per-joint
    arrays have one column per joint; ``tau`` and ``sigma`` are the command
    sent to the actuators, after the safety filter, whose activity over the
    run is ``filter_activity``
    (:meth:`~safe_brachistochrone.control.filter_activity.FilterActivity.as_dict`).
    ``mpc`` holds MPC-VST's figures when it ran
    (:meth:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw.figures`), else it is empty.
    """

    method: Method
    law: Law
    fault: str
    fallback_enabled: bool
    intrusion: Intrusion
    outcome: Outcome
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau_C: np.ndarray
    F_R: np.ndarray
    tau: np.ndarray
    sigma: np.ndarray
    distance: np.ndarray
    degraded: np.ndarray
    fallback: np.ndarray
    contact_force: np.ndarray
    q_target: np.ndarray
    reached_at: float
    min_distance: float
    peak_force: float
    impulse: float
    hic: float
    detection_delay: float
    wall_time_s: float
    frames: int
    grid: object = None
    failure: Outcome | None = None
    failure_at: float = math.nan
    occupied_snapshots: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)
    filter_activity: dict = field(default_factory=dict)
    mpc: dict = field(default_factory=dict)

    def occupied_at(self, t: float) -> np.ndarray | None:
        """The C-obstacle (bool, grid shape) of the last frame captured at or before ``t`` (s)."""
        best = None
        for stamp, packed in self.occupied_snapshots:
            if stamp <= t + 1e-12:
                best = packed
        if best is None or self.grid is None:
            return None
        n = int(np.prod(self.grid.shape))
        return np.unpackbits(best, count=n).astype(bool).reshape(self.grid.shape)

    @property
    def collided(self) -> bool:
        """The arm touched the person (true distance below zero, or contact force)."""
        return bool(self.min_distance < 0.0 or self.peak_force > 0.0)

    @property
    def reached(self) -> bool:
        return not math.isnan(self.reached_at)

    @property
    def sim_time(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def summary(self, index: int = 0) -> TrialSummary:
        """The campaign's :class:`TrialSummary` of this run (trial number ``index``)."""
        sigma_speed = np.abs(self.sigma * self.qdot)
        return TrialSummary(
            index=index,
            method=Method(self.method).value,
            law=Law(self.law).value,
            fault=self.fault,
            fallback=self.fallback_enabled,
            speed=self.intrusion.speed,
            outcome=Outcome(self.outcome).value,
            collided=self.collided,
            min_distance=self.min_distance,
            peak_force=self.peak_force,
            impulse=self.impulse,
            hic=self.hic,
            reached=self.reached,
            time_to_target=self.reached_at,
            sim_time=self.sim_time,
            wall_time_s=self.wall_time_s,
            detection_delay=self.detection_delay,
            max_sigma_speed=float(sigma_speed.max()) if sigma_speed.size else math.nan,
            failure=Outcome(self.failure).value if self.failure else "",
            **self._filter_summary(),
            **self._mpc_summary(),
        )

    def _mpc_summary(self) -> dict:
        """MPC-VST's figures of :class:`TrialSummary` (zero and nan when it did not run)."""
        m = self.mpc
        return {
            "mpc_resolves": int(m.get("resolves", 0)),
            "mpc_fallbacks": int(m.get("fallbacks", 0)),
            "mpc_resolve_ms_median": float(m.get("resolve_ms_median", math.nan)),
            "mpc_resolve_ms_p99": float(m.get("resolve_ms_p99", math.nan)),
        }

    def _filter_summary(self) -> dict:
        """The safety filter's figures of :class:`TrialSummary` (nan without a record)."""
        a = self.filter_activity
        return {
            "filter_enabled": bool(a.get("enabled", False)),
            "filter_active_fraction": a.get("active_fraction", math.nan),
            "filter_torque_change_max": a.get("torque_change_max_Nm", math.nan),
            "filter_torque_change_mean": a.get("torque_change_mean_Nm", math.nan),
            "filter_stiffness_change_max": a.get("stiffness_change_max_Nm_per_rad", math.nan),
        }


def filter_figures(trials: Sequence[TrialSummary]) -> dict:
    """How the safety filter acted over ``trials``: runs with it on, the mean and largest
    fraction of control steps it changed, its largest stiffness (N m/rad) and torque (N m)
    change."""
    on = [t for t in trials if t.filter_enabled]
    active = [t.filter_active_fraction for t in on]
    return {
        "runs_with_filter": len(on),
        "active_fraction_mean": float(np.mean(active)) if on else None,
        "active_fraction_max": max(active) if on else None,
        "stiffness_change_max_Nm_per_rad": max(t.filter_stiffness_change_max for t in on)
        if on
        else None,
        "torque_change_max_Nm": max(t.filter_torque_change_max for t in on) if on else None,
    }


def mpc_trial_figures(trials: Sequence[TrialSummary]) -> dict:
    """MPC-VST over ``trials``: the runs it drove, their re-solves and fallbacks (failed or
    late re-solves), and the median and largest of their median and p99 re-solve CPU
    times, ms (``None`` without an MPC-VST run)."""
    runs = [t for t in trials if t.law == Law.MPC_VST.value]
    med = [t.mpc_resolve_ms_median for t in runs]
    p99 = [t.mpc_resolve_ms_p99 for t in runs]
    return {
        "runs": len(runs),
        "resolves": sum(t.mpc_resolves for t in runs),
        "fallbacks": sum(t.mpc_fallbacks for t in runs),
        "resolve_ms_median": float(np.median(med)) if runs else None,
        "resolve_ms_p99_max": max(p99) if runs else None,
    }


def contact_metrics(
    t: np.ndarray, force: np.ndarray, window: float, body_mass: float
) -> tuple[float, float, float]:
    """Peak force (N), impulse over ``window`` s after first contact (N s), HIC of one contact.

    ``force`` is the magnitude of the contact force on the body, N, sampled at ``t`` (s).
    HIC (:func:`safe_brachistochrone.injury.head_injury.hic`) uses the acceleration
    ``F / body_mass`` of a free body part of the region's effective mass
    (ISO/TS 15066): the person's motion is prescribed in the
    simulation, so this is the acceleration the contact force would give the
    struck part, an estimate.
    """
    force = np.asarray(force, dtype=float)
    if force.size == 0 or not np.any(force > 0):
        return 0.0, 0.0, 0.0
    first = int(np.argmax(force > 0))
    sel = (t >= t[first]) & (t <= t[first] + window)
    if np.count_nonzero(sel) < 2:
        return float(force.max()), 0.0, 0.0
    impulse = float(np.trapezoid(force[sel], t[sel]))
    hic_value = float(hic(t[sel], force[sel] / body_mass / STANDARD_GRAVITY)[0])
    return float(force.max()), impulse, hic_value
