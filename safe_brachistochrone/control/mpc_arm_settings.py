"""The settings of MPC-VST on the arm (:class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`).

:class:`MPCArmSettings` holds the re-solve period, each joint's horizon, the plans' margin,
the bound's tightening near the person, the rest band and the cold retries; :class:`Deadline`
whether the measured CPU time of a re-solve decides that it is late. All units SI; the
rules they set are in :mod:`~safe_brachistochrone.control.mpc_arm`'s docstring.
"""

from __future__ import annotations

from dataclasses import dataclass

from cforce import checks
from cforce.choices import Choice
from safe_brachistochrone.errors import InvalidInputError

__all__ = ["Deadline", "MPCArmSettings"]


class Deadline(Choice):
    """Whether the measured CPU time of a re-solve decides if it is late.

    ``NONE`` (the default): no re-solve is made late by the clock, so a run does not depend
    on the machine's load (each re-solve's CPU time is still measured and reported, and the
    re-solves over the period's budget are counted, ``over_budget``). ``MEASURED``: a
    re-solve that ends beyond the period's budget is late (its joint stays on V-VST), and an
    overrun keeps its joint on V-VST, not re-solved, until the CPU time spent has passed in
    simulated time (``busy_until``; those joint-periods are counted, ``busy_periods``).
    """

    NONE = "none"
    MEASURED = "measured"

    @classmethod
    def what(cls) -> str:
        return "MPC-VST deadline"


@dataclass(frozen=True)
class MPCArmSettings:
    """The arm's MPC-VST (module docstring; SI units).

    Attributes:
        period: re-solve period, s.
        N, substeps, sqp_iterations: each joint's horizon
            (:class:`~safe_brachistochrone.control.mpc.MPCProblem`).
        margin: the plans' bound is ``margin K_j`` (the cap keeps ``K_j``): 0.995 leaves
            0.5 % for the move of the nodes from the warm start's path to the new plan's
            and for the solvers' constraint tolerance (IPOPT's 1e-4 on ``sigma qdot / K``),
            so that a converged plan passes the check at its own nodes.
        near, near_fraction: the bound falls to ``near_fraction K_j`` within ``near`` rad
            (C-space) of the perceived C-obstacle.
        deadline: :class:`Deadline`, whether the clock makes a re-solve late.
        budget: CPU time (s) a period's re-solves may take; ``None``: the period.
        stop_horizon: no re-solve once a plan has less than this left, s.
        band, v_band: a joint within ``band`` of its goal (rad) and slower than ``v_band``
            (rad/s), its plan ended, is at rest there: not re-solved.
        inertia_tolerance: relative change of the link inertia that rebuilds a horizon.
        cold_retry: a joint without an accepted plan tries a cold solve at most this often, s.
        iterate_terminal: a failed re-solve's iterate that misses rest at the goal by less
            than this (scaled, :data:`~safe_brachistochrone.control.mpc.TERMINAL`'s units)
            is the next warm start; else the last accepted plan stays it. 1.0 (a miss of
            one ``v_scale`` or one radian at most) is a choice, not derived: an iterate that
            far off is still a better start than a plan a period old.
        cold_after: after this many failed re-solves in a row the joint starts again
            from a cold solve.
        track: whether the law gives the controller its plans' motion to follow (the
            angle, speed and link torque of
            :meth:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw.set_point_at`) while no
            person is perceived, re-solving from the last plan shifted in time; ``False``:
            the stiffness alone, the cascade's torque.
    """

    period: float = 0.02
    N: int = 20
    substeps: int = 2
    sqp_iterations: int = 4
    margin: float = 0.995
    near: float = 0.35
    near_fraction: float = 0.5
    deadline: Deadline = Deadline.NONE
    budget: float | None = None
    stop_horizon: float = 0.04
    band: float = 0.05
    v_band: float = 0.05
    inertia_tolerance: float = 0.1
    cold_retry: float = 0.5
    iterate_terminal: float = 1.0
    cold_after: int = 5
    track: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "deadline", Deadline.parse(self.deadline))
        for name in ("N", "substeps", "sqp_iterations", "cold_after"):
            checks.positive_int(name, getattr(self, name))
        if self.N < 2:
            raise InvalidInputError(f"MPCArmSettings needs N >= 2 intervals, got N = {self.N}")
        if self.budget is not None:
            checks.positive("budget", self.budget, "s")
        for name in ("stop_horizon", "cold_retry"):
            checks.nonnegative(name, getattr(self, name), "s")
        checks.positive("iterate_terminal", self.iterate_terminal)
        ok = self.period > 0 and 0 < self.margin <= 1 and 0 < self.near_fraction <= 1
        if not (ok and self.near > 0 and min(self.band, self.v_band, self.inertia_tolerance) > 0):
            raise InvalidInputError(
                f"need period > 0, 0 < margin <= 1, 0 < near_fraction <= 1 and near, band, "
                f"v_band, inertia_tolerance > 0, got {self.period} s, {self.margin}, "
                f"{self.near_fraction}, {self.near} rad, {self.band} rad, {self.v_band} rad/s, "
                f"{self.inertia_tolerance}"
            )
