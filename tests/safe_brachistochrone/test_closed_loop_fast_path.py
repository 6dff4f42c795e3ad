"""The closed loop's shortcuts against the obvious paths they replace, on the same inputs.

Each shortcut computes the same numbers in fewer operations, so the tests
ask for equality (bit for bit, ``np.array_equal``), not closeness: a pruned
pair is one whose exact distance cannot be the answer, a remembered value is
one computed for the same inputs, a Python loop over three floats makes the
same comparisons as NumPy.
"""

import concurrent.futures as cf
import math
from dataclasses import replace

import coal
import numpy as np
import pinocchio as pin
import pytest

from cforce.checks import all_finite
from cforce.geometry.armdepth import ArmDepth
from cforce.geometry.render import render_depth
from safe_brachistochrone.closed_loop.arm_intervals import LastIntervals
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.controller import PersonMotion
from safe_brachistochrone.closed_loop.ground_truth import TrueDistance
from safe_brachistochrone.closed_loop.intrusion import Intrusion
from safe_brachistochrone.closed_loop.perception import DepthPipeline, shared_atlas
from safe_brachistochrone.closed_loop.run import TrialSpec, _controller, run_trial
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.campaign import run_fault_study
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.sim.contact import ContactBody, ContactSet

#: The fields of a run's log: all must be equal bit for bit between the two paths.
LOGS = (
    "t",
    "q",
    "qdot",
    "tau_C",
    "F_R",
    "tau",
    "sigma",
    "distance",
    "contact_force",
    "degraded",
    "fallback",
)


def _hand(speed: float, target=(0.5, 0.0, 0.36), hold: float = 0.6) -> Intrusion:
    """A hand reaching from the front into the arm's sweep, arriving at 0.6 s."""
    return Intrusion(start=(0.85, 0.05, 0.55), target=target, speed=speed, t_arrive=0.6, hold=hold)


@pytest.fixture(scope="module")
def quick_config():
    config = ClosedLoopConfig().quick(max_duration=1.8)
    monitor = replace(config.monitor, stop_on_failure=False, after_contact=0.3)
    return replace(config, monitor=monitor)


@pytest.mark.parametrize(
    ("fault", "fallback", "law"),
    [
        ("none", True, "blended"),
        ("blackout", False, "blended"),
        ("blackout", True, "blended"),
        ("none", True, "V-VST"),
    ],
)
def test_a_run_is_the_same_with_and_without_the_shortcuts(quick_config, fault, fallback, law):
    """The whole closed loop, fast against reference: every log, the outcome and the figures.

    Without a fault the arm keeps clear of a hand at 0.2 m/s (under the
    campaign's blended law and under V-VST); blinded from 0.3 s with no fallback
    it sweeps into a hand waiting on its path (the contact path); with the
    fallback, the fault study's claim run: the fallback's law and gains.
    """
    if fault == "none":
        config = replace(quick_config, task=replace(quick_config.task, max_duration=1.0))
        spec = TrialSpec(config, _hand(0.2), "md", law, "none", fallback, seed=3)
    else:
        hand = _hand(1.0, target=(0.58, 0.0, 0.33), hold=1.5)
        spec = TrialSpec(quick_config, hand, "md", law, "blackout", fallback, seed=3)
    fast = run_trial(spec)
    slow = run_trial(spec, reference=True)
    for name in LOGS:
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.outcome == slow.outcome
    assert fast.min_distance == slow.min_distance and fast.peak_force == slow.peak_force
    summaries = [r.summary(0).to_dict() | {"wall_time_s": 0} for r in (fast, slow)]
    assert summaries[0] == summaries[1]
    if fault == "blackout" and not fallback:  # the contact path ran on both sides
        assert fast.peak_force > 0 and fast.min_distance < 0
    elif fault == "blackout":  # the fallback acted
        assert fast.fallback.any()
    else:
        assert fast.min_distance > 0


def _contact_set(arm, human):
    person = PersonMotion(human)
    contacts = ContactSet(arm.model, arm.collision_model, person.contact_bodies())
    contacts.broad_margin = 0.05
    return contacts, person


