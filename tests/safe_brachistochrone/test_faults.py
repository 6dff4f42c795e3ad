"""Fault injection and the perception watchdog: each fault is noticed within its stated time."""

import math

import numpy as np
import pytest

from safe_brachistochrone.closed_loop.faults import (
    FAULT_NAMES,
    Blackout,
    ExtraLatency,
    FaultInjector,
    Frame,
    HeavyNoise,
    PerceptionWatchdog,
    PixelDropout,
    StaleFrames,
    named_fault,
    valid_fraction,
)
from safe_brachistochrone.errors import InvalidInputError

PERIOD = 1.0 / 30.0  # s, the camera's frame period
LATENCY = 0.03  # s, the nominal sensor latency
CONTROL_DT = 1e-3  # s
FAULT_START = 0.5  # s


def _scene(k: int, rng: np.random.Generator) -> np.ndarray:
    """A 60 x 80 depth image: a wall at 2 m with 5 mm sensor noise and a few free pixels."""
    depth = 2.0 + rng.normal(0.0, 0.005, (60, 80))
    depth[:5, :] = np.inf
    depth[20:30, 10 + k % 40 : 20 + k % 40] = 1.2  # a moving object on a minority of pixels
    return depth


def _run(faults, watchdog=None, duration=1.2, seed=1):
    """Feed a 30 Hz stream through the injector and watchdog; return (times, ok flags, watchdog)."""
    rng = np.random.default_rng(seed)
    injector = FaultInjector(faults, rng=seed)
    wd = watchdog or PerceptionWatchdog()
    pending: list[Frame] = []
    n_frames = int(duration / PERIOD)
    captured = [Frame(k * PERIOD, k * PERIOD + LATENCY, _scene(k, rng)) for k in range(n_frames)]
    delivered = [f for f in (injector.apply(c) for c in captured) if f is not None]
    pending = sorted(delivered, key=lambda f: f.t_arrival)
    times = np.arange(0.0, duration, CONTROL_DT)
    ok = np.empty(times.size, dtype=bool)
    i = 0
    for k, t in enumerate(times):
        while i < len(pending) and pending[i].t_arrival <= t:
            wd.receive(pending[i])
            i += 1
        ok[k] = wd.health(t).ok
    return times, ok, wd


def _first_bad(times, ok, after=0.0):
    bad = np.flatnonzero(~ok & (times >= after))
    return times[bad[0]] if bad.size else math.inf


def test_no_fault_stays_healthy_after_startup():
    times, ok, _ = _run(())
    assert ok[times > 0.1].all()


@pytest.mark.parametrize(
    "name, bound",
    [
        # frames stop / frozen capture time: max_age after the last good capture (which is at
        # most one period before the fault starts) plus one control step.
        ("blackout", PERIOD + 0.1 + CONTROL_DT),
        ("stale", PERIOD + 0.1 + CONTROL_DT),
        # all-invalid or 20 % dropout frames: the first faulty frame's arrival.
        ("blackout_invalid", PERIOD + LATENCY + CONTROL_DT),
        ("dropout20", PERIOD + LATENCY + CONTROL_DT),
        # re-stamped frozen image: the third identical frame (max_repeats=3).
        ("stale_restamped", 3 * PERIOD + LATENCY + CONTROL_DT),
        # noise: the second noisy frame.
        ("noise", 2 * PERIOD + LATENCY + CONTROL_DT),
        # 100 ms late: the nominal age of 0.03-0.063 s grows past max_age=0.1 s before the first
        # late frame even arrives.
        ("latency100ms", PERIOD + 0.1 + CONTROL_DT),
    ],
)
def test_each_fault_detected_within_stated_time(name, bound):
    times, ok, wd = _run(named_fault(name, start=FAULT_START))
    assert ok[(times > 0.1) & (times < FAULT_START)].all()
    detected = _first_bad(times, ok, after=FAULT_START)
    assert detected - FAULT_START <= bound, (name, detected)
    # and it stays detected while the fault lasts (to the end of the run)
    assert not ok[times >= detected + 0.2].any()


def test_fault_names_all_build():
    for name in FAULT_NAMES:
        faults = named_fault(name, start=0.2)
        assert (name == "none") == (len(faults) == 0)
    with pytest.raises(InvalidInputError, match="unknown fault 'smoke'"):
        named_fault("smoke")


def test_dropout_fraction_and_noise_level():
    frame = Frame(0.0, 0.03, np.full((120, 160), 2.0))
    out = FaultInjector([PixelDropout(fraction=0.2)], rng=3).apply(frame)
    assert valid_fraction(out.depth) == pytest.approx(0.8, abs=0.01)  # 19,200 pixels: sd 0.003
    noisy = FaultInjector([HeavyNoise(sigma_m=0.08)], rng=3).apply(frame)
    assert np.nanstd(noisy.depth) == pytest.approx(0.08, rel=0.03)
    late = FaultInjector([ExtraLatency(delay=0.1)]).apply(frame)
    assert late.t_arrival == pytest.approx(0.13)
    assert FaultInjector([Blackout(mode="stop")]).apply(frame) is None
    blind = FaultInjector([Blackout(mode="invalid")]).apply(frame)
    assert valid_fraction(blind.depth) == 0.0


