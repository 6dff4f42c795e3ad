"""The variable-stiffness guard's last resort (:mod:`safe_brachistochrone.ocp.guard`): a
converged solve that misses the stiffness-rate bound by a hair is re-solved inside it.

The problem is problem 2 of the slow variable family (``problem_family(7, 3, "variable")``,
``N = 41``, a rate bound of 783 N m/(rad s)): before the guard both variable-stiffness
solves converged to 0.10290 s and failed the re-check on the rate bound (2.2e-6 of its
budget over, tolerance 1e-6), and the motion returned was the certified optimum at
``sigma_min``, 0.10471 s, 1.8 % slower, as ``success=False``.
"""

from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone import SafeBrachistochrone
from safe_brachistochrone.ocp.guard import BOUND_MARGIN, near_miss, tightened_g_bounds
from safe_brachistochrone.ocp.modes import StartKind
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES
from tests.reference_nlp import multi_start
from tests.reference_ocp import Family, problem_family

TOLERANCE = 0.01  # |T / T_ref - 1| of a success: the "within 1 %"


@pytest.fixture(scope="module")
def case():
    """``(the reference problem, the project's problem, its solution)``."""
    p = problem_family(7, 3, Family.VARIABLE)[2]
    ocp = SafeBrachistochrone(p.joint, p.safety, p.q0, p.qf, p.N)
    return p, ocp, ocp.solve()


def test_the_near_miss_is_resolved_to_a_success_at_the_reference_time(case):
    """A success within 1 % of the independent optimum: the multi-start collocation of
    :mod:`tests.reference_nlp` on the same ``N``, 0.102900 s (every one of its starts
    converges there to 1e-9), where the certified optimum at ``sigma_min`` is 0.104713 s."""
    p, _, sol = case
    ref = multi_start(p, n_random=1, n_sigma=3)
    assert sol.success, sol.failure
    assert "near miss" in sol.guard and "passed" in sol.guard
    assert abs(sol.T / ref.T - 1) <= TOLERANCE, (sol.T, ref.T, sol.guard)
    assert sol.T < 0.99 * ref.T_upper  # faster than every fixed stiffness: not the bound


def test_the_motion_keeps_the_rate_bound_with_its_margin(case):
    """Measured on the returned motion by numpy: every ``|sigma_{k+1} - sigma_k|`` is at
    most ``1 - BOUND_MARGIN / 2`` of ``sigma_rate_max dt_k`` (the margin less the solver's
    own tolerance, an absolute 1e-8 on rows of budget 4.2e-3: 2.4e-6 of it)."""
    p, _, sol = case
    ratio = np.abs(np.diff(sol.sigma)) / (p.sigma_rate_max * np.diff(sol.t))
    assert ratio.max() <= 1 - BOUND_MARGIN / 2
    assert ratio.max() >= 1 - 2 * BOUND_MARGIN  # the bound is active: the margin is what keeps it


def test_the_tightened_rows_are_the_rate_budget(case):
    """The rate rows' upper bounds are ``-BOUND_MARGIN sigma_rate_max T / (N sigma_max)``
    (uniform intervals), every other row's bounds as the transcription has them."""
    p, ocp, sol = case
    nlp = ocp.nlp(StartKind.REST)
    params = ocp.params(sol.T, ocp.q0)
    lbg, ubg = tightened_g_bounds(ocp, sol, params)
    n_g = nlp.lbg.size - nlp.lifted
    rows = np.zeros(n_g, bool)
    for a, b in nlp.blocks("sigma_rate"):
        rows[a:b] = True
    assert rows.sum() == 2 * p.N  # both directions of each interval
    budget = p.sigma_rate_max * sol.T / p.N / p.sigma_max
    np.testing.assert_allclose(ubg[rows], -BOUND_MARGIN * budget, rtol=1e-12)
    np.testing.assert_array_equal(ubg[~rows], nlp.ubg[:n_g][~rows])
    np.testing.assert_array_equal(lbg, nlp.lbg[:n_g])


def test_only_a_converged_small_bound_excess_is_a_near_miss(case):
    """A success, a large bound excess, a dynamics failure and an unconverged solve are not
    near misses; a bound excess of twice its tolerance is."""
    _, _, sol = case
    tol = CHECK_TOLERANCES["bounds"]

    def failed(**violations):
        return replace(sol, success=False, violations={**sol.violations, **violations})

    assert not near_miss(sol)
    assert near_miss(failed(bounds=2 * tol))
    assert not near_miss(failed(bounds=1e3 * tol))
    assert not near_miss(failed(bounds=2 * tol, dynamics=2 * CHECK_TOLERANCES["dynamics"]))
    assert not near_miss(replace(failed(bounds=2 * tol), status="Maximum_Iterations_Exceeded"))
