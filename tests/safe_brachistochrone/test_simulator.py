"""The arm simulator: energy, contact statics, the Arimoto controller, bad input, fast paths."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from safe_brachistochrone.control.free_motion import ArimotoController
from safe_brachistochrone.errors import InvalidInputError, NonFiniteStateError
from safe_brachistochrone.hardware.mckibben import McKibbenBank
from safe_brachistochrone.sim.contact import ContactBody, ForceSensor
from safe_brachistochrone.sim.elastic_joints import McKibbenJoints, VSAJoints
from safe_brachistochrone.sim.simulator import ArmSimulator, Command
from safe_brachistochrone.sim.trajectory import Trajectory

JOINT_MODELS = ("mckibben", "vsa")
KP = np.array([10.0, 20.0, 8.0])  # N m/rad
KD = np.array([2.5, 3.0, 0.8])  # N m s/rad


def _fastest_mode(sim: ArmSimulator, q: np.ndarray, sigma: np.ndarray) -> float:
    """Largest natural frequency (rad/s) of the linearised link-spring(-rotor) system at q."""
    mass = pin.crba(sim.model, sim.model.createData(), q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    if sim.joint_model == "mckibben":
        return float(np.sqrt(np.max(np.linalg.eigvals(np.linalg.solve(mass, np.diag(sigma))).real)))
    # Rotor-spring-link: the relative mode of each joint, with the link's diagonal inertia.
    return float(np.max(np.sqrt(sigma * (1 / np.diag(mass) + 1 / sim.joints.J_r))))


@pytest.mark.parametrize("joint_model", JOINT_MODELS)
def test_energy_is_conserved_without_control_and_damping(arm, joint_model):
    """Passive run: link KE + gravity PE + spring (and rotor) energy stays constant.

    Semi-implicit Euler is first order, so the energy error over a fixed time
    shrinks in proportion to the step: the test runs two steps and asks for
    the ratio 2 (a missing or wrong term in the model or in the energy would
    leave an error that does not shrink). The size bound: relative to the
    largest kinetic energy, the error stays below ``w_max dt`` (w_max the
    fastest mode), the order of the per-step phase error of the scheme; it is
    measured at 0.3 (McKibben) and 0.19 (VSA) of that.
    """
    q0 = np.array([0.2, 1.2, 0.3])  # hanging down: a swing of a few tenths of a radian
    command0 = Command(np.array([0.0, -1.0, 0.5]), 0.7 * arm.sigma_max)
    errors = []
    for dt in (5e-4, 2.5e-4):
        sim = ArmSimulator(arm, joint_model, physics_dt=dt, damping=0.0)
        traj = sim.run(q0, 1.0, None, qdot0=np.array([1.0, 1.0, -1.0]), command0=command0)
        energy = sim.energy(traj)
        mass = [pin.crba(sim.model, sim.model.createData(), q) for q in traj.q[::50]]
        kinetic = max(
            0.5 * v @ (np.triu(m) + np.triu(m, 1).T) @ v
            for m, v in zip(mass, traj.qdot[::50], strict=True)
        )
        rel = np.max(np.abs(energy - energy[0])) / kinetic
        assert rel <= _fastest_mode(sim, q0, traj.sigma[0]) * dt
        errors.append(rel)
    assert 1.8 <= errors[0] / errors[1] <= 2.2


def _contact_setup(arm):
    model, data = arm.model, arm.model.createData()
    q_touch = np.array([0.0, 0.3, 0.6])
    pin.framesForwardKinematics(model, data, q_touch)
    tip = data.oMf[model.getFrameId("tool")].translation
    # Box top 1 cm below the forearm capsule (radius 4 cm) at q_touch.
    sensor = ForceSensor(
        position=tip + np.array([0.0, 0.0, -0.04 - 0.04 - 0.01]), size=(0.08, 0.08, 0.08)
    )
    return q_touch, sensor


@pytest.mark.parametrize("joint_model", JOINT_MODELS)
def test_link_pressed_on_the_sensor_settles_at_the_static_torque_balance(arm, joint_model):
    """At rest, J_p^T F = g(q) - tau_act = -Kp (q_ref - q): the force the balance predicts.

    The prediction is computed here from the final posture alone (Coal's
    witness point and normal, Pinocchio's Jacobian, the controller's gains),
    not from the simulator's force log. At rest the only differences left are
    the residual motion and the pressure lag, both decayed after 4 s: held to
    1e-6 relative.
    """
    q_touch, sensor = _contact_setup(arm)
    sim = ArmSimulator(arm, joint_model, contacts=[sensor])
    q_ref = q_touch + np.array([0.0, 0.25, 0.0])
    traj = sim.run(np.array([0.0, 0.0, 0.6]), 4.0, ArimotoController(arm, q_ref, Kp=KP, Kd=KD))
    q = traj.q[-1]
    assert np.max(np.abs(traj.qdot[-1])) < 1e-6
    model, data = arm.model, arm.model.createData()
    gm = arm.collision_model
    gd = gm.createData()
    pin.updateGeometryPlacements(model, data, gm, gd, q)
    gid = gm.getGeometryId("forearm_0")
    res = coal.DistanceResult()
    depth = -coal.distance(
        gm.geometryObjects[gid].geometry,
        gd.oMg[gid],
        sensor.shape,
        sensor.placement,
        coal.DistanceRequest(),
        res,
    )
    assert 0 < depth < 1e-3  # a stiff sensor: a fraction of a millimetre
    n, p = np.array(res.normal), np.array(res.getNearestPoint1())
    pin.computeJointJacobians(model, data, q)
    joint = gm.geometryObjects[gid].parentJoint
    jac = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
    jp = jac[:3] - np.cross(p - data.oMi[joint].translation, jac[3:].T).T
    lever = jp.T @ n
    pd_torque = KP * (q_ref - q)
    predicted = lever @ pd_torque / (lever @ lever)
    assert np.linalg.norm(lever * predicted - pd_torque) <= 1e-6 * np.linalg.norm(pd_torque)
    assert traj.contact_force[-1, 0] == pytest.approx(predicted, rel=1e-6)
    assert traj.contact_force[-1, 0] == pytest.approx(sensor.stiffness * depth, rel=1e-6)
    assert np.allclose(traj.contact_force_vector[-1, 0] / traj.contact_force[-1, 0], -n, atol=1e-9)
    assert (
        traj.peak_contact_force()[0] > traj.contact_force[-1, 0]
    )  # the impact peaks above the static force
    assert traj.impulse(3.0)[0] > 0


@pytest.mark.parametrize("joint_model", JOINT_MODELS)
def test_arimoto_reaches_its_reference(arm, joint_model):
    q_ref = np.array([0.5, -0.4, 0.8])
    sim = ArmSimulator(arm, joint_model)
    traj = sim.run(np.zeros(3), 3.0, ArimotoController(arm, q_ref, Kp=KP, Kd=KD))
    assert np.all(traj.final_error(q_ref) < 2e-3)
    assert not traj.saturated.any()
    assert traj.q.shape == (3001, 3) and traj.t[-1] == pytest.approx(3.0)
    assert np.allclose(traj.sigma_cmd, arm.sigma_max)
    # Away from q = 0 the pair cannot hold exactly sigma_max while giving torque; at rest it
    # is never stiffer than asked, and within the simplified model's 15 % below it.
    assert np.all(traj.sigma[-1] <= traj.sigma_cmd[-1] * (1 + 1e-6))
    assert np.all(traj.sigma[-1] >= traj.sigma_cmd[-1] * 0.85)
    if joint_model == "mckibben":
        assert traj.pressures.shape == (3001, 3, 2) and traj.rotor_angle is None
    else:
        assert traj.rotor_angle.shape == (3001, 3) and traj.pressures is None


def test_soft_and_weak_saturates_and_logs_it(arm):
    """At 30 % stiffness the shoulder cannot give the torque a stiff PD asks for."""
    sim = ArmSimulator(arm, "mckibben")
    ctrl = ArimotoController(
        arm, np.array([0.0, -1.0, 0.0]), Kp=40.0, Kd=4.0, sigma=0.3 * arm.sigma_max
    )
    traj = sim.run(np.zeros(3), 0.2, ctrl)
    assert traj.saturated[:, 1].any()
    capacity = arm.actuators[1].torque_capacity(0.3 * arm.sigma_max[1], traj.q[:, 1])
    assert np.all(
        np.abs(traj.tau[:, 1]) <= capacity * 1.05
    )  # pressures lag their set points a little


def test_moving_body_and_time_varying_reference(arm):
    """A sphere moving into the resting forearm pushes it; q_ref and sigma may be schedules."""
    model, data = arm.model, arm.model.createData()
    q0 = np.array([0.0, 0.0, 0.0])
    pin.framesForwardKinematics(model, data, q0)
    tip = data.oMf[model.getFrameId("tool")].translation.copy()

    def placement(t):
        return pin.SE3(np.eye(3), tip + np.array([0.0, 0.0, -0.2 + 0.1 * t]))

    hand = ContactBody(coal.Sphere(0.05), placement, stiffness=2e4, damping=20.0, name="hand")
    ctrl = ArimotoController(arm, lambda t: q0, Kp=KP, Kd=KD, sigma=lambda t: arm.sigma_max * 0.8)
    traj = ArmSimulator(arm, "mckibben", contacts=[hand]).run(q0, 1.5, ctrl)
    assert traj.contact_names == ("hand",)
    assert traj.contact_force[:, 0].max() > 1.0
    assert traj.contact_force[: int(0.5 / 1e-3), 0].max() == 0.0  # 6 cm apart until t = 0.6 s
    assert traj.contact_force_vector[traj.contact_force[:, 0].argmax(), 0, 2] > 0  # it pushes up


def test_non_finite_inputs_raise(arm):
    sim = ArmSimulator(arm, "mckibben")
    ctrl = ArimotoController(arm, np.zeros(3), Kp=KP, Kd=KD)
    with pytest.raises(NonFiniteStateError, match=r"t = 0.0000 s: q0"):
        sim.run(np.array([0.0, np.nan, 0.0]), 0.1, ctrl)
    with pytest.raises(NonFiniteStateError, match="qdot0"):
        sim.run(np.zeros(3), 0.1, ctrl, qdot0=np.array([np.inf, 0.0, 0.0]))

    def bad(t, q, qdot):
        return Command(np.array([0.0, np.nan if t >= 0.05 else 0.0, 0.0]), arm.sigma_max)

    with pytest.raises(NonFiniteStateError, match=r"t = 0.0500 s: command tau"):
        sim.run(np.zeros(3), 0.1, bad)

    def bad_sigma(t, q, qdot):
        return Command(np.zeros(3), np.inf)

    with pytest.raises(NonFiniteStateError, match="command sigma"):
        sim.run(np.zeros(3), 0.1, bad_sigma)


def test_diverging_state_raises_before_nan_spreads(arm):
    """A physics step far too large for the contact: the state blows up and is caught."""
    q_touch, _ = _contact_setup(arm)
    model, data = arm.model, arm.model.createData()
    pin.framesForwardKinematics(model, data, q_touch)
    tip = data.oMf[model.getFrameId("tool")].translation
    brick = ForceSensor(
        position=tip, stiffness=1e12, damping=0.0, name="brick"
    )  # the tip starts inside
    sim = ArmSimulator(arm, "vsa", physics_dt=1e-3, contacts=[brick])
    with pytest.raises(NonFiniteStateError, match=r"t = \d+\.\d+ s: the state is not finite"):
        sim.run(q_touch, 1.0, ArimotoController(arm, q_touch, Kp=KP, Kd=KD))


def test_bad_arguments(arm):
    with pytest.raises(InvalidInputError, match="joint_model"):
        ArmSimulator(arm, "rigid")
    with pytest.raises(InvalidInputError, match="whole multiple"):
        ArmSimulator(arm, physics_dt=3e-4)
    sim = ArmSimulator(arm)
    with pytest.raises(InvalidInputError, match=r"q0 must have shape \(3,\)"):
        sim.run(np.zeros(2), 0.1, None)
    with pytest.raises(InvalidInputError, match="duration"):
        sim.run(np.zeros(3), -1.0, None)
    with pytest.raises(InvalidInputError, match="must return a Command"):
        sim.run(np.zeros(3), 0.1, lambda t, q, v: np.zeros(3))
    with pytest.raises(InvalidInputError, match="distinct names"):
        ArmSimulator(arm, contacts=[ForceSensor([1, 0, 0]), ForceSensor([2, 0, 0])])
    with pytest.raises(InvalidInputError, match="stiffness"):
        ContactBody(coal.Sphere(0.1), pin.SE3.Identity(), stiffness=-1.0)


def test_fast_mckibben_path_matches_the_vectorised_pairs(arm):
    """The simulator's float-by-float McKibben equations against McKibbenBank (numpy)."""
    joints = McKibbenJoints(arm.actuators, 5e-4)
    bank = McKibbenBank(arm.actuators)
    rng = np.random.default_rng(9)
    for _ in range(300):
        q = rng.uniform(-2.0, 2.0, 3)  # beyond the valid angle too (clipped contractions)
        tau = rng.uniform(-30.0, 30.0, 3)
        sigma = rng.uniform(0.0, 1.3, 3) * arm.sigma_max
        flags = joints.command(tau, sigma, q, q).copy()
        ref = bank.pressures_for(tau, sigma, q)
        scale = arm.actuators[0].muscle_pressure_max
        assert np.allclose(joints.P_cmd[0], ref.P1, rtol=0, atol=1e-9 * scale)
        assert np.allclose(joints.P_cmd[1], ref.P2, rtol=0, atol=1e-9 * scale)
        assert np.array_equal(flags, ref.torque_saturated)
        joints.P[:] = joints.P_cmd
        assert np.allclose(
            joints.torque(q, q), bank.torque(ref.P1, ref.P2, q, clip=True), rtol=1e-12, atol=1e-9
        )
        assert np.allclose(
            joints.stiffness(q), bank.stiffness(ref.P1, ref.P2, q, clip=True), rtol=1e-12, atol=1e-9
        )


