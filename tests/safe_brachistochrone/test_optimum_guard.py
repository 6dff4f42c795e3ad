"""The one joint's optimum: the exact flow, the local-minimum guard, the coupling, failures.

The reference optima of seeded families are in ``test_optimum_families.py``; here the
parts the guard is made of, each against an independent computation.
"""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from safe_brachistochrone import LinearSafety, SafeBrachistochrone, VSAJoint
from safe_brachistochrone.benchmarks.ocp import plain_formulation
from safe_brachistochrone.errors import InvalidInputError, ModelError
from safe_brachistochrone.ocp.modes import SolverProfile, StartKind
from safe_brachistochrone.ocp.plant import joint_flow
from safe_brachistochrone.ocp.recheck import CHECK_TOLERANCES, describe_failure
from safe_brachistochrone.ocp.solve import lp_motion
from tests.reference_ocp import Family, problem_family

FIXED = VSAJoint(
    link_inertia=0.05, rotor_inertia=0.05, torque_max=10.0, sigma_min=200.0, sigma_max=200.0
)


def _reference_flow(joint, x0, u, sigma, h):
    def rhs(_, x):
        q, qd, th, thd = x
        tau = sigma * (th - q)
        return [qd, (tau - joint.damping * qd) / joint.link_inertia, thd,
                (u - tau) / joint.rotor_inertia]  # fmt: skip

    return solve_ivp(rhs, (0, h), x0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]


@pytest.mark.parametrize("h", [1e-3, 0.3, 2.0])
def test_the_flow_is_exact_over_many_periods(h):
    # sigma = 120 N m/rad: a period of 0.074 s, so h = 2 s spans 27 periods, where RK4 at
    # that step would diverge. DOP853 at rtol 1e-12 is the reference: agreement to 1e-9.
    joint = VSAJoint(0.05, 0.02, 10.0, 50.0, 200.0)
    x0 = np.array([0.1, -0.3, 0.2, 0.5])
    got = np.asarray(joint_flow(joint)(x0, 1.7, 120.0, h)).ravel()
    assert np.max(np.abs(got - _reference_flow(joint, x0, 1.7, 120.0, h))) < 1e-9


def test_the_damped_flow_is_second_order():
    # Strang splitting of the link damping: the error falls by 4 when the step halves
    # (measured ratios 4.0 +- 0.1); 3.5 allowed.
    joint = VSAJoint(0.05, 0.02, 10.0, 50.0, 200.0, damping=0.05)
    x0 = np.array([0.1, -0.3, 0.2, 0.5])
    ref = _reference_flow(joint, x0, 1.7, 120.0, 0.1)
    flow = joint_flow(joint)
    errors = []
    for m in (100, 200, 400):
        x = x0.copy()
        for _ in range(m):
            x = np.asarray(flow(x, 1.7, 120.0, 0.1 / m)).ravel()
        errors.append(np.max(np.abs(x - ref)))
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5


def test_a_local_minimum_is_caught_by_the_linear_program():
    # At N = 400 IPOPT on the plain formulation (one T) from the trapezoid guess stops at
    # a local minimum of 14.05 s (4.2 times the lower bound; measured). The certificate's
    # LP finds faster motions, the bisection and the re-solve reach 3.3583 s. The
    # converged optimum is 3.3565 s (an independent multiple-shooting solve at N = 800):
    # within 0.1 %.
    # (IPOPT's previous options, reference_path: with the barrier never monotone it reaches
    # the optimum directly, measured.)
    problem = SafeBrachistochrone(FIXED, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=400)
    problem.set_time_lifting(False)
    problem.reference_path = True
    sol = problem.solve()
    assert sol.success, sol.failure
    assert sol.T == pytest.approx(3.3565, rel=1e-3)
    assert "LP" in sol.guard and "local minima at 14.0" in sol.guard


