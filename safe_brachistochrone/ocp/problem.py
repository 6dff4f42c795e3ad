"""The safe brachistochrone: minimum-time rest-to-rest motion under an injury bound (CasADi).

Tonietti, Schiavi and Bicchi (ICRA 2005), quoted as Eq. (1) of the paper:
minimise ``T`` subject to the joint model (:mod:`safe_brachistochrone.hardware.vsa`)

.. math::
    J_l \\ddot q = \\sigma (\\theta - q), \\quad J_r \\ddot\\theta = u - \\sigma (\\theta - q),
    \\quad |u| \\le u_{max}, \\quad \\sigma_{min} \\le \\sigma \\le \\sigma_{max},

rest to rest from ``q0`` to ``qf`` and the injury bound ``f(sigma, qdot) <= K_sigma``
(a :mod:`safe_brachistochrone.injury.safety` speed limit) at every instant of the
discretisation. :class:`SafeBrachistochrone` is the problem: its plant
(:mod:`~safe_brachistochrone.ocp.plant`, :mod:`~safe_brachistochrone.ocp.arm`),
transcription (:mod:`~safe_brachistochrone.ocp.transcription`), cold solve
(:mod:`~safe_brachistochrone.ocp.solve`), re-solve (:mod:`~safe_brachistochrone.ocp.resolve`)
and re-check (:mod:`~safe_brachistochrone.ocp.recheck`).

Two time bounds are known before solving: the rotor-plus-link "centre of
inertia" ``(J_l q + J_r theta) / (J_l + J_r)`` obeys ``(J_l + J_r) a = u``,
so ``T >= 2 sqrt(|qf - q0| (J_l + J_r) / u_max)`` (the rigid bang-bang
time); and the link never moves faster than the injury bound allows at the
softest stiffness, ``T >= |qf - q0| / qdot_max(sigma_min)``. A request whose
lower bound exceeds ``T_max`` raises :class:`InfeasibleProblem` naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from safe_brachistochrone.errors import InvalidInputError, SolverError
from safe_brachistochrone.hardware.vsa import VSAJoint
from safe_brachistochrone.injury.safety import Safety
from safe_brachistochrone.ocp.arm import DEFAULT_IMPACT_FRAMES, arm_plant
from safe_brachistochrone.ocp.discrete import DiscreteProblem, check_settings
from safe_brachistochrone.ocp.modes import Solver
from safe_brachistochrone.ocp.plant import Plant, joint_plant
from safe_brachistochrone.ocp.recheck import simulate
from safe_brachistochrone.ocp.resolve import resolve as resolve_from_state
from safe_brachistochrone.ocp.solution import JointState, Solution
from safe_brachistochrone.ocp.solve import solve_cold
from safe_brachistochrone.ocp.transcription import BUILD_LOCK


class SafeBrachistochrone(DiscreteProblem):
    """The minimum-time safe motion of one VSA joint (or, via :meth:`for_arm`, of an arm).

    Args:
        joint: the :class:`VSAJoint`.
        safety: the injury bound (:class:`LinearSafety`, :class:`HICSafety`,
            :class:`ISO15066Safety`).
        q0, qf: start and target link angle, rad (rest to rest).
        N: number of intervals.
        substeps: RK4 steps per interval (even); ``None`` picks the smallest even
            number with ``omega_max h <= 0.25`` on the initial guess's grid,
            ``omega_max`` the fastest rotor-link frequency (at ``sigma_max``), and at
            least 4, or ``400 / N`` where that is fewer (2 from ``N = 200``): the
            injury bound is enforced at the substeps.
        regularization: ``rho`` of the stiffness regularisation
            (:mod:`safe_brachistochrone.ocp.transcription`).
        T_max: longest acceptable motion, s.
        tol: IPOPT's tolerance.

    Attributes:
        ON_PATH: largest deviation of the state from ``warm_start`` (relative to the
            state scales) for which :meth:`resolve` keeps its multipliers.
        T_lower: lower bound on ``T`` known before solving, s (0 for the arm).
    """

    def __init__(
        self,
        joint: VSAJoint,
        safety: Safety,
        q0: float = 0.0,
        qf: float = 1.0,
        N: int = 100,
        substeps: int | None = None,
        regularization: float = 1e-4,
        T_max: float = 60.0,
        tol: float = 1e-9,
        *,
        _plant: Plant | None = None,
        _arm=None,
        _segments: int | None = None,
    ) -> None:
        check_settings(N, substeps, regularization, T_max)
        self.joint, self.safety, self.arm, self.limit = joint, safety, _arm, None
        if _plant is None:
            if not isinstance(joint, VSAJoint):
                raise InvalidInputError(f"joint must be a VSAJoint, got {type(joint).__name__}")
            if not isinstance(safety, Safety):
                raise InvalidInputError(
                    f"safety must be a Safety (LinearSafety, ...), got {type(safety).__name__}"
                )
            with BUILD_LOCK:
                self.limit = safety.for_joint(joint)
                _plant = joint_plant(joint, self.limit)
        super().__init__(_plant, q0, qf, N, substeps, regularization, T_max, tol, _segments)

    @classmethod
    def for_arm(
        cls,
        arm,
        safety: Safety,
        q0,
        qf,
        N: int = 100,
        *,
        impact_frames: tuple[str, ...] = DEFAULT_IMPACT_FRAMES,
        capacity: bool = True,
        sigma_rate: bool = True,
        sigma_floor: float | None = None,
        substeps: int | None = None,
        segments: int | None = None,
        regularization: float = 1e-4,
        T_max: float = 60.0,
        tol: float = 1e-8,
    ) -> SafeBrachistochrone:
        """The elastic joints of an :class:`~safe_brachistochrone.hardware.arm.Arm`
        (:mod:`~safe_brachistochrone.ocp.arm`), transcribed by Hermite-Simpson collocation.

        Args:
            arm: the arm (:func:`~safe_brachistochrone.hardware.arm.load_arm`).
            safety: the injury bound: :class:`LinearSafety` on every joint, or
                :class:`HICSafety` / :class:`ISO15066Safety` on the speed of the impact points.
            q0, qf: start and target joint angles, rad (one per joint; rest to rest).
            N: number of intervals.
            impact_frames: frames of the arm model whose origins are the impact points.
            capacity: bound the torque by ``c sigma`` (the muscles' capacity falls with
                stiffness), else by the fixed ``c sigma_max``.
            sigma_rate: bound the stiffness rate by ``(sigma_max - sigma_min) / tau_p``,
                ``tau_p`` the muscles' pressure time constant, s.
            sigma_floor: raise ``sigma_min`` to this fraction of ``sigma_max``, or ``None``.
            substeps: as for the constructor (the collocation scheme does not use them
                but for the re-check's fine grid).
            segments: Hermite-Simpson segments per interval, sharing its torque (the
                stiffness is linear over the interval); ``None`` picks the fewest with
                ``omega_max h <= 0.5`` per segment on the initial guess's ``T`` (refined by
                the cold solve where the re-check asks for it),
                ``omega_max`` the fastest rotor-link frequency at full stiffness. One
                segment per interval left the rotors' oscillation unresolved (the re-check
                found the node states 3-400 % off a finer integration at ``N = 100``).
            regularization: ``rho`` of the stiffness regularisation.
            T_max: longest acceptable motion, s.
            tol: IPOPT's tolerance.
        """
        with BUILD_LOCK:
            plant = arm_plant(
                arm,
                safety,
                np.asarray(q0, float),
                np.asarray(qf, float),
                impact_frames=impact_frames,
                capacity=capacity,
                sigma_rate=sigma_rate,
                sigma_floor=sigma_floor,
            )
        return cls(
            None, safety, q0, qf, N, substeps, regularization, T_max, tol,
            _plant=plant, _arm=arm, _segments=segments,
        )  # fmt: skip

    def solve(
        self,
        solver: Solver | str = Solver.IPOPT,
        expand: bool | None = None,
        guess: np.ndarray | None = None,
        guard: bool = True,
    ) -> Solution:
        """Solve from rest at ``q0`` to rest at ``qf`` (cold start from :meth:`initial_guess`,
        or from ``guess``, a physical decision vector), guarded against local minima
        (:func:`~safe_brachistochrone.ocp.solve.solve_cold`). ``expand`` builds the solver
        on the SX graph (faster evaluations, slower to build); ``None`` keeps the mapped
        functions of the one joint's intervals and of the arm's collocation points (built
        in about a second, their derivatives once for one interval or point; expanding
        the arm's collocation at ``N = 100`` took 13 s to build, more than its whole
        unexpanded solve of a seeded motion, 11 s). ``guard=False`` runs one
        solve from the guess, without the certificate or the second start.

        Raises:
            InfeasibleProblem: known before solving (the message names the binding
                bound) or reported by the solver.
            InvalidInputError: an unknown solver.
        """
        if expand is None:
            expand = False
        return solve_cold(self, Solver.parse(solver), expand, guess, guard)

    def with_intervals(self, N: int) -> SafeBrachistochrone:
        """The same problem on ``N`` intervals (substeps picked anew)."""
        return SafeBrachistochrone(
            self.joint, self.safety, self.q0, self.qf, N, None, self.rho, self.T_max, self.tol,
            _plant=self.plant, _arm=self.arm,
        )  # fmt: skip

    def refine(self, rtol: float = 0.01, N_max: int = 800, solver: Solver | str = Solver.IPOPT):
        """Solve on ``N``, ``2N``, ``4N``... intervals until the discretisation error is below
        ``rtol`` of ``T``, and return the last solution with its ``T_error_s``.

        The error of ``T(N)`` is estimated as ``|T(N) - T(N/2)|``: the optimum converges in
        ``N`` at first order (piecewise-constant torques), so the error of ``T(N)`` is about
        the last change. The first estimate compares ``N`` with ``N/2`` (at least 4). An
        estimate counts only on a grid of at least two intervals per period of the fastest
        oscillation (``omega_max T / N <= pi``): on coarser grids ``T`` can stall before
        it converges (measured: 3.797 s at ``N = 25``, 3.763 at 50, 3.426 at 100, 3.358 at
        400 for a joint of period 0.07 s).

        Raises:
            InvalidInputError: ``rtol`` not in (0, 1) or ``N_max`` below ``N``.
            SolverError: a solve on the way failed (the message names its ``N`` and why).
        """
        if not 0 < rtol < 1:
            raise InvalidInputError(f"rtol must be in (0, 1), got {rtol!r}")
        if not isinstance(N_max, int) or N_max < self.N:
            raise InvalidInputError(f"N_max must be an integer >= N = {self.N}, got {N_max!r}")
        coarse = self.with_intervals(max(4, self.N // 2)).solve(solver)
        problem, fine = self, self.solve(solver)
        while True:
            for sol, N in ((coarse, max(4, problem.N // 2)), (fine, problem.N)):
                if not sol.success:
                    raise SolverError(f"refine: the solve on N = {N} failed: {sol.failure}")
            error = abs(coarse.T - fine.T)
            resolved = self.plant.omega_max * fine.T / problem.N <= math.pi
            if (resolved and error <= rtol * fine.T) or 2 * problem.N > N_max:
                return replace(fine, T_error_s=error)
            problem, coarse = problem.with_intervals(2 * problem.N), fine
            fine = problem.solve(solver)

    def resolve(
        self,
        from_state: JointState | Mapping,
        warm_start: Solution | None = None,
        solver: Solver | str = Solver.SQPMETHOD,
        expand: bool = True,
    ) -> Solution:
        """Re-solve from the current state to rest at ``qf``, warm-started from ``warm_start``.

        ``from_state`` is a :class:`JointState` (as :meth:`Solution.state_at` gives), or a
        mapping with its fields: ``q, qdot, theta, theta_dot`` (rad, rad/s) and
        ``sigma`` (N m/rad), one value per joint, and ``t`` (s), the time along
        ``warm_start`` it was taken at. ``solver`` is :attr:`Solver.SQPMETHOD`
        (CasADi's SQP with OSQP as QP solver) or :attr:`Solver.IPOPT` (a warm-started
        interior point). The re-solve keeps the nodes of ``warm_start`` ahead of ``t``
        and collapses the rest of the ``N`` intervals onto the initial state; the
        returned solution leaves them out, so it has fewer intervals than ``N``
        (:mod:`~safe_brachistochrone.ocp.resolve`). Without ``warm_start`` the SQP
        starts from the straight-line guess and can diverge; IPOPT is the cold
        solver. ``solve_time_s`` of the result sums the solver calls made.

        Raises:
            InvalidInputError: a missing or non-finite state entry, or an unknown solver.
            SolverError: the solver failed (message from CasADi).
        """
        return resolve_from_state(self, from_state, warm_start, solver, expand)

    def simulate(self, sol: Solution, rtol: float = 1e-10, atol: float = 1e-12):
        """Re-simulate ``sol``'s controls with ``scipy.integrate.solve_ivp`` (DOP853).

        Returns ``(t (s), x (4n, len(t)), sigma (n, len(t)))`` at 20 points per interval
        (:func:`~safe_brachistochrone.ocp.recheck.simulate`).
        """
        return simulate(self.plant, sol, rtol, atol)
