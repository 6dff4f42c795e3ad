"""The integrated closed loop: a person reaching in, ground truth, outcomes, figures."""

import math
from dataclasses import replace

import numpy as np
import pytest

from safe_brachistochrone.closed_loop import (
    ClosedLoopConfig,
    ClosedLoopController,
    MonitorConfig,
    OutcomeMonitor,
    TaskConfig,
    contact_metrics,
    default_intrusion,
    reference,
    run_closed_loop,
)
from safe_brachistochrone.closed_loop.controller import PersonMotion
from safe_brachistochrone.closed_loop.ground_truth import TrueDistance
from safe_brachistochrone.closed_loop.intrusion import Intrusion, planned_points, sample_intrusions
from safe_brachistochrone.closed_loop.person_track import PersonTrack
from safe_brachistochrone.errors import InvalidInputError, NonFiniteStateError

CONFIG = ClosedLoopConfig().quick()


@pytest.fixture(scope="module")
def run():
    """The default situation: a hand comes into the middle of the arm's path at 0.2 m/s."""
    return run_closed_loop(CONFIG, default_intrusion(0.2), "md", "blended", seed=1)


def test_the_arm_reaches_its_target_around_the_hand(run):
    assert run.outcome == "reached"
    assert not run.collided
    assert run.min_distance > 0.0
    assert np.linalg.norm(run.q[-1] - run.q_target) < CONFIG.monitor.reach_tol
    # The person was seen and pushed the arm: F_R acted, and the blended law softened a joint.
    assert np.linalg.norm(run.F_R, axis=1).max() > 0.5
    assert (run.sigma < 0.999 * run.sigma[0]).any()
    # A healthy sensor raises no alarm (no false fallback).
    assert not run.degraded.any() and not run.fallback.any()
    # The run went on until the person had withdrawn, then stopped (not to the time limit).
    assert run.sim_time >= run.intrusion.t_end - 1e-9
    assert run.sim_time < CONFIG.task.max_duration


def test_the_safety_filter_sat_in_the_loop_and_stayed_idle(run):
    # The blended law meets sigma |qdot| <= K and the torque fits: nothing to change.
    record = run.filter_activity
    assert record["enabled"] and record["steps"] == run.t.size
    assert record["active_steps"] == 0 and record["torque_change_max_Nm"] == 0.0
    assert run.summary().filter_active_fraction == 0.0


def test_one_log_row_per_control_step_and_nothing_non_finite(run):
    dt = np.diff(run.t)
    assert dt == pytest.approx(np.full(dt.size, CONFIG.task.control_dt))
    for name in ("q", "qdot", "tau_C", "F_R", "tau", "sigma", "distance"):
        assert np.all(np.isfinite(getattr(run, name))), name
    assert run.frames == pytest.approx(run.sim_time * CONFIG.perception.frame_rate, abs=2)


def test_the_logged_distance_is_coal_exact_at_every_step(run):
    """The pruned distance equals the every-pair Coal distance (checked on 40 logged steps)."""
    from safe_brachistochrone.hardware.arm import load_arm

    arm = load_arm()
    truth = TrueDistance(arm.model, arm.collision_model)
    human = run.intrusion.human()
    for k in np.linspace(0, run.t.size - 1, 40).astype(int):
        exact = truth.exhaustive(run.q[k], human.primitives(run.t[k]))
        assert run.distance[k] == pytest.approx(exact, abs=1e-12)


def test_stiffness_stays_in_the_laws_range(run):
    from safe_brachistochrone.hardware.arm import load_arm

    arm = load_arm()
    floor = arm.levels["cf_vst_b_floor"] * arm.sigma_max
    assert np.all(run.sigma >= floor - 1e-9) and np.all(run.sigma <= arm.sigma_max + 1e-9)