def test_the_certificate_refuses_a_time_below_the_optimum():
    problem = SafeBrachistochrone(FIXED, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=100)
    sol = problem.solve()
    assert sol.success and sol.guard.startswith("certified")

    bounds = problem.bounds(StartKind.REST)
    params = problem.params(problem.guess_profile(problem.q0, problem.qf)[0], problem.q0)
    args = (problem, SolverProfile.IPOPT, False, sol.warm.z)
    # 1 % below the optimum no motion exists; 1 % above one does.
    assert lp_motion(*args, 0.99 * sol.T, bounds, params) is None
    assert lp_motion(*args, 1.01 * sol.T, bounds, params) is not None


def test_no_motion_takes_no_time():
    sol = SafeBrachistochrone(FIXED, LinearSafety(K_sigma=60.0), 0.4, 0.4, N=50).solve()
    assert sol.success and sol.T == 0.0 and sol.N == 1
    assert np.all(sol.q == 0.4) and np.all(sol.qdot == 0.0)


def test_a_failed_recheck_says_which_check_and_by_how_much():
    # Two RK4 substeps of a 0.4 s interval of a joint of 77-89 rad/s: the re-check finds
    # the dynamics off by far more than its tolerance (at every stiffness of its range,
    # so no start of the guard succeeds), and the failure says so with the figure.
    joint = VSAJoint(0.05, 0.05, 10.0, 150.0, 200.0)
    problem = SafeBrachistochrone(joint, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=8, substeps=2)
    sol = problem.solve(guard=False)
    assert not sol.success
    assert "dynamics" in sol.failure and "tolerance 0.1 %" in sol.failure
    assert "failure=" in repr(sol) and sol.to_dict()["failure"] == sol.failure
    text = describe_failure({"dynamics": 0.0, "bounds": 0.0, "injury": 0.038}, "x", True)
    assert text == "injury bound: 3.8 % over (tolerance 1 %)"
    assert CHECK_TOLERANCES["injury"] == 0.01


def test_the_arm_joint_carries_its_capacity(arm):
    joint = arm.vsa_joint(1, q=np.array([0.0, 0.3, -0.2]))
    M = pin.crba(arm.model, arm.model.createData(), np.array([0.0, 0.3, -0.2]))
    assert joint.link_inertia == pytest.approx(M[1, 1], rel=1e-12)
    c = arm.actuators[1].torque_per_stiffness
    assert joint.torque_per_stiffness == c and joint.torque_limit(joint.sigma_min) < 0.11 * (
        joint.torque_max
    )
    assert arm.vsa_joint(1, ideal=True).ideal and not joint.ideal
    sol = SafeBrachistochrone(joint, LinearSafety(K_sigma=6.0), 0.0, 1.2, N=50).solve()
    assert sol.success, sol.failure
    # The torque never exceeds c sigma at either end of its interval (the bound's own
    # tolerance, 1e-6 relative, as the re-check measures it).
    limit = c * np.minimum(sol.sigma[:-1], sol.sigma[1:])
    assert np.max(np.abs(sol.u) / limit) < 1 + 1e-6
    ideal = SafeBrachistochrone(
        arm.vsa_joint(1, q=np.array([0.0, 0.3, -0.2]), ideal=True), LinearSafety(K_sigma=6.0),
        0.0, 1.2, N=50,
    ).solve()  # fmt: skip
    assert ideal.success and ideal.T < sol.T  # the coupling can only slow the motion


def test_bad_arm_joints_and_couplings_are_refused(arm):
    with pytest.raises(InvalidInputError, match="joint index"):
        arm.vsa_joint(5)
    with pytest.raises(InvalidInputError, match="finite angles"):
        arm.vsa_joint(0, q=[0.0, np.nan, 0.0])
    with pytest.raises(ModelError, match="torque_per_stiffness"):
        VSAJoint(0.05, 0.05, 10.0, 5.0, 200.0, torque_per_stiffness=-1.0)
    with pytest.raises(ModelError, match="torque_per_stiffness"):
        VSAJoint(0.05, 0.05, 10.0, 5.0, 200.0, torque_per_stiffness=True)