def test_pressures_lag_their_set_points_first_order(arm):
    """A step in the yaw joint's stiffness command: P_t follows 1 - exp(-t / T) exactly.

    Zero torque at q = 0 asks for P1 = P2 = P_t / 2; the yaw joint stays at 0
    (the pitch joints' motion in the vertical plane exerts no yaw torque), so
    the set point is constant after the step and the exact exponential update
    leaves only round-off.
    """
    sim = ArmSimulator(arm, "mckibben")

    def ctrl(t, q, qdot):
        return Command(np.zeros(3), arm.sigma_max * (0.5 if t == 0 else 1.0))

    traj = sim.run(np.zeros(3), 0.1, ctrl)
    assert np.all(traj.q[:, 0] == 0.0)
    total = traj.pressures[:, 0, :].sum(axis=1)
    pair = arm.actuators[0]
    k = int(round(pair.pressure_time_constant / 1e-3))  # the step is commanded at tick 1
    frac = (total[1 + k] - total[0]) / (pair.total_pressure_max - total[0])
    assert frac == pytest.approx(1 - math.exp(-1), abs=1e-9)


@pytest.mark.parametrize("joint_model", JOINT_MODELS)
def test_fast_simulator_matches_the_reference_path(arm, joint_model):
    """Every speed-up on (ABA, float McKibben path, broad phase) against every one off.

    The two compute the same equations in different operation orders, so the
    trajectories differ by round-off carried through a stable closed loop and
    an impact on the sensor: measured about 1e-14 rad, held to 1e-9.
    """
    q_touch, sensor = _contact_setup(arm)
    ctrl = ArimotoController(arm, q_touch + np.array([0.0, 0.25, 0.0]), Kp=KP, Kd=KD)
    runs = [
        ArmSimulator(arm, joint_model, contacts=[sensor], reference=ref).run(
            np.array([0.0, 0.1, 0.6]), 0.6, ctrl
        )
        for ref in (False, True)
    ]
    assert runs[0].contact_force.max() > 10.0  # the impact happened
    assert np.max(np.abs(runs[0].q - runs[1].q)) < 1e-9
    assert (
        np.max(np.abs(runs[0].contact_force - runs[1].contact_force))
        < 1e-8 * runs[1].contact_force.max() + 1e-9
    )


