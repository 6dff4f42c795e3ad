"""The judge: on seeded one-joint problem families (:func:`tests.reference_ocp.problem_family`),
every ``success=True`` of :meth:`SafeBrachistochrone.solve` is within 1 % of an independent
optimum of the same discretisation, and at least 9 in 10 problems succeed.

The reference is the exact fixed-stiffness linear programme
(:func:`~tests.reference_ocp.fixed_stiffness_time`, a global optimum) when
``sigma_min == sigma_max``, else the multi-start collocation
(:func:`~tests.reference_nlp.multi_start`, never worse than the best fixed stiffness),
one of whose starts is the project's own motion: the collocation re-solves it in its own
discretisation (:func:`~tests.reference_nlp.motion_start`), so a project motion that keeps
the reference's constraints bounds ``T_ref`` from above, and one that breaks them does not
(the project's seeded problem 13 of the slow variable family, 0.3664 s, is a motion every
other start of the collocation missed: they all stopped at 3000 iterations).
It is computed on the ``N`` of the returned solution (a solver that refines its grid is
judged on the grid it returns). A solve that raises counts as a failure. A success more
than 1 % *below* the reference fails too: the project then breaks a constraint that the
reference keeps, or the reference missed the optimum; the table printed with the failure
says where to look (the reference ``T`` is never above the best fixed stiffness's).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pytest

from cforce.errors import CForceError
from safe_brachistochrone import LinearSafety, SafeBrachistochrone, VSAJoint
from tests.reference_nlp import motion_start, multi_start
from tests.reference_ocp import (
    Family,
    JointProblem,
    fixed_stiffness_time,
    from_project,
    problem_family,
)

TOLERANCE = 0.01  # |T / T_ref - 1| of a success: the issue's "within 1 %"
MIN_SUCCESS = 0.9  # fraction of problems that must succeed: the issue's "9 in 10"
FAST_SEED, SLOW_SEED = 20131, 7


@dataclass(frozen=True)
class Outcome:
    """One problem solved by the project and by the reference (times in s)."""

    problem: JointProblem
    T_ref: float
    reference: str
    T: float
    success: bool
    status: str
    solve_time_s: float
    N: int
    reference_time_s: float = math.nan

    @property
    def error(self) -> float:
        """``T / T_ref - 1`` (NaN if the project raised)."""
        return self.T / self.T_ref - 1.0

    @property
    def wrong(self) -> bool:
        """A success more than :data:`TOLERANCE` away from the reference."""
        return self.success and not abs(self.error) <= TOLERANCE


def reference_time(p: JointProblem, quick: bool = False, sol=None) -> tuple[float, str]:
    """``(T_ref (s), which reference)`` of ``p`` on its own ``N``; ``quick`` takes three
    fixed stiffnesses and one random start in the collocation instead of five and two;
    the project's solution ``sol`` (on ``p.N``), if given, is one more start of the
    collocation (:func:`~tests.reference_nlp.motion_start`)."""
    if p.fixed:
        return fixed_stiffness_time(p).T, "LP"
    motions = []
    if sol is not None and math.isfinite(sol.T) and sol.N == p.N:
        x = np.column_stack([sol.q, sol.qdot, sol.theta, sol.theta_dot])
        motions = [motion_start(p, sol.T, x, sol.u, sol.sigma, "the project's motion")]
    if quick:
        return multi_start(p, n_random=1, n_sigma=3, motions=motions).T, "NLP"
    return multi_start(p, motions=motions).T, "NLP"


def solve(p: JointProblem, quick: bool = False) -> Outcome:
    """Solve ``p`` with the project, then with the reference on the solution's ``N``."""
    start, sol = time.perf_counter(), None
    try:
        sol = SafeBrachistochrone(p.joint, p.safety, p.q0, p.qf, p.N).solve()
        T, success, status, N = sol.T, bool(sol.success), sol.status, sol.N
    except CForceError as exc:
        T, success, status, N = math.nan, False, f"{type(exc).__name__}: {exc}"[:80], p.N
    elapsed = time.perf_counter() - start
    T_ref, reference = reference_time(p if N == p.N else p.with_N(N), quick, sol)
    reference_s = time.perf_counter() - start - elapsed
    return Outcome(p, T_ref, reference, T, success, status, elapsed, N, reference_s)


def fast_family() -> list[JointProblem]:
    """Ten problems: the first six fixed-stiffness ones of the mixed family with ``N`` from
    25 to 150 (fixed, long and injury-bound, an exact reference each) and four
    variable-stiffness ones with ``N`` from 25 to 40 (the collocation is the slow reference)."""
    fixed = [p for p in problem_family(FAST_SEED, 40, Family.MIXED, (25, 150)) if p.fixed]
    return fixed[:6] + problem_family(FAST_SEED, 4, Family.VARIABLE, (25, 40))