def test_figures_are_written(run, tmp_path):
    from safe_brachistochrone.plotting.closed_loop import plot_cspace, plot_timeline, plot_workspace

    for fn, name in (
        (plot_cspace, "fig11.png"),
        (plot_workspace, "fig12.png"),
        (plot_timeline, "timeline.png"),
    ):
        path = fn(run, tmp_path / name)
        assert path.stat().st_size > 10_000
    assert run.occupied_at(float(run.t[np.argmin(run.distance)])).any()


def test_a_target_inside_the_c_obstacle_is_reported_early():
    """A hand resting on the arm's target: the paper's second failure mode, reported early."""
    config = replace(CONFIG, task=replace(CONFIG.task, max_duration=8.0))
    _, elbow, tool = planned_points(config, config.task.move_time)
    on_target = 0.5 * (elbow + tool)
    intrusion = Intrusion(
        start=tuple(on_target + np.array([0.3, 0.05, 0.15])),
        target=tuple(on_target + np.array([0.0, 0.0, 0.06])),
        speed=0.3,
        t_arrive=1.3,
        hold=math.inf,
    )
    result = run_closed_loop(config, intrusion, "md", "blended", seed=2)
    assert result.outcome == "target_unreachable"
    assert not result.collided
    # settled by the detector well before the time limit: the arm ends its move at 2.5 s, the
    # target has been blocked since the hand arrived, no progress for progress_time (1.5 s)
    assert (
        result.sim_time
        < config.task.move_time + config.monitor.progress_time + config.monitor.stall_time + 0.5
    )


def _monitor(**changes):
    config = ClosedLoopConfig(monitor=MonitorConfig(**changes))
    return OutcomeMonitor(config.monitor, np.asarray(config.task.q_target), person_t_end=math.inf)


def test_monitor_detects_the_repulsion_balancing_the_controller():
    """Low speed, large error, |F_R| opposing the PD torque: stalled_balance after stall_time."""
    m = _monitor()
    q = np.array([0.0, -0.3, 0.9])
    tau_pd = np.array([5.4, 0.0, 0.0])
    outcome = None
    t = 0.0
    while outcome is None and t < 3.0:
        outcome = m.update(
            t, q, np.zeros(3), -tau_pd, tau_pd, target_occupied=False, in_contact=False
        )
        t += 1e-3
    assert outcome == "stalled_balance"
    assert t == pytest.approx(m.config.stall_time, abs=2e-3)


def test_monitor_needs_a_balance_to_call_a_stall():
    m = _monitor()
    q = np.array([0.0, -0.3, 0.9])
    for k in range(3000):  # slow, far, but no repulsion: a slow motion, not a balance
        assert (
            m.update(k * 1e-3, q, np.zeros(3), np.zeros(3), np.array([5.0, 0, 0]), False, False)
            is None
        )


def test_monitor_reports_reached_and_contact():
    m = _monitor()
    target = np.asarray(m.q_target)
    assert (
        m.update(0.0, target, np.zeros(3), np.zeros(3), np.zeros(3), False, False) is None
    )  # person still there?
    m.person_t_end = 0.5
    assert m.update(0.6, target, np.zeros(3), np.zeros(3), np.zeros(3), False, False) == "reached"
    c = _monitor(after_contact=0.2)
    q = np.zeros(3)
    assert c.update(1.0, q, np.zeros(3), np.zeros(3), np.zeros(3), False, True) is None
    assert c.update(1.2, q, np.zeros(3), np.zeros(3), np.zeros(3), False, False) == "collided"
    assert c.contact_at == 1.0


def test_contact_metrics_of_a_half_sine():
    """Peak, impulse (2 F T / pi) and HIC of a half-sine pulse against the closed forms."""
    T, F = 0.02, 100.0
    t = np.linspace(0.0, 0.1, 10001)
    force = np.where(t < T, F * np.sin(np.pi * t / np.maximum(T, 1e-12)), 0.0)
    force[0] = 1e-9  # contact starts at t = 0
    peak, impulse, hic = contact_metrics(t, force, window=3.0, body_mass=0.6)
    assert peak == pytest.approx(F, rel=1e-6)
    assert impulse == pytest.approx(
        2 * F * T / np.pi, rel=1e-4
    )  # trapezoid on 2,000 samples per pulse
    assert hic > 0.0
    assert contact_metrics(t, np.zeros_like(t), 3.0, 0.6) == (0.0, 0.0, 0.0)


