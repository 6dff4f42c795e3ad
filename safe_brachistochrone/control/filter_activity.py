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
kept in the actuators' range). The default weights of
:class:`~safe_brachistochrone.control.safety_filter.SafetyFilter` (both
terms equal) would instead stiffen a joint beyond its law's choice to give
it torque, and so change the law under test.

By default the stage leaves the torque to the actuator
(:attr:`FilterSettings.limit_torque` ``False``): the simulated McKibben pair
realises a command only within its own capacity, which depends on the joint
angle, while the filter's row ``|tau| <= c sigma`` takes ``c`` at ``q = 0``.
Clipping there would take braking torque the pair has: in Table I's step
(the yaw moving to 1 rad) it raised MAX's overshoot from 1.4 % to 14.7 %.
With ``limit_torque=True`` the stage applies the filter's torque too.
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
        limit_torque: also clip the torque to ``c sigma`` (module docstring);
            by default the torque goes to the actuator as the controller asks.
    """

    enabled: bool = True
    stiffness_priority: float = 1e12
    solver: FilterSolver = FilterSolver.CLOSED_FORM
    limit_torque: bool = False

    def __post_init__(self) -> None:
        for name in ("enabled", "limit_torque"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise InvalidInputError(
                    f"{name} must be True or False, got {getattr(self, name)!r}", name=name
                )
        checks.positive("stiffness_priority", self.stiffness_priority)
        object.__setattr__(self, "solver", FilterSolver.parse(self.solver))

    def make_filter(self, sigma_lo, sigma_hi, capacity, K_sigma) -> SafetyFilter:
        """The filter of joints with the stiffness range ``[sigma_lo, sigma_hi]`` (N m/rad) and
        capacity ``c`` (rad) under ``sigma |qdot| <= K_sigma`` (N m/s, per joint or one)."""
        c, hi = np.asarray(capacity, dtype=float), np.asarray(sigma_hi, dtype=float)
        return SafetyFilter(
            sigma_lo,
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
        self.unmet_steps += not all(np.ravel(result.bound_met).tolist())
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
        filt: the experiment's :class:`~safe_brachistochrone.control.safety_filter.SafetyFilter`,
            or ``None`` to pass the commands through (still counting the steps).
        limit_torque: apply the filter's torque; ``False``: only its stiffness,
            the torque passed on unchanged (the filter then sees a zero torque target).
    """

    def __init__(self, filt: SafetyFilter | None, limit_torque: bool = False) -> None:
        self.filter = filt
        self.limit_torque = limit_torque
        self.activity = FilterActivity(filt)
        self._zero = None if filt is None else np.zeros(filt.n)

    @classmethod
    def for_arm(cls, arm, K_sigma, settings: FilterSettings | None = None) -> FilterStage:
        """The stage of ``arm`` over its actuators' whole stiffness range under
        ``sigma |qdot| <= K_sigma`` (N m/s); ``settings`` default: on, closed form."""
        settings = settings or FilterSettings()
        if not settings.enabled:
            return cls(None)
        filt = settings.make_filter(arm.sigma_min, arm.sigma_max, arm.torque_per_stiffness, K_sigma)
        return cls(filt, settings.limit_torque)

    def __call__(self, tau, sigma, qdot) -> tuple[np.ndarray, np.ndarray]:
        """The command to send: torque (N m) and stiffness (N m/rad) per joint.

        ``tau`` and ``sigma`` are the controller's and the law's, ``qdot`` the
        measured speed (rad/s).
        """
        if self.filter is None:
            self.activity.add(None)
            return tau, sigma
        if not self.limit_torque:
            result = self.filter.filter(self._zero, self._zero, sigma, qdot)
            self.activity.add(result)
            return tau, result.sigma
        result = self.filter.filter(tau, self._zero, sigma, qdot)
        self.activity.add(result)
        return result.tau, result.sigma
