"""The variable-stiffness reference (:mod:`tests.reference_nlp`) checked against the exact
fixed-stiffness one and against its bracket."""

from __future__ import annotations

import numpy as np
import pytest

from safe_brachistochrone import LinearSafety, VSAJoint
from tests.reference_nlp import (
    CONVERGED,
    Collocation,
    fixed_optima,
    lp_start,
    multi_start,
    trapezoid_start,
)
from tests.reference_ocp import fixed_stiffness_time, from_project, problem_family


def _design(sigma_min: float, N: int):
    joint = VSAJoint(0.05, 0.05, 10.0, sigma_min, 200.0)
    return from_project(joint, LinearSafety(K_sigma=60.0), 0.0, 1.0, N)


@pytest.mark.parametrize("index", [0, 1, 2])
def test_at_fixed_stiffness_it_agrees_with_the_exact_lp(index):
    """``sigma_min == sigma_max``: the collocation from the LP optimum converges back to it.

    Both check the speed at the same points; they differ only by the collocation's
    integration error (Hermite-Simpson, fourth order, steps with ``omega delta <= 0.5``:
    a relative error of the state below ``(omega delta)^4 / 2880`` per step, about 2e-5,
    over at most a few hundred steps), so 1e-3 relative.
    """
    p = problem_family(11, 3, "fixed", N_range=(25, 60))[index]
    lp = fixed_stiffness_time(p, m=None)
    ref = multi_start(p, n_random=1)
    assert ref.best is not None and ref.best.status in CONVERGED
    assert ref.best.T == pytest.approx(lp.T, rel=1e-3), (lp.T, ref.runs)
    assert ref.T_lower <= ref.T <= ref.T_upper


def test_the_fixed_start_converges_to_the_lp_time_on_the_issue_joint():
    """The issue's joint at ``N = 100``: 3.425988 s from the LP start (the LP: 3.425988 s;
    1e-5 relative: the collocation's error at ``omega delta = 0.25``), where the
    straight-line start stops at a local optimum about twice as long: why the reference
    takes several starts."""
    p = _design(200.0, 100)
    lp = fixed_optima(p)[0]
    nlp = Collocation(p, lp.T)
    from_lp = nlp.solve(lp_start(p, lp, "lp"))
    assert from_lp.status in CONVERGED and from_lp.T == pytest.approx(lp.T, rel=1e-5)
    straight = nlp.solve(trapezoid_start(p))
    assert straight.status not in CONVERGED or straight.T > 1.01 * lp.T


def test_variable_stiffness_beats_every_fixed_stiffness_and_stays_in_its_bracket():
    """``sigma`` in [5, 200] N m/rad, ``N = 60``: "stiff and slow, fast and soft". The
    optimum (0.26683 s) is far below the best fixed stiffness (0.35047 s) and above the
    rigid bang-bang bound (0.2 s); the stiffness it uses spans most of the range."""
    p = _design(5.0, 60)
    ref = multi_start(p, n_random=1)
    assert ref.best is not None
    assert ref.T_lower <= ref.T < 0.8 * ref.T_upper
    assert ref.T == pytest.approx(0.26683, rel=1e-4)
    assert np.ptp(ref.best.sigma) > 0.5 * (200.0 - 5.0)
