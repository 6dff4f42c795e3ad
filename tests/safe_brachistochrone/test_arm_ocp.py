"""The whole-arm safe brachistochrone: CasADi kinematics against Pinocchio, and the solve."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from safe_brachistochrone import ISO15066Safety, SafeBrachistochrone
from safe_brachistochrone.ocp import CHECK_TOLERANCES, DEFAULT_IMPACT_FRAMES, frame_position


def test_frame_positions_and_jacobians_match_pinocchio(arm):
    model, data = arm.model, arm.model.createData()
    q = ca.SX.sym("q", 3)
    rng = np.random.default_rng(1)
    for name in DEFAULT_IMPACT_FRAMES:
        pos = frame_position(model, name, q)
        f = ca.Function("f", [q], [pos, ca.jacobian(pos, q)])
        fid = model.getFrameId(name)
        for _ in range(5):
            qv = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
            p, J = (np.asarray(a) for a in f(qv))
            pin.framesForwardKinematics(model, data, qv)
            J_pin = pin.computeFrameJacobian(model, data, qv, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            assert np.allclose(p.ravel(), data.oMf[fid].translation, atol=1e-12)
            assert np.allclose(J, J_pin, atol=1e-12)


def test_effective_mass_is_the_operational_space_inertia(arm):
    # (u^T J M^-1 J^T u)^-1 along u, with Pinocchio's M and J, is bounded by the eigenvalues of
    # Lambda = (J M^-1 J^T)^-1 -- the quantity ocp.arm uses for the link side.
    model, data = arm.model, arm.model.createData()
    qv = np.array([0.3, -0.2, 0.9])
    fid = model.getFrameId("tool")
    pin.framesForwardKinematics(model, data, qv)
    J = pin.computeFrameJacobian(model, data, qv, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    M = pin.crba(model, data, qv)
    lam_inv = J @ np.linalg.solve(M, J.T)
    w = np.linalg.eigvalsh(lam_inv)
    u = J @ np.array([1.0, -0.5, 0.7])
    u /= np.linalg.norm(u)
    m = 1.0 / (u @ lam_inv @ u)
    assert 1 / w[-1] - 1e-12 <= m <= 1 / w[0] + 1e-12
    assert 0.2 < m < 5.0  # a light arm: about a kilogram at the tool


def test_arm_solves_at_N_100(arm):
    q0, qf = np.array([0.0, 0.2, 0.5]), np.array([1.0, -0.3, 1.2])
    problem = SafeBrachistochrone.for_arm(arm, ISO15066Safety("chest"), q0, qf, N=100)
    sol = problem.solve()
    assert sol.success, (sol.status, sol.violations)
    assert sol.q.shape == (3, 101) and sol.u.shape == (3, 100)
    assert np.allclose(sol.q[:, 0], q0) and np.allclose(sol.q[:, -1], qf)
    assert np.allclose(sol.qdot[:, [0, -1]], 0.0, atol=1e-9)
    # Torque capacity falls with stiffness: |u| <= c sigma on both ends of each interval.
    c = arm.torque_per_stiffness[:, None]
    assert np.all(np.abs(sol.u) <= c * np.minimum(sol.sigma[:, :-1], sol.sigma[:, 1:]) * (1 + 1e-6))
    # At rest the springs hold gravity: sigma (theta - q) = g(q) at both ends.
    for k in (0, -1):
        g = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), sol.q[:, k])
        assert np.allclose(sol.sigma[:, k] * (sol.theta[:, k] - sol.q[:, k]), g, atol=1e-6)
    assert sol.violations["injury"] < CHECK_TOLERANCES["injury"]
    assert np.all(
        (sol.sigma >= arm.sigma_min[:, None] * (1 - 1e-7))
        & (sol.sigma <= arm.sigma_max[:, None] * (1 + 1e-7))
    )


def test_arm_resolves_from_a_node_of_its_plan(arm):
    # Hermite-Simpson: the rest of the previous decision vector and its multipliers keep
    # their places, so the SQP accepts the rest of the plan in a step or two (measured 1-3
    # at N = 30 and 100, 0.04-0.8 s against IPOPT's 0.4-11 s from the same state).
    q0, qf = np.array([0.0, 0.2, 0.5]), np.array([1.0, -0.3, 1.2])
    problem = SafeBrachistochrone.for_arm(arm, ISO15066Safety("chest"), q0, qf, N=30)
    plan = problem.solve()
    state = plan.state_at(6)
    by_sqp = problem.resolve(state, warm_start=plan, solver="sqpmethod")
    by_ipopt = problem.resolve(state, warm_start=plan, solver="ipopt")
    assert by_sqp.status == "Solve_Succeeded" and by_sqp.iterations <= 3
    assert by_sqp.N == 24 and np.allclose(by_sqp.q[:, 0], state.q)
    assert by_sqp.T == pytest.approx(plan.T - state.t, rel=1e-5)
    assert by_sqp.T == pytest.approx(by_ipopt.T, rel=1e-4)
    again = problem.resolve(by_sqp.state_at(12), warm_start=by_sqp, solver="sqpmethod")
    assert again.status == "Solve_Succeeded" and again.N == 12
    assert again.T == pytest.approx(plan.T - plan.t[18], rel=1e-5)