def test_no_nan_reaches_an_actuator(run, monkeypatch):
    """A non-finite C-force is caught in the loop before the command leaves it."""
    from cforce.forces import MDCForce

    monkeypatch.setattr(MDCForce, "force", lambda self, q, qdot=None, t=None: np.full(3, np.nan))
    with pytest.raises(NonFiniteStateError, match="non-finite C-force"):
        run_closed_loop(CONFIG, default_intrusion(0.2), "md", "blended", seed=1)


def test_non_finite_state_is_refused():
    controller = ClosedLoopController.__new__(ClosedLoopController)
    with pytest.raises(NonFiniteStateError, match="non-finite state"):
        controller(0.0, np.array([np.nan, 0.0, 0.0]), np.zeros(3))


def test_reference_is_minimum_jerk():
    c = ClosedLoopConfig().task
    assert reference(c, 0.0) == pytest.approx(c.q0)
    assert reference(c, c.move_time) == pytest.approx(c.q_target)
    mid = reference(c, 0.5 * c.move_time)
    assert mid == pytest.approx(0.5 * (np.asarray(c.q0) + np.asarray(c.q_target)))


def test_sampled_intrusions_start_at_rest_away_from_the_arm():
    config = ClosedLoopConfig()
    rng = np.random.default_rng(5)
    draws = sample_intrusions(rng, 20, config, speed_range=(0.05, 2.0))
    assert all(d.t_start >= 0.0 for d in draws)
    assert all(0.05 <= d.speed <= 2.0 for d in draws)
    again = sample_intrusions(np.random.default_rng(5), 20, config, speed_range=(0.05, 2.0))
    assert draws == again


def test_bad_input_is_refused():
    with pytest.raises(InvalidInputError, match="unknown C-force method 'magnet'"):
        run_closed_loop(CONFIG, default_intrusion(), method="magnet")
    with pytest.raises(InvalidInputError, match="unknown stiffness law"):
        run_closed_loop(CONFIG, default_intrusion(), law="stiff")
    with pytest.raises(InvalidInputError, match="joint_model"):
        TaskConfig(joint_model="rigid")
    with pytest.raises(InvalidInputError, match="speed"):
        Intrusion(start=(1, 0, 0), target=(0.5, 0, 0), speed=0.0, t_arrive=1.0)


# ---------------------------------------------------------------- the vision pipeline's pieces
def test_fill_invalid_matches_a_per_pixel_loop():
    from safe_brachistochrone.closed_loop.perception import fill_invalid

    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 3.0, (12, 15))
    depth[rng.random(depth.shape) < 0.3] = np.nan
    depth[rng.random(depth.shape) < 0.1] = np.inf
    depth[rng.random(depth.shape) < 0.05] = 0.0
    depth[:4, :4] = np.nan  # a hole wider than the window
    for window in (3, 5):
        fast = fill_invalid(depth, window)
        h = window // 2
        for r in range(depth.shape[0]):
            for c in range(depth.shape[1]):
                d = depth[r, c]
                if not (np.isnan(d) or d == 0):
                    assert fast[r, c] == d
                    continue
                # the window, edges replicated ("nearest"), as scipy's filter sees it
                rows = np.clip(np.arange(r - h, r + h + 1), 0, depth.shape[0] - 1)
                cols = np.clip(np.arange(c - h, c + h + 1), 0, depth.shape[1] - 1)
                block = depth[np.ix_(rows, cols)].ravel()
                valid = block[~np.isnan(block) & (block != 0)]
                if valid.size == 0:
                    assert np.isnan(fast[r, c])
                else:
                    assert fast[r, c] == valid.min()


