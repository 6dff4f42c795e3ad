"""The safety filter between a law and the actuators of an experiment, and what it did.

Every experiment's controller computes a torque (its free-motion controller,
plus the C-force's torque where it has one) and its law's stiffness, then
hands both to a :class:`FilterStage` before the actuators: the stage runs the
:class:`~safe_brachistochrone.control.safety_filter.SafetyFilter` of the
experiment's injury bound (or, switched off for an ablation, passes the
command through) and counts in a :class:`FilterActivity` how often and by
how much it changed the command.

In the experiments the filter keeps the law's stiffness whenever it is safe:
its cost weighs a stiffness change :attr:`FilterSettings.stiffness_priority`
times a torque change of the same share of its range, so that its answer is
the law's stiffness capped by the injury bound at the measured speed (and
kept in the actuators' range), and the torque clipped to the capacity
``c sigma`` at that stiffness. The default weights of
:class:`~safe_brachistochrone.control.safety_filter.SafetyFilter` (both
terms equal) would instead stiffen a joint beyond its law's choice to give
it torque, and so change the law under test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cforce import checks
from safe_brachistochrone.control.filter_result import ACTIVE_TOLERANCE, FilterResult, FilterSolver
from safe_brachistochrone.control.safety_filter import SafetyFilter
from safe_brachistochrone.errors import InvalidInputError


@dataclass(frozen=True)
class FilterSettings:
    """Whether and how an experiment's safety filter acts.

    Attributes:
        enabled: the filter sits between the law and the actuators (default);
            ``False`` passes the command through (the ablation).
        stiffness_priority: the weight of a stiffness change over that of a
            torque change, each normalised by its range (``sigma_hi`` and
            ``c sigma_hi``); large: the law's stiffness is kept where safe.
        solver: the closed form (default) or OSQP.
    """

    enabled: bool = True
    stiffness_priority: float = 1e12
    solver: FilterSolver = FilterSolver.CLOSED_FORM

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool | np.bool_):
            raise InvalidInputError(
                f"enabled must be True or False, got {self.enabled!r}", name="enabled"
            )
        checks.positive("stiffness_priority", self.stiffness_priority)
        object.__setattr__(self, "solver", FilterSolver.parse(self.solver))

    def make_filter(self, arm, K_sigma) -> SafetyFilter:
        """The filter of ``arm`` under ``sigma |qdot| <= K_sigma`` (N m/s, per joint or one),
        over the actuators' whole stiffness range."""
        c, hi = arm.torque_per_stiffness, arm.sigma_max
        return SafetyFilter(
            arm.sigma_min,
            hi,
            c,
            K_sigma=K_sigma,
            weight_tau=1.0 / (c * hi) ** 2,
            weight_sigma=self.stiffness_priority / hi**2,
            solver=self.solver,
        )


class FilterActivity:
    """How often and by how much a filter changed the commands of a run.

    Args:
        filt: the run's filter, or ``None`` when it is switched off (then
            every step counts and none is active).
    """

    def __init__(self, filt: SafetyFilter | None) -> None:
        self.filter = filt
        self.steps = 0
        self.active_steps = 0
        self.stiffness_steps = 0
        self.unmet_steps = 0
        self.fallbacks = 0
        self.tau_max = self.tau_sum = 0.0
        self.sigma_max = self.sigma_sum = 0.0
        self.seconds = 0.0
        self._sigma_tol = 0.0 if filt is None else float(ACTIVE_TOLERANCE * filt.sigma_hi.max())

    def add(self, result: FilterResult | None) -> None:
        """Count one control step (``None``: the filter is off)."""
        self.steps += 1
        if result is None:
            return
        self.active_steps += bool(result.active)
        self.stiffness_steps += result.sigma_change > self._sigma_tol
        self.unmet_steps += not bool(np.all(result.bound_met))
        self.fallbacks += bool(result.fallback)
        self.tau_max = max(self.tau_max, result.tau_change)
        self.tau_sum += result.tau_change
        self.sigma_max = max(self.sigma_max, result.sigma_change)
        self.sigma_sum += result.sigma_change
        self.seconds += result.solve_time_s

    def as_dict(self) -> dict:
        """The run's figures, as the experiments' JSON gives them.

        ``active_fraction``: steps where the filter changed the torque or the
        stiffness; ``stiffness_active_fraction``: steps where it lowered (or
        raised into range) the law's stiffness; ``torque_change_max_Nm`` and
        ``torque_change_mean_Nm``: the largest change over the joints of a
        step, its maximum and its mean over all steps (N m); the same for the
        stiffness (N m/rad); ``bound_unmet_steps``: steps with a joint too fast
        for any stiffness in range; ``us_per_step``: the filter's mean time.
        """
        steps = max(self.steps, 1)
        on = self.filter is not None
        return {
            "enabled": on,
            "solver": self.filter.solver.value if on else None,
            "steps": self.steps,
            "active_steps": self.active_steps,
            "active_fraction": self.active_steps / steps,
            "stiffness_active_fraction": self.stiffness_steps / steps,
            "torque_change_max_Nm": self.tau_max,
            "torque_change_mean_Nm": self.tau_sum / steps,
            "stiffness_change_max_Nm_per_rad": self.sigma_max,
            "stiffness_change_mean_Nm_per_rad": self.sigma_sum / steps,
            "bound_unmet_steps": self.unmet_steps,
            "fallbacks": self.fallbacks,
            "us_per_step": self.seconds / steps * 1e6 if on else math.nan,
        }


class FilterStage:
    """The filter between a controller and the actuators: ``(tau, sigma, qdot) -> (tau, sigma)``.

    Args:
        arm: the arm (its stiffness range and torque capacity).
        K_sigma: the experiment's injury bound ``sigma |qdot| <= K_sigma``, N m/s.
        settings: :class:`FilterSettings` (default: on, closed form).
    """

    def __init__(self, arm, K_sigma, settings: FilterSettings | None = None) -> None:
        self.settings = settings or FilterSettings()
        self.filter = self.settings.make_filter(arm, K_sigma) if self.settings.enabled else None
        self.activity = FilterActivity(self.filter)
        self._zero = np.zeros(arm.nq)

    def __call__(self, tau, sigma, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The command to send: torque (N m) and stiffness (N m/rad) per joint.

        ``tau`` and ``sigma`` are the controller's and the law's, ``qdot`` the
        measured speed (rad/s).
        """
        if self.filter is None:
            self.activity.add(None)
            return tau, sigma
        result = self.filter.filter(tau, self._zero, sigma, qdot)
        self.activity.add(result)
        return result.tau, result.sigma
