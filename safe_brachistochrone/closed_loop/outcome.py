"""The outcome of a closed-loop run, decided from the controller's view (paper, Sec. VI-B and VI-C).

``reached``, ``collided``, ``stalled_balance`` (the repulsive force balancing
the controller: the arm holds still away from its target, the paper's first
"undesired stability condition") and ``target_unreachable`` (the target inside
the C-obstacle: the second), or ``timeout``. See :mod:`safe_brachistochrone.closed_loop.run`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from safe_brachistochrone.closed_loop.config import MonitorConfig


class Outcome(StrEnum):
    """How a closed-loop run ended (its ``.value`` is the name printed in JSON)."""

    REACHED = "reached"
    COLLIDED = "collided"
    STALLED_BALANCE = "stalled_balance"
    TARGET_UNREACHABLE = "target_unreachable"
    TIMEOUT = "timeout"


@dataclass
class OutcomeMonitor:
    """Decides a run's outcome from the controller's view (see the module docstring).

    Attributes:
        config: the thresholds (:class:`MonitorConfig`).
        q_target: the target configuration, rad.
        person_t_end: when the person has withdrawn, s (``inf``: never).
    """

    config: MonitorConfig
    q_target: np.ndarray
    person_t_end: float
    reached_at: float = math.nan
    contact_at: float = math.nan
    outcome: Outcome | None = None
    failure: Outcome | None = None
    failure_at: float = math.nan
    _slow_since: float = math.nan
    _blocked_since: float = math.nan
    _best_error: float = math.inf
    _best_at: float = 0.0

    @property
    def reached(self) -> bool:
        """The target was reached at some time (``reached_at`` is set)."""
        return not math.isnan(self.reached_at)

    def update(
        self,
        t: float,
        q,
        qdot,
        F_R,
        tau_pd,
        target_occupied: bool,
        in_contact: bool,
        scene_static: bool = True,
    ) -> Outcome | None:
        """Feed one control step; return the settled outcome, or ``None`` while running.

        ``scene_static``: the perceived C-obstacle has not changed over the last
        ``stall_time`` (a moving person may still clear the way or come closer,
        so the failure modes are only declared in a static scene).
        """
        c = self.config
        if in_contact and math.isnan(self.contact_at):
            self.contact_at = t
        if not math.isnan(self.contact_at):
            if t >= self.contact_at + c.after_contact:
                self.outcome = Outcome.COLLIDED
            return self.outcome
        err = float(np.linalg.norm(q - self.q_target))
        speed = float(np.linalg.norm(qdot))
        if err < self._best_error - c.progress_min:
            self._best_error, self._best_at = err, t
        if err < c.reach_tol and speed < c.reach_speed:
            if math.isnan(self.reached_at):
                self.reached_at = t
            if (
                t >= self.person_t_end
                or t >= self.reached_at + 1.0
                and math.isinf(self.person_t_end)
            ):
                self.outcome = Outcome.REACHED
            return self.outcome
        if speed < c.stall_speed and err > c.stall_error:
            if math.isnan(self._slow_since):
                self._slow_since = t
        else:
            self._slow_since = math.nan
        if target_occupied:
            if math.isnan(self._blocked_since):
                self._blocked_since = t
        else:
            self._blocked_since = math.nan
        stalled = not math.isnan(self._slow_since) and t - self._slow_since >= c.stall_time
        no_progress = t - self._best_at >= c.progress_time and err > c.stall_error
        blocked = not math.isnan(self._blocked_since) and t - self._blocked_since >= c.stall_time
        if not scene_static:
            return None
        failure = None
        if blocked and (stalled or no_progress):
            failure = Outcome.TARGET_UNREACHABLE
        elif stalled and np.linalg.norm(F_R) >= c.balance_ratio * np.linalg.norm(tau_pd):
            failure = Outcome.STALLED_BALANCE
        if failure is not None and self.failure is None:
            self.failure, self.failure_at = failure, t
        if failure is not None and c.stop_on_failure:
            self.outcome = failure
        return self.outcome