class _FakeArmDepth:
    """An arm covering pixel column 0 of a 1 x 3 image between depths 1.0 and 1.1 m."""

    def __init__(self):
        self.covered = True

    def intervals(self, q):
        near = np.array([[1.0 if self.covered else np.inf, np.inf, np.inf]])
        far = np.array([[1.1 if self.covered else -np.inf, -np.inf, -np.inf]])
        return near, far


def test_occlusion_memory_keeps_what_the_arm_hides():
    from safe_brachistochrone.closed_loop.perception import DepthPipeline, PerceptionConfig

    pipe = DepthPipeline.__new__(DepthPipeline)
    pipe.config = PerceptionConfig()
    pipe._seen = None
    pipe._arm_depth = arm = _FakeArmDepth()
    q = np.zeros(3)
    # 1) the arm is elsewhere: a hand seen at 1.5 m on pixel 0 is remembered
    arm.covered = False
    frame = np.array([[1.5, np.inf, 2.0]])
    assert np.array_equal(pipe._behind_the_arm(frame, frame, q), frame)
    # 2) the arm covers pixel 0 (self-filtered to inf): the hand behind it is put back
    arm.covered = True
    observed = np.array([[1.02, np.inf, 2.0]])
    filtered = np.array([[np.inf, np.inf, 2.0]])
    assert pipe._behind_the_arm(filtered, observed, q)[0, 0] == 1.5
    # 3) a remembered depth inside the arm's span (1.0-1.1 m + margin) is not put back
    pipe._seen[0, 0] = 1.12
    assert pipe._behind_the_arm(filtered, observed, q)[0, 0] == np.inf
    # 4) seen again, free: the memory is cleared
    arm.covered = False
    clear = np.array([[np.inf, np.inf, 2.0]])
    pipe._behind_the_arm(clear, clear, q)
    arm.covered = True
    assert pipe._behind_the_arm(filtered, observed, q)[0, 0] == np.inf


def test_person_track_matches_the_human_arm_at_every_tick():
    """The vectorised placements of a run equal HumanArm.primitives' one-at-a-time ones.

    Tolerance 1e-12 (m, and for the rotation entries): the same formulas, evaluated in
    another order by NumPy's vectorised kernels, differ by a few ulps (measured 6e-16).
    """
    intrusions = sample_intrusions(np.random.default_rng(3), 3, speed_range=(0.05, 2.0))
    for intrusion in intrusions:
        track = PersonTrack(intrusion, 1e-3, 6000)
        human = intrusion.human()
        person = PersonMotion(human, track)
        for k in range(0, 6000, 101):
            exact = human.primitives(k * 1e-3)
            fast = person.primitives(k * 1e-3)
            for (shape, T), (fast_shape, U) in zip(exact, fast, strict=True):
                assert fast_shape is shape
                np.testing.assert_allclose(U.rotation, T.rotation, rtol=0, atol=1e-12)
                np.testing.assert_allclose(U.translation, T.translation, rtol=0, atol=1e-12)
        assert track.tick(0.5e-3) is None  # off the ticks: asked of the person directly
        off = person.primitives(0.5e-3)[2][1].translation
        np.testing.assert_allclose(off, human.primitives(0.5e-3)[2][1].translation, atol=0)


def test_the_timeline_draws_the_shading_its_label_promises(run):
    """The hand's holding interval is shaded on every axis; the fallback's shading is
    drawn when it acts, and the label says so when it does not (this run: no fallback)."""
    from safe_brachistochrone.plotting.closed_loop import cspace_figure, timeline_figure

    fig = timeline_figure(run)
    for ax in fig.axes[:4]:
        labels = [p.get_label() for p in ax.patches]
        assert "person's hand holding at its target" in labels
        assert "fallback acting" not in labels
    assert "no fallback in this run" in fig.axes[3].get_xlabel()
    cspace = cspace_figure(run)
    bars = [a for a in cspace.axes if a.get_ylabel().endswith("(rad)") or "t (s)" in a.get_ylabel()]
    assert any("time t (s)" in a.get_ylabel() for a in bars)  # the trajectory's colour bar
    assert any("closest approach (rad)" in a.get_ylabel() for a in bars)  # the C-obstacle's
