"""Runs that cannot be right or cannot end are refused before they start, the value named:
the one-joint comparison's steps and lengths, the arm simulator's duration."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import coal
import pinocchio as pin
import pytest

from cforce.geometry.camera import PinholeCamera
from cforce.scene.sensor import DepthSensor
from safe_brachistochrone import InvalidInputError
from safe_brachistochrone.closed_loop.config import TaskConfig
from safe_brachistochrone.experiments.campaign import run_fault_study
from safe_brachistochrone.experiments.one_joint import CompareScenario
from safe_brachistochrone.sim.contact import ContactBody
from safe_brachistochrone.sim.simulator import ArmSimulator


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(physics_dt=-1.0), "physics_dt must be a positive finite number, got -1"),
        (dict(duration=0.0), "duration must be a positive finite number, got 0"),
        (dict(duration=math.nan), "duration must be finite"),
        (dict(physics_dt=2e-3), "need physics_dt <= control_dt <= duration"),
        (dict(duration=1e9), r"duration / physics_dt = 4e\+12 exceeds the limit 1e\+08"),
        (dict(N=True), "N must be an integer"),
        (dict(K_sigma=True), "K_sigma must be a number"),
        (dict(obstacle_lo=2.0), "need obstacle_lo < obstacle_hi"),
        (dict(gamma_fraction=1.5), r"gamma_fraction must lie in \[0.0, 1.0\]"),
    ],
)
def test_compare_scenario_refuses_bad_fields(change, match):
    with pytest.raises(InvalidInputError, match=match):
        replace(CompareScenario(), **change)


def test_the_default_compare_scenario_passes():
    assert CompareScenario().duration == 4.0


@pytest.mark.parametrize(
    "duration, match",
    [
        (1e9, r"duration / physics_dt = 2e\+12 exceeds the limit 1e\+07"),
        (-1.0, "duration must be a positive"),
        (True, "duration must be a number"),
    ],
)
def test_simulator_refuses_a_run_before_allocating(arm, duration, match):
    sim = ArmSimulator(arm)
    start = time.perf_counter()
    with pytest.raises(InvalidInputError, match=match):
        sim.run([0.0, 0.0, 0.0], duration, None)
    assert time.perf_counter() - start < 1.0  # s: refused before the log is allocated


def test_booleans_are_not_numbers_anywhere():
    """``True`` is an int to Python, never a time, a gain or a focal length here."""
    cases = [
        (lambda: TaskConfig(physics_dt=True), "physics_dt must be a number"),
        (lambda: TaskConfig(q0=(True, 0.0, 0.0)), "q0 must hold"),
        (lambda: DepthSensor(latency=True), "latency"),
        (lambda: DepthSensor(dropout_rate=True), "dropout_rate"),
        (lambda: PinholeCamera(64, 48, True, 60.0, 31.5, 23.5), "fx must be a number"),
        (lambda: ContactBody(coal.Sphere(0.1), pin.SE3.Identity(), stiffness=True), "stiffness"),
    ]
    for make, match in cases:
        with pytest.raises(InvalidInputError, match=match):
            make()


@pytest.mark.parametrize("start", [math.nan, -1.0, math.inf])
def test_a_fault_study_refuses_a_bad_start_before_any_trial(start):
    """The trial specs are checked where they are made, not inside the workers."""
    t0 = time.perf_counter()
    with pytest.raises(InvalidInputError, match="fault_start"):
        run_fault_study(2, faults=["blackout"], fault_start=start, progress=False)
    assert time.perf_counter() - t0 < 5.0  # s: no closed-loop run started (each takes ~10 s)