def test_nearby_pairs_and_the_minimum_match_every_pair_computed():
    """The pruned broad phase: the exact minimum and the exact within-margin flags."""
    arm = load_arm()
    contacts, person = _contact_set(arm, _hand(0.4).human())
    rng = np.random.default_rng(5)
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    close = 0
    for k in range(300):
        q, t = rng.uniform(lo, hi), float(rng.uniform(0.0, 3.0))
        pairs = contacts.pair_distances(q, t)
        best, flags = contacts.nearby(q, t)
        assert best == min(pairs), k
        assert flags == [d <= contacts.broad_margin for d in pairs], k
        assert contacts.nearby(q, t) == (best, flags)  # remembered: the same answer
        close += any(flags)
    contacts.exhaustive = True
    assert contacts.nearby(q, t) == (best, flags)
    assert 0 < close < 300  # both sides of the margin were met


def test_the_ground_truth_at_a_tick_is_the_true_distance_including_the_base():
    """``at_tick`` (the contact set's minimum plus the base) against the exhaustive minimum."""
    arm = load_arm()
    truth = TrueDistance(arm.model, arm.collision_model)
    rng = np.random.default_rng(8)
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    closest = set()
    for k in range(150):
        # Two capsules anywhere around the arm, from touching the base to out of reach.
        primitives = [
            (
                coal.Capsule(0.04, 0.2),
                pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.7, 0.7, 3)),
            )
            for _ in range(2)
        ]
        bodies = [
            ContactBody(shape=shape, placement=placement, name=f"b{j}")
            for j, (shape, placement) in enumerate(primitives)
        ]
        contacts = ContactSet(arm.model, arm.collision_model, bodies)
        contacts.broad_margin = 0.05
        q, t = rng.uniform(lo, hi), float(k)
        d, i, _ = truth(q, primitives)
        assert truth.at_tick(contacts, q, t, primitives) == d == truth.exhaustive(q, primitives), k
        closest.add(arm.collision_model.geometryObjects[i].parentJoint == 0)
    assert closest == {True, False}  # the base and a moving link were each the closest


def test_last_intervals_cast_once_per_configuration_and_equal_the_plain_caster():
    arm, cam, _, _ = shared_atlas("softarm", ClosedLoopConfig().perception)
    plain = ArmDepth(arm.model, arm.collision_model, cam)
    memo = LastIntervals(arm.model, arm.collision_model, cam)
    for q in (np.array([0.1, -0.3, 0.9]), np.array([0.4, -0.2, 0.7])):
        near, far = memo.intervals(q)
        again = memo.intervals(q.copy())
        assert again[0] is near and again[1] is far
        ref_near, ref_far = plain.intervals(q)
        assert np.array_equal(near, ref_near) and np.array_equal(far, ref_far)
        assert np.isfinite(near).any()  # the arm is in view
        with pytest.raises(ValueError):
            near[0, 0] = 0.0  # read-only: no caller can change what the next one gets
    assert memo.casts == 2


@pytest.mark.parametrize("size", [0, 1, 3, 32, 33, 500])
def test_all_finite_is_numpys_test(size):
    rng = np.random.default_rng(size)
    for bad in (None, math.nan, math.inf, -math.inf):
        x = rng.normal(size=size) * 1e300
        if bad is not None and size:
            x[rng.integers(size)] = bad
        assert all_finite(x) == bool(np.all(np.isfinite(x)))
        assert all_finite(x.reshape(-1, 1)) == bool(np.all(np.isfinite(x)))


def test_the_fault_study_may_run_the_fallback_arm_alone(quick_config):
    config = replace(quick_config, task=replace(quick_config.task, max_duration=1.0))
    with cf.ThreadPoolExecutor(1) as executor:
        study = run_fault_study(
            1, seed=2, faults=["blackout"], config=config, fallbacks=(True,), executor=executor
        )
    entry = study["faults"]["blackout"]
    assert set(entry) == {"fallback"} and entry["fallback"]["n_trials"] == 1
    assert [t["fallback"] for t in study["trials"]] == [True]
    for bad in ((), (True, True), ("yes",)):
        with pytest.raises(InvalidInputError, match="fallbacks"):
            run_fault_study(1, faults=["blackout"], config=config, fallbacks=bad)


