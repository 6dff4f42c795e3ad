"""CasadiDynamics against Pinocchio's own algorithms at random states.

Tolerance: both sides evaluate the same equations in double precision with
different operation orders, so they differ by round-off only. Measured at these
seeded states (relative to the largest reference entry): rnea and M below
2e-15, aba below 3e-13 and the aba Jacobians below 3e-12, the worst being the
6-dof sample manipulator, whose M(q) has condition numbers up to about 200
(450 for the prismatic chain): a forward-dynamics solve and its derivatives
pick up the condition number. ``1e-10`` relative leaves a margin of about 30 over the
worst and still catches any modelling slip (a wrong axis, lever or sign shows
as an error of order 1).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from safe_brachistochrone import load_arm
from safe_brachistochrone.errors import ModelError
from safe_brachistochrone.hardware.dynamics import CasadiDynamics

TOL = 1e-10
N_STATES = 40


def _prismatic_model() -> pin.Model:
    """A 5-joint chain mixing every supported joint type, with armature, random placements."""
    rng = np.random.default_rng(7)
    pin.seed(7)
    model = pin.Model()
    joints = [
        pin.JointModelRZ(),
        pin.JointModelPX(),
        pin.JointModelRevoluteUnaligned(np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)),
        pin.JointModelPrismaticUnaligned(np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)),
        pin.JointModelRY(),
        pin.JointModelPZ(),
    ]
    parent = 0
    for k, joint in enumerate(joints):
        parent = model.addJoint(parent, joint, pin.SE3.Random(), f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.1, model.nv)
    return model


def _tree_model() -> pin.Model:
    """A branching tree: two chains on one root joint (a parent gathers two children's forces)."""
    pin.seed(11)
    model = pin.Model()
    root = model.addJoint(0, pin.JointModelRY(), pin.SE3.Random(), "root")
    model.appendBodyToJoint(root, pin.Inertia.Random(), pin.SE3.Identity())
    for branch in ("left", "right"):
        parent = root
        for k, joint in enumerate((pin.JointModelRX(), pin.JointModelPY(), pin.JointModelRZ())):
            parent = model.addJoint(parent, joint, pin.SE3.Random(), f"{branch}{k}")
            model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Random())
    return model


def _continuous_model() -> pin.Model:
    """A chain with unbounded revolute joints (URDF ``continuous``: ``q = (cos, sin)``)."""
    pin.seed(5)
    model = pin.Model()
    parent = 0
    joints = [pin.JointModelRUBZ(), pin.JointModelRY(), pin.JointModelRUBX(), pin.JointModelPZ()]
    for k, joint in enumerate(joints):
        parent = model.addJoint(parent, joint, pin.SE3.Random(), f"c{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return model


MODELS = {
    "continuous": _continuous_model,
    "tree": _tree_model,
    "softarm": lambda: load_arm().model,
    "sample_manipulator": pin.buildSampleModelManipulator,
    "prismatic_mix": _prismatic_model,
}


def _close(actual, expected, tol=TOL):
    actual = np.asarray(actual, dtype=float).reshape(np.shape(expected))
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= tol * scale, f"error {err:.3e} > {tol:.0e} x {scale:.3g}"


def _states(model, seed):
    """Random states; the configuration from angles (``(cos, sin)`` on unbounded joints)."""
    rng = np.random.default_rng(seed)
    for _ in range(N_STATES):
        yield (
            pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv)),
            rng.uniform(-2.0, 2.0, model.nv),
            rng.uniform(-5.0, 5.0, model.nv),
            rng.uniform(-10.0, 10.0, model.nv),
        )


@pytest.fixture(params=sorted(MODELS), scope="module")
def model_and_dyn(request):
    model = MODELS[request.param]()
    return model, CasadiDynamics(model)


def test_matches_pinocchio_at_random_states(model_and_dyn):
    model, dyn = model_and_dyn
    data = model.createData()
    for q, v, a, tau in _states(model, seed=11):
        _close(dyn.rnea(q, v, a), pin.rnea(model, data, q, v, a))
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T  # Pinocchio may fill only the upper triangle
        _close(dyn.crba(q), mass)
        _close(dyn.nle(q, v), pin.nonLinearEffects(model, data, q, v))
        _close(dyn.gravity(q), pin.computeGeneralizedGravity(model, data, q))
        _close(dyn.aba(q, v, tau), pin.aba(model, data, q, v, tau))


def test_aba_jacobians_match_pinocchio_derivatives(model_and_dyn):
    model, dyn = model_and_dyn
    data = model.createData()
    q_s, v_s, tau_s = (ca.SX.sym(n, model.nv) for n in ("q", "v", "tau"))
    # Pinocchio differentiates along the joint angles: on an unbounded joint the
    # configuration is (cos, sin) of the angle, so differentiate through that.
    parts = []
    for j in range(1, model.njoints):
        i = model.joints[j].idx_v
        if model.joints[j].nq == 2:
            parts += [ca.cos(q_s[i]), ca.sin(q_s[i])]
        else:
            parts.append(q_s[i])
    ddq = dyn.aba(ca.vertcat(*parts), v_s, tau_s)
    jac = ca.Function(
        "aba_jacobians",
        [q_s, v_s, tau_s],
        [ca.jacobian(ddq, q_s), ca.jacobian(ddq, v_s), ca.jacobian(ddq, tau_s)],
    )
    rng = np.random.default_rng(12)
    for _ in range(N_STATES):
        theta = rng.uniform(-np.pi, np.pi, model.nv)
        v, tau = rng.uniform(-2.0, 2.0, model.nv), rng.uniform(-10.0, 10.0, model.nv)
        q = pin.integrate(model, pin.neutral(model), theta)
        ddq_dq, ddq_dv, minv = pin.computeABADerivatives(model, data, q, v, tau)
        minv = np.triu(minv) + np.triu(minv, 1).T
        d_q, d_v, d_tau = jac(theta, v, tau)
        # Derivatives carry one more factor of M^-1 than aba itself: same tolerance, relative.
        _close(d_q, ddq_dq)
        _close(d_v, ddq_dv)
        _close(d_tau, minv)


def test_gravity_of_the_shipped_arm_is_the_documented_figure():
    dyn = CasadiDynamics(load_arm().model)
    g = np.asarray(dyn.gravity(np.zeros(3))).ravel()
    assert g[0] == pytest.approx(0.0, abs=1e-12)  # yaw axis is vertical
    # Holding the horizontal arm takes 6.24 N m (models/softarm/README.md); a positive
    # pitch lowers the arm, so the holding torque is negative.
    assert g[1] == pytest.approx(-6.24, abs=0.005)


def test_gravity_follows_model_gravity():
    model = load_arm().model
    model.gravity = pin.Motion(np.array([0.0, 0.0, -1.62]), np.zeros(3))  # the Moon
    dyn = CasadiDynamics(model)
    data = model.createData()
    q = np.array([0.3, -0.4, 0.5])
    _close(dyn.gravity(q), pin.computeGeneralizedGravity(model, data, q))


@pytest.mark.parametrize(
    "joint, short",
    [
        (pin.JointModelFreeFlyer(), "JointModelFreeFlyer"),
        (pin.JointModelSpherical(), "JointModelSpherical"),
        (pin.JointModelPlanar(), "JointModelPlanar"),
    ],
)
def test_unsupported_joint_is_named(joint, short):
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "fine")
    model.addJoint(jid, joint, pin.SE3.Identity(), "odd_one")
    with pytest.raises(ModelError, match=rf"'odd_one'.*{short}"):
        CasadiDynamics(model)
