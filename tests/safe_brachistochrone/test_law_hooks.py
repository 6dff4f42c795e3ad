"""The hooks every controller calls for every law: ``stiffness_at``, ``for_motion``, ``figures``.

A map of ``(qdot, F_R)`` answers them with its own :meth:`stiffness`, itself and ``None``;
MPC-VST (:class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`) overrides them. The
fast path (:class:`~safe_brachistochrone.control.law_step.JointStiffness`) is held to the
law's own hook bit for bit: the same operations on the same numbers, so equality
(``np.array_equal``), not closeness.
"""

import numpy as np
import pytest

from safe_brachistochrone.closed_loop.config import LawConfig
from safe_brachistochrone.closed_loop.factories import make_law
from safe_brachistochrone.control.law_step import JointStiffness
from safe_brachistochrone.control.laws import Law, StiffnessLaw
from safe_brachistochrone.control.mpc_arm import MPCArmLaw
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import LawController, Table1Setup, make_laws
from tests.law_cases import GOAL, MAPS, Q0, K


@pytest.mark.parametrize("name", MAPS)
def test_a_maps_hooks_are_its_stiffness_itself_and_nothing(arm, name):
    """Time, configuration and the perceived C-obstacle change nothing for a map, and the
    fast path's hook gives the law's own bit for bit."""
    law = make_law(name, arm, LawConfig())
    fast = JointStiffness(law)
    rng = np.random.default_rng(3)
    for _ in range(200):
        t, q = rng.uniform(0, 5), rng.uniform(-2, 2, 3)
        qdot = rng.normal(size=3) * rng.choice([1e-3, 1.0, 30.0])
        F_R = np.abs(rng.normal(size=3)) * rng.integers(2) * 10.0
        occupied = rng.random((8, 8, 8)) < 0.2 if rng.integers(2) else None
        want = law.stiffness(qdot, F_R)
        assert np.array_equal(law.stiffness_at(t, q, qdot, F_R, occupied), want)
        assert np.array_equal(fast.stiffness_at(t, q, qdot, F_R, occupied), want)
    assert np.array_equal(law.stiffness_at(0.0, Q0, np.ones(3)), law.stiffness(np.ones(3)))
    assert law.for_motion(Q0, GOAL) is law and law.figures() is None


def _drive(stiffness_at) -> np.ndarray:
    """60 control steps (1 ms) of the yaw at 0.5 rad/s: three re-solve periods."""
    qdot = np.array([0.5, 0.0, 0.0])
    return np.array([stiffness_at(1e-3 * k, Q0 + 1e-3 * k * qdot, qdot) for k in range(60)])


def test_mpc_vst_overrides_the_hooks_and_the_fast_path_asks_it(arm):
    """MPC-VST is a StiffnessLaw that refuses the map call, plans afresh for a new motion,
    and through the fast path's hook gives what it gives itself (two twin laws, the same
    inputs: the same stiffness and counts; the re-solve times are the machine's)."""
    law = MPCArmLaw(arm, Q0, GOAL, K)
    assert isinstance(law, StiffnessLaw) and law.name == Law.MPC_VST.value
    with pytest.raises(InvalidInputError, match="stiffness_at"):
        law.stiffness(np.zeros(3))
    goal = np.array([0.5, -0.3, 0.9])
    other = law.for_motion(np.zeros(3), goal)
    assert isinstance(other, MPCArmLaw) and other is not law
    assert np.array_equal(other.q_goal, goal) and other.figures()["resolves"] == 0
    twin = MPCArmLaw(arm, Q0, GOAL, K)
    direct = _drive(law.stiffness_at)
    fast = _drive(JointStiffness(twin).stiffness_at)
    assert np.array_equal(direct, fast)
    timing = ("resolve_ms_median", "resolve_ms_p99", "over_budget")
    counts = [{k: v for k, v in f.figures().items() if k not in timing} for f in (law, twin)]
    assert counts[0] == counts[1] and counts[0]["resolves"] >= 2


def test_table_i_controller_plans_the_runs_motion_and_reports_the_laws_figures(arm):
    """A map's record is the safety filter's alone; MPC-VST's controller drives a law made
    for its run's motion (from 0 to ``q_ref``) and adds its figures under ``"mpc"``."""
    setup = Table1Setup()
    vvst = LawController(arm, setup, make_laws(arm, setup)["V-VST"])
    assert "mpc" not in vvst.activity
    law = MPCArmLaw(arm, Q0, GOAL, setup.K_sigma)
    control = LawController(arm, setup, law, q_ref=setup.clamp_q_ref)
    assert control.law is not law and np.array_equal(control.law.q0, np.zeros(arm.nq))
    assert np.array_equal(control.law.q_goal, np.asarray(setup.clamp_q_ref, dtype=float))
    record = control.activity["mpc"]  # before the run: no re-solve (the times are nan)
    assert record.keys() == control.law.figures().keys() and record["resolves"] == 0
