"""The safe brachistochrone's inputs: a re-solve from an impossible state and oversized grids
are refused, named, before any solver runs."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest

from safe_brachistochrone import InvalidInputError, VSAJoint
from safe_brachistochrone.injury.safety import LinearSafety
from safe_brachistochrone.ocp import SafeBrachistochrone
from safe_brachistochrone.ocp.discrete import MAX_N

DESIGN = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=5.0, sigma_max=200.0
)


@pytest.fixture(scope="module")
def solved():
    problem = SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), q0=0.0, qf=1.0, N=20)
    return problem, problem.solve()


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(sigma=-5.0), r"sigma\[0\] = -5 N m/rad is outside the problem's range \[5, 200\]"),
        (dict(sigma=1e4), r"sigma\[0\] = 10000 N m/rad is outside"),
        (dict(sigma=math.nan), "sigma must be 1 finite"),
        (dict(qdot=math.inf), "qdot must be 1 finite"),
        (dict(theta=math.nan), "theta must be 1 finite"),
    ],
)
def test_resolve_refuses_a_state_out_of_range(solved, change, match):
    problem, sol = solved
    state = replace(sol.state_at(5), **change)
    for warm in (sol, None):
        with pytest.raises(InvalidInputError, match=match):
            problem.resolve(state, warm_start=warm)


def test_resolve_accepts_a_stiffness_rounded_past_its_bound(solved):
    """A simulated state 1e-12 (relative) above sigma_max is the bound itself, not an error."""
    problem, sol = solved
    state = replace(sol.state_at(5), sigma=DESIGN.sigma_max * (1 + 1e-12))
    assert problem.resolve(state, warm_start=sol, solver="ipopt").success


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(N=10**6), rf"N = 1e\+06 exceeds the limit {MAX_N}"),
        (dict(N=True), "N must be an integer"),
        (dict(N=60, substeps=10**6), "substeps = 1e\\+06 exceeds the limit 256"),
    ],
)
def test_oversized_problems_are_refused_at_once(kwargs, match):
    start = time.perf_counter()
    with pytest.raises(InvalidInputError, match=match):
        SafeBrachistochrone(DESIGN, LinearSafety(K_sigma=60.0), q0=0.0, qf=1.0, **kwargs)
    assert time.perf_counter() - start < 1.0  # s: refused before any transcription is built