def test_trajectory_figures_on_a_known_signal():
    """final_error, overshoot, peak force and impulse on hand-made samples."""
    t = np.arange(0, 5001) * 1e-3
    q = np.stack([1.0 - np.exp(-t) * np.cos(3 * t), np.zeros_like(t)], axis=1)  # 0 -> 1, and still
    force = np.where((t >= 1.0) & (t <= 2.0), 10.0, 0.0)[:, None]
    n = len(t)
    traj = Trajectory(
        "mckibben",
        t,
        q,
        np.zeros((n, 2)),
        np.zeros((n, 2)),
        np.zeros((n, 2)),
        np.zeros((n, 2)),
        np.zeros((n, 2)),
        np.zeros((n, 2), bool),
        ("s",),
        force,
        np.zeros((n, 1, 3)),
        None,
        None,
        None,
        5e-4,
        1e-3,
        0.5,
    )
    assert traj.duration == pytest.approx(5.0) and traj.real_time_factor == pytest.approx(10.0)
    assert np.allclose(traj.final_error([1.0, 0.0]), [math.exp(-5) * abs(math.cos(15)), 0.0])
    # Peak of -exp(-t) cos(3t) past 1: at tan(3t) = -1/3, t = (pi - atan(1/3)) / 3.
    tp = (math.pi - math.atan(1 / 3)) / 3
    expected = 100 * -math.exp(-tp) * math.cos(3 * tp)
    assert traj.overshoot([1.0, 0.0])[0] == pytest.approx(expected, rel=1e-4)
    assert traj.overshoot([1.0, 0.0])[1] == 0.0
    assert traj.peak_contact_force()[0] == 10.0
    # 10 N for 1 s; the trapezoid rule adds half a sample at the falling edge: 10 N x 0.5 ms.
    assert traj.impulse(3.0)[0] == pytest.approx(10.005, rel=1e-9)


