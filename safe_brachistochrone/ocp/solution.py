"""The results of a safe-brachistochrone solve: the motion, the solver's report, the re-check.

:class:`Solution` is the motion with its solver report and re-checked violations;
:class:`JointState` is a state along it (what a re-solve starts from); :class:`WarmStart`
is the solver's primal-dual point, kept so that a re-solve can start from it. All three
are frozen once built.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from cforce.cli.kit import to_jsonable
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.ocp.modes import StartKind

_STATE_KEYS = ("q", "qdot", "theta", "theta_dot", "sigma")


@dataclass(frozen=True)
class JointState:
    """The state of the joints at one instant, one value per joint (SI units).

    Attributes:
        q, qdot: link angle (rad) and speed (rad/s).
        theta, theta_dot: rotor angle (rad) and speed (rad/s).
        sigma: joint stiffness, N m/rad.
        t: the time along the solution the state was taken at, s (where a re-solve
            warm-started from that solution finds its remaining grid).
    """

    q: np.ndarray
    qdot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    sigma: np.ndarray
    t: float = 0.0

    def __post_init__(self) -> None:
        for key in _STATE_KEYS:
            object.__setattr__(self, key, np.array(getattr(self, key), dtype=float, ndmin=1))
        object.__setattr__(self, "t", float(self.t))

    @classmethod
    def from_mapping(cls, state: Mapping) -> JointState:
        """A state from a mapping with ``q, qdot, theta, theta_dot, sigma`` and optionally ``t``."""
        try:
            values = {key: state[key] for key in _STATE_KEYS}
        except KeyError as exc:
            raise InvalidInputError(
                f"from_state needs q, qdot, theta, theta_dot and sigma; missing {exc}"
            ) from None
        return cls(**values, t=state.get("t", 0.0))


@dataclass(frozen=True)
class WarmStart:
    """The solver's final point, for a re-solve started from this solution.

    Attributes:
        start: how the solved problem started.
        z: the decision vector in physical units (layout of the transcription).
        p: the NLP's parameter vector ``[T_ref, interval weights, safety parameters]``.
        collapsed: leading intervals of zero length (a re-solve's collapsed head).
        lam_x, lam_g: the multipliers of the variable bounds and of the constraints
            (of the scaled NLP).
    """

    start: StartKind
    z: np.ndarray = field(repr=False)
    p: np.ndarray = field(repr=False)
    collapsed: int
    lam_x: np.ndarray = field(repr=False)
    lam_g: np.ndarray = field(repr=False)

    @property
    def T_ref(self) -> float:
        """The reference time of the regularisation, s (the first parameter)."""
        return float(self.p[0])


@dataclass(frozen=True)
class Solution:
    """An optimal (or failed) safe-brachistochrone motion, SI units.

    Arrays have one row per joint for multi-joint problems (shape ``(n, N+1)``
    for node values, ``(n, N)`` for the piecewise-constant ``u``) and are
    1-D for one joint.

    Attributes:
        T: final time, s.
        t: node times, s (``N + 1``): ``k T / N`` for a solve from rest; a re-solve
            keeps the nodes of the previous solution still ahead, from 0.
        q, qdot: link angle (rad) and speed (rad/s) at the nodes.
        theta, theta_dot: rotor angle (rad) and speed (rad/s) at the nodes.
        sigma: joint stiffness at the nodes, N m/rad (linear in between).
        u: rotor torque on each interval, N m (piecewise constant).
        success: the solver reported convergence and the re-check passed its tolerances.
        status: the solver's return status.
        iterations: solver iterations.
        solve_time_s: wall time of the solver call(s), s.
        max_violation: the largest entry of ``violations``.
        violations: re-checked after the solve: ``dynamics`` (largest state defect
            between each node and a fine RK4 re-integration of its interval, relative
            to the state scales), ``bounds`` (torque, stiffness and stiffness-rate
            bounds, relative) and ``injury`` (relative excess of the speed over the
            injury bound at the nodes and on the fine re-integration).
        solver: ``"ipopt"`` or ``"sqpmethod"``.
        failure: why the solve is not a success, with the size of each failed check
            against its tolerance (empty for a success).
        guard: how the cold solve guarded against a local minimum (the certificate or
            the starts compared; empty for a re-solve).
        T_error_s: estimated distance of ``T`` from the optimum of the continuous
            problem, s: ``|T(N) - T(N/2)|`` (first-order convergence in ``N``), or
            ``None`` when not estimated (:meth:`SafeBrachistochrone.refine`).
        warm_multipliers: a re-solve that started from multipliers of the previous
            solution (shifted onto its grid or carried); ``False`` for a cold solve.
        warm: the solver's final point, for warm-starting a re-solve (not serialised).
    """

    T: float
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    sigma: np.ndarray
    u: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    max_violation: float
    violations: dict[str, float] = field(default_factory=dict)
    solver: str = "ipopt"
    failure: str = ""
    guard: str = ""
    T_error_s: float | None = None
    warm_multipliers: bool = field(default=False, compare=False)
    warm: WarmStart | None = field(default=None, repr=False, compare=False)

    def __repr__(self) -> str:
        head = (
            f"Solution(T={self.T:.6g} s, N={self.N}, success={self.success}, "
            f"status={self.status!r}, iterations={self.iterations}, "
            f"solve_time_s={self.solve_time_s:.3g}"
        )
        if self.T_error_s is not None:
            head += f", T_error_s={self.T_error_s:.3g}"
        if self.guard:
            head += f", guard={self.guard!r}"
        if self.failure:
            head += f", failure={self.failure!r}"
        return head + ")"

    @property
    def N(self) -> int:
        """Number of intervals."""
        return len(self.t) - 1

    def state_at(self, k: int) -> JointState:
        """The state at node ``k``, as :meth:`SafeBrachistochrone.resolve` takes it."""
        values = {key: np.atleast_2d(getattr(self, key))[:, k].copy() for key in _STATE_KEYS}
        return JointState(**values, t=float(self.t[k]))

    def to_dict(self) -> dict:
        """A JSON-ready dictionary (arrays as lists; the warm start and its flag left out)."""
        out = {}
        for f in fields(self):
            if f.name in ("warm", "warm_multipliers"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, dict):
                value = dict(value)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def to_json(self, **kwargs) -> str:
        """The solution as a JSON document (non-finite numbers become ``null``)."""
        return json.dumps(to_jsonable(self.to_dict()), allow_nan=False, **kwargs)