def table(outcomes: list[Outcome]) -> str:
    """One line per problem: parameters, ``N``, reference and project ``T``, success, time."""
    lines = [
        f"{'#':>2} {'kind':26} {'J_l':>5} {'J_r':>5} {'u_max':>5} {'sigma_min':>9} "
        f"{'sigma_max':>9} {'rate':>7} {'dq':>6} {'v(smax)':>7} {'N':>4} {'T_ref':>8} "
        f"{'ref':>3} {'T':>8} {'error':>8} {'ok':>3} {'time_s':>6} {'ref_s':>6}  status"
    ]
    for i, o in enumerate(outcomes):
        p = o.problem
        rate = "-" if p.sigma_rate_max is None else f"{p.sigma_rate_max:.0f}"
        lines.append(
            f"{i:2d} {p.label:26} {p.J_l:5.3f} {p.J_r:5.3f} {p.u_max:5.2f} {p.sigma_min:9.2f} "
            f"{p.sigma_max:9.2f} {rate:>7} {p.qf - p.q0:+6.3f} {float(p.v_max(p.sigma_max)):7.3f} "
            f"{o.N:4d} {o.T_ref:8.4f} {o.reference:>3} {o.T:8.4f} {o.error:+8.2%} "
            f"{'yes' if o.success else 'no':>3} {o.solve_time_s:6.1f} {o.reference_time_s:6.1f}  "
            f"{o.status}"
        )
    return "\n".join(lines)


def judge(outcomes: list[Outcome]) -> tuple[list[Outcome], float]:
    """``(the wrong successes, the fraction of successes)``."""
    wrong = [o for o in outcomes if o.wrong]
    return wrong, sum(o.success for o in outcomes) / len(outcomes)


def summary(outcomes: list[Outcome]) -> str:
    """Successes, wrong successes, the largest ``|T / T_ref - 1|`` of a success and the
    project's solve times (median and worst, s)."""
    wrong, _ = judge(outcomes)
    errors = [abs(o.error) for o in outcomes if o.success]
    times = [o.solve_time_s for o in outcomes]
    return (
        f"{sum(o.success for o in outcomes)}/{len(outcomes)} succeeded, {len(wrong)} wrong; "
        f"largest |T/T_ref - 1| of a success {max(errors, default=math.nan):.4%}; "
        f"solve time median {np.median(times):.2f} s, worst {max(times):.2f} s"
    )


def _check(outcomes: list[Outcome]) -> None:
    wrong, rate = judge(outcomes)
    report = table(outcomes)
    assert not wrong, f"{len(wrong)} successes off the reference by more than 1 %:\n{report}"
    assert rate >= MIN_SUCCESS, f"only {rate:.0%} succeeded:\n{report}"


@pytest.fixture(scope="module")
def fast_outcomes() -> list[Outcome]:
    """The :func:`fast_family`, quick references."""
    return [solve(p, quick=True) for p in fast_family()]


def test_the_judge_flags_a_wrong_success_and_counts_failures(fast_outcomes):
    """The judge can fail: 1.5 % off the reference is wrong, 0.5 % is not, a failure is
    never wrong but counts against the success rate."""
    o = fast_outcomes[0]
    fake = [
        Outcome(o.problem, 1.0, "LP", 1.015, True, "", 0.0, o.N),
        Outcome(o.problem, 1.0, "LP", 0.995, True, "", 0.0, o.N),
        Outcome(o.problem, 1.0, "LP", 3.0, False, "", 0.0, o.N),
    ]
    wrong, rate = judge(fake)
    assert wrong == fake[:1] and rate == pytest.approx(2 / 3)


def test_fast_family(fast_outcomes):
    """Every success within 1 % of the reference; at least 9 in 10 succeed."""
    _check(fast_outcomes)


def test_the_issue_joint_at_N_400():
    """The issue's joint (0.05, 0.05 kg m^2, 10 N m, sigma = 200 N m/rad, K = 60 N m/s) over
    1 rad at ``N = 400``: a success within 1 % of the exact optimum, 3.35832 s."""
    joint = VSAJoint(0.05, 0.05, 10.0, 200.0, 200.0)
    issue = from_project(joint, LinearSafety(K_sigma=60.0), 0.0, 1.0, 400, "the issue's joint")
    _check([solve(issue)])


@pytest.mark.slow
@pytest.mark.parametrize("kind", [Family.FIXED, Family.VARIABLE, Family.LONG, Family.INJURY])
def test_slow_family(kind):
    """Fifteen problems of each kind (60 in all), ``N`` from 25 to 400; the table and the
    :func:`summary` are printed (``pytest -s`` shows them)."""
    outcomes = [solve(p) for p in problem_family(SLOW_SEED, 15, kind)]
    print(f"\n{kind.value}:\n{table(outcomes)}\n{summary(outcomes)}")
    _check(outcomes)