def test_stale_frames_repeat_the_last_good_image():
    inj = FaultInjector([StaleFrames(start=0.1)])
    a = inj.apply(Frame(0.0, 0.03, np.full((2, 2), 1.0)))
    b = inj.apply(Frame(0.1, 0.13, np.full((2, 2), 5.0)))
    assert b.t_capture == a.t_capture and np.array_equal(b.depth, a.depth)
    assert b.t_arrival == pytest.approx(0.13)


def test_the_noise_estimate_recovers_a_known_sigma():
    wd = PerceptionWatchdog(max_noise_m=1.0)
    rng = np.random.default_rng(0)
    for k in range(2):
        wd.receive(Frame(k * PERIOD, k * PERIOD, 2.0 + rng.normal(0.0, 0.02, (60, 80))))
    # 4,800 pixels: the median-based estimate has a relative sd of about 2 %.
    assert wd.health(PERIOD).noise_m == pytest.approx(0.02, rel=0.08)


def test_bad_parameters_are_refused():
    with pytest.raises(InvalidInputError, match="fraction"):
        PixelDropout(fraction=1.5)
    with pytest.raises(InvalidInputError, match="mode"):
        Blackout(mode="dark")
    with pytest.raises(InvalidInputError, match="duration"):
        ExtraLatency(duration=0.0)
    with pytest.raises(InvalidInputError, match="max_age"):
        PerceptionWatchdog(max_age=0.0)


# ------------------------------------------------------------------ faults in the closed loop
@pytest.fixture(scope="module")
def blackout_runs():
    """A hand reaching onto the arm's forearm at 0.5 m/s while the camera is blind from 0.3 s on."""
    from safe_brachistochrone.closed_loop.intrusion import Intrusion, planned_points
    from safe_brachistochrone.closed_loop.run import ClosedLoopConfig, run_closed_loop

    config = ClosedLoopConfig().quick()
    _, elbow, tool = planned_points(config, 1.5)
    spot = elbow + 0.7 * (tool - elbow)
    intrusion = Intrusion(
        start=tuple(spot + np.array([0.25, 0.0, 0.2])),
        target=tuple(spot),
        speed=0.5,
        t_arrive=1.5,
        hold=1.0,
    )
    runs = {
        fb: run_closed_loop(
            config, intrusion, "md", "blended", fault="blackout", fallback=fb, fault_start=0.3
        )
        for fb in (True, False)
    }
    return config, runs


def test_blackout_is_noticed_within_the_stated_time(blackout_runs):
    config, runs = blackout_runs
    for run in runs.values():
        # the last frame before 0.3 s is at most one period old: max_age + period + one step
        assert (
            run.detection_delay <= config.watchdog.max_age + PERIOD + config.task.control_dt + 1e-9
        )
    assert runs[True].fallback[runs[True].t > 0.3 + 0.15].all()
    assert not runs[False].fallback.any()


def test_fallback_lowers_stiffness_and_speed(blackout_runs):
    """In fallback the blended law sees |F_R| + F_blind: sigma |qdot| <= the lowered allowance."""
    from safe_brachistochrone.hardware.arm import load_arm

    config, runs = blackout_runs
    arm = load_arm()
    fb = runs[True]
    steps = fb.fallback
    allowance = np.asarray(config.law.K_sigma) * max(
        1.0 - config.fallback.F_blind / config.law.gamma_F0, 0.0
    )  # N m/s
    floor = arm.levels["cf_vst_b_floor"] * arm.sigma_max
    bound = np.maximum(
        floor, np.where(np.abs(fb.qdot) > 0, allowance / np.maximum(np.abs(fb.qdot), 1e-12), np.inf)
    )
    assert np.all(fb.sigma[steps] <= np.minimum(bound[steps], arm.sigma_max) + 1e-9)
    assert np.abs(fb.qdot).max() < np.abs(runs[False].qdot).max()


def test_blind_contact_stays_within_the_iso_hand_limit(blackout_runs):
    """The camera does not see the hand: the arm touches it, within 2 x 140 N (ISO/TS 15066)."""
    _, runs = blackout_runs
    for run in runs.values():
        assert run.collided and run.outcome == "collided"
        assert 0.0 < run.peak_force <= 280.0
        assert run.impulse > 0.0
        assert np.all(np.isfinite(run.tau)) and np.all(np.isfinite(run.sigma))
    assert runs[True].peak_force < runs[False].peak_force


@pytest.mark.parametrize("fault", ["dropout20", "latency100ms", "stale_restamped"])
def test_other_faults_engage_the_fallback_without_nan(fault):
    from safe_brachistochrone.closed_loop.run import (
        ClosedLoopConfig,
        default_intrusion,
        run_closed_loop,
    )

    config = ClosedLoopConfig().quick(max_duration=2.0)
    run = run_closed_loop(
        config, default_intrusion(0.2), "md", "blended", fault=fault, fault_start=0.3
    )
    assert run.detection_delay <= 3 * PERIOD + LATENCY + 0.1 + 2 * config.task.control_dt
    assert run.fallback[-1]
    assert np.all(np.isfinite(run.tau)) and np.all(np.isfinite(run.sigma))