def test_the_reference_flag_reaches_the_simulator_and_the_pipeline(quick_config, monkeypatch):
    """``reference=True`` really takes the obvious paths (else the run test compares nothing)."""
    calls = {"at_tick": 0}
    original = TrueDistance.at_tick

    def counting(self, *args):
        calls["at_tick"] += 1
        return original(self, *args)

    monkeypatch.setattr(TrueDistance, "at_tick", counting)
    config = replace(quick_config, task=replace(quick_config.task, max_duration=0.2))
    spec = TrialSpec(config, _hand(0.3), "md", "blended", "none", True, seed=1)
    run_trial(spec, reference=True)
    assert calls["at_tick"] == 0
    run_trial(spec)
    assert calls["at_tick"] > 0


def test_the_held_c_obstacle_is_dilated_only_when_used(quick_config, monkeypatch):
    """Blinded with the fallback, the reference dilates the held C-obstacle at every step and
    the default only when it is due (every ``dilate_period``); both runs log the same numbers."""
    calls = {"held": 0}
    original = DepthPipeline.held

    def counting(self, t):
        calls["held"] += 1
        return original(self, t)

    monkeypatch.setattr(DepthPipeline, "held", counting)
    config = replace(quick_config, task=replace(quick_config.task, max_duration=1.0))
    spec = TrialSpec(config, _hand(0.3), "md", "blended", "blackout", True, seed=1)
    slow = run_trial(spec, reference=True)
    held_slow, calls["held"] = calls["held"], 0
    fast = run_trial(spec)
    assert fast.fallback.any()
    for name in LOGS:
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    # Blind from 0.3 s to 1 s: the reference asks at each of the fallback's ~700 steps,
    # the default once per dilate_period (0.25 s) of it, a few times.
    period = config.perception.dilate_period
    assert held_slow > 0.7 * int(slow.fallback.sum())
    assert 1 <= calls["held"] <= math.ceil(0.7 / period) + 1


def test_the_controllers_set_point_is_the_tasks_bit_for_bit(quick_config):
    """The controller's minimum-jerk set point (arrays made once) against the config's."""
    spec = TrialSpec(quick_config, _hand(0.3), "md", "blended", "none", True, seed=1)
    controller = _controller(spec, ())
    task = quick_config.task
    for t in np.concatenate([[-1.0, 0.0, task.move_time, 9.0], np.linspace(0, 3, 301)]):
        assert np.array_equal(controller.reference(float(t)), task.reference(float(t))), t


def test_the_arm_rendered_from_its_self_filter_cast_is_the_arm_rendered(quick_config):
    """A frame's image with the arm's near depth from its cast (``LastIntervals``), against
    the arm rendered with the person: equal bit for bit, the arm in front and behind."""
    arm, cam, _, _ = shared_atlas("softarm", quick_config.perception)
    caster = LastIntervals(arm.model, arm.collision_model, cam)
    spec = TrialSpec(quick_config, _hand(0.3), "md", "blended", "none", True, seed=1)
    pipeline = _controller(spec, ()).pipeline
    person = PersonMotion(_hand(0.3).human())
    rng = np.random.default_rng(4)
    lo, hi = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    both = 0
    for k in range(40):
        q, t = rng.uniform(lo, hi), float(rng.uniform(0.0, 2.0))
        full = render_depth(cam, list(person.primitives(t)) + pipeline.arm_primitives(q))
        image = render_depth(cam, person.primitives(t))
        hand = np.isfinite(image)
        np.minimum(image, caster.intervals(q)[0], out=image)
        assert np.array_equal(image, full), k
        both += bool(np.any(hand & np.isfinite(caster.intervals(q)[0])))
    assert both > 0  # the arm and the hand met on some pixels