def test_vsa_stiffness_follows_its_command(arm):
    """First-order lag by default; with a rate limit, never faster than the limit."""

    def ctrl(t, q, qdot):
        return Command(np.zeros(3), arm.sigma_max * (0.4 if t == 0 else 1.0))

    T = arm.actuators[0].pressure_time_constant
    traj = ArmSimulator(arm, "vsa").run(np.zeros(3), 0.1, ctrl)
    k = int(round(T / 1e-3))
    frac = (traj.sigma[1 + k, 0] - traj.sigma[0, 0]) / (arm.sigma_max[0] - traj.sigma[0, 0])
    assert frac == pytest.approx(1 - math.exp(-1), abs=1e-9)
    rate = 20.0  # N m/(rad s)
    traj = ArmSimulator(arm, "vsa", sigma_rate_max=rate).run(np.zeros(3), 0.1, ctrl)
    assert np.max(np.diff(traj.sigma, axis=0)) <= rate * 1e-3 * (1 + 1e-9)
    assert traj.sigma[-1, 1] < arm.sigma_max[1]  # 6.7 N m/rad to climb at 20 N m/(rad s)


def test_contact_damping_uses_the_relative_velocity(arm):
    """Penalty force k delta + c n.(v_p - v_body): a body moving into the arm pushes harder."""
    from safe_brachistochrone.sim.contact import ContactSet

    q = np.array([0.0, 0.3, 0.6])
    model, data = arm.model, arm.model.createData()
    pin.framesForwardKinematics(model, data, q)
    centre = data.oMf[model.getFrameId("tool")].translation + np.array([0.0, 0.0, -0.08])
    velocity = np.array([0.0, 0.0, 0.2])  # m/s, up into the forearm
    k, c = 2e4, 100.0
    fixed = ContactBody(coal.Box(0.08, 0.08, 0.08), pin.SE3(np.eye(3), centre), k, c, "fixed")
    moving = ContactBody(
        coal.Box(0.08, 0.08, 0.08),
        lambda t: pin.SE3(np.eye(3), centre + velocity * t),
        k,
        c,
        "moving",
    )
    out = {}
    for body in (fixed, moving):
        contacts = ContactSet(model, arm.collision_model, [body])
        tau, force = np.zeros(3), np.zeros((1, 3))
        contacts.forces(q, np.zeros(3), 0.0, tau, force)
        out[body.name] = (tau, force[0])
        assert contacts.min_distance(q, 0.0) < 0  # overlapping
    f_fixed, f_moving = out["fixed"][1], out["moving"][1]
    normal = -f_fixed / np.linalg.norm(f_fixed)  # from the arm towards the body
    # The body's finite-difference velocity is exact for a constant velocity.
    expected = np.linalg.norm(f_fixed) - c * normal @ velocity
    assert np.linalg.norm(f_moving) == pytest.approx(expected, rel=1e-9)
    assert np.linalg.norm(f_moving) > np.linalg.norm(f_fixed)
    # Same point and direction: the generalized forces scale with the force.
    ratio = np.linalg.norm(f_moving) / np.linalg.norm(f_fixed)
    assert np.allclose(out["moving"][0], ratio * out["fixed"][0], rtol=1e-9)