@pytest.mark.slow
def test_refine_reaches_the_converged_optimum():
    # From N = 50 (12 % above the optimum, measured) to N = 400, estimate 0.024 s.
    sol = SafeBrachistochrone(FIXED, LinearSafety(K_sigma=60.0), 0.0, 1.0, N=50).refine(0.01)
    assert sol.T == pytest.approx(3.3565, rel=1e-2)
    assert sol.T_error_s is not None and sol.T - 3.3565 <= 1.5 * sol.T_error_s


def _seeded(kind, count):
    """The first ``count`` problems of ``kind`` of the fast family's seed, ``N`` 25-40."""
    return [p for p in problem_family(20131, 12, Family.MIXED, (25, 40)) if p.fixed == kind][:count]


# The first fixed and the first and third variable problems: the second variable one
# took 35 s of wall time at a load of 5-7 (over the default run's budget; the slow
# family tests judge many more against the independent references).
CASES = _seeded(True, 1) + _seeded(False, 3)[::2]


@pytest.mark.parametrize("p", CASES, ids=lambda p: p.label)
def test_the_lifted_time_and_the_short_guard_match_the_plain_solve(p):
    # The current formulation (one copy of T per interval, the third solve skipped once
    # the first beats the certified optimum at sigma_min) and the plain one (one T, three
    # solves) solve the same discretised problem: both converge to IPOPT's tol (1e-9), so
    # their T agree to 1e-4 relative (measured: below 1e-9) and both succeed.
    make = lambda: SafeBrachistochrone(p.joint, p.safety, p.q0, p.qf, p.N)  # noqa: E731
    new = make().solve()
    old = plain_formulation(make()).solve()
    assert new.success and old.success, (new.failure, old.failure)
    assert new.T == pytest.approx(old.T, rel=1e-4)
    if not p.fixed:
        first, soft = (
            float(new.guard.split(f"{where} (")[1].split(" s")[0])
            for where in ("from the guess", "sigma_min")
        )
        # The guard prints T to 6 digits: 5e-6 relative is its rounding.
        assert new.T <= soft * (1 + 5e-6)  # never slower than the certified optimum
        if "no solve from it" in new.guard:  # skipped only behind a faster first solve
            assert first <= soft and new.T == pytest.approx(first, rel=5e-6)


def test_the_certified_bound_alone_is_returned_as_no_success(monkeypatch):
    """When no variable-stiffness solve passes its re-check, the certified optimum at
    ``sigma_min`` is still a motion of the problem, but its T only bounds the optimum
    from above (the issue's joints: up to 8 % slower): it is returned with
    ``success=False`` and a failure that says so and why the others failed."""
    import safe_brachistochrone.ocp.solve as ocp_solve

    real_run, real_fixed = ocp_solve.run_solver, ocp_solve._solve_fixed_stiffness
    inside_fixed = []

    def run(*args, **kwargs):  # every variable-stiffness solve fails its re-check
        sol = real_run(*args, **kwargs)
        return sol if inside_fixed else replace(sol, success=False, failure="scripted failure")

    def fixed(*args, **kwargs):
        inside_fixed.append(True)
        try:
            return real_fixed(*args, **kwargs)
        finally:
            inside_fixed.pop()

    monkeypatch.setattr(ocp_solve, "run_solver", run)
    monkeypatch.setattr(ocp_solve, "_solve_fixed_stiffness", fixed)
    p = CASES[1]  # a variable-stiffness problem
    sol = SafeBrachistochrone(p.joint, p.safety, p.q0, p.qf, p.N).solve()
    assert not sol.success
    assert "scripted failure" in sol.failure and "upper bound" in sol.failure
    soft = float(sol.guard.split("sigma_min (")[1].split(" s")[0])
    assert sol.T == pytest.approx(soft, rel=5e-6)  # the guard prints T to 6 digits