def test_contact_body_validation():
    with pytest.raises(InvalidInputError, match="Coal shape"):
        ContactBody("box", pin.SE3.Identity())
    with pytest.raises(InvalidInputError, match="placement"):
        ContactBody(coal.Sphere(0.1), np.eye(4))
    with pytest.raises(InvalidInputError, match="damping"):
        ContactBody(coal.Sphere(0.1), pin.SE3.Identity(), damping=np.nan)
    with pytest.raises(InvalidInputError, match="size"):
        ForceSensor([0.5, 0.0, 0.0], size=(0.1, -0.1, 0.1))
    with pytest.raises(InvalidInputError, match="position"):
        ForceSensor([0.5, 0.0])
    body = ContactBody(coal.Sphere(0.1), lambda t: "not a placement", name="odd")
    with pytest.raises(InvalidInputError, match="odd: placement"):
        body.placement_at(0.0)
    sensor = ForceSensor([0.5, 0.0, 0.1])
    assert not sensor.moving and isinstance(sensor.shape, coal.Box)
    assert np.allclose(sensor.placement_at(3.0).translation, [0.5, 0.0, 0.1])


def test_vsa_commands_on_floats_are_the_vectorised_ones_bit_for_bit(arm):
    """The VSA joints' float-by-float command (clamp, saturation flags) and the rotor steps
    after it, against the NumPy path: the same operations, equal bit for bit."""
    fast, slow = (VSAJoints(arm.actuators, 5e-4, 1e-3, vectorised=v) for v in (False, True))
    rng = np.random.default_rng(12)
    q = np.zeros(3)
    for joints in (fast, slow):
        joints.reset(q, np.zeros(3), arm.sigma_max, False)
    saturated = 0
    for k in range(200):
        tau = rng.uniform(-15.0, 15.0, 3)
        sigma = rng.uniform(-0.2, 1.3, 3) * arm.sigma_max  # beyond the range both ways
        v = rng.normal(size=3)
        flags = [joints.command(tau, sigma, q, v) for joints in (fast, slow)]
        assert flags[0].dtype == flags[1].dtype == bool and np.array_equal(*flags), k
        saturated += flags[0].any()
        for joints in (fast, slow):
            joints.advance(5e-4, q, v)
        assert np.array_equal(fast.state(), slow.state()), k
        assert np.array_equal(fast.torque(q, v), slow.torque(q, v)), k
    assert 0 < saturated < 200  # both answers of the saturation test were met
