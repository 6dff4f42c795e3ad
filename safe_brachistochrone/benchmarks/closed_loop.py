"""The integrated closed loop: real-time factor with a 30 Hz camera, beside the loop without vision.

Measured on one core, sequentially, in the same run:

* ``closed_loop_rtf``: simulated seconds per wall second of the whole system
  (:func:`safe_brachistochrone.closed_loop.run.run_closed_loop`: 1 kHz control,
  the camera at 30 Hz rendering the person and the arm, sensor model,
  self-filter, the Eq. 2 C-obstacle on the 24^3 grid, the MD C-force, the
  blended law, Coal's true distance every step, the simulator with the
  person's three capsules as contact bodies);
* ``baseline_rtf``: the same simulator, contact bodies and duration under the
  plain Arimoto controller (no vision, no C-force, no law, no ground truth);
* ``ratio``: ``closed_loop_rtf / baseline_rtf``, the share of the baseline's
  speed the full system keeps.

Also the per-part cost: milliseconds per camera frame (render of the person
and the arm's cast + sensor, and self-filter + C-obstacle) and microseconds per
control step (C-force, law and torque, ground truth). The goal is
``closed_loop_rtf >= 1`` (real time on one core with the camera at 30 Hz).

``campaign_trial``: one trial of the safety campaign (its first intrusion at
0.05-0.2 m/s, seed 2026, the default configuration, run to its end), in CPU
seconds, computed the default way and with
:func:`~safe_brachistochrone.closed_loop.run.run_trial`'s ``reference=True``
(the ground truth computed on its own, every pair of the contact model's broad
phase asked of Coal, the arm rendered with the person and cast anew for each
use in a frame, the C-force's neighbourhood gathered at every step, the
stiffness laws through NumPy, the fallback's held C-obstacle dilated at every
step), alternately, best of the repeats; ``speedup`` is reference over default
and ``identical`` says whether the two runs logged the same numbers bit for bit.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from cforce.forces.method import Method
from safe_brachistochrone.closed_loop import (
    ClosedLoopConfig,
    PersonMotion,
    default_intrusion,
    run_closed_loop,
    shared_atlas,
)
from safe_brachistochrone.closed_loop.intrusion import sample_intrusions
from safe_brachistochrone.closed_loop.run import TrialSpec, run_trial
from safe_brachistochrone.control.free_motion import ArimotoController
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.sim.simulator import ArmSimulator


def _baseline(config: ClosedLoopConfig, intrusion, duration: float) -> float:
    """Real-time factor of the plain Arimoto loop with the person's contact bodies."""
    task = config.task
    arm = shared_atlas(task.arm, config.perception)[0]
    person = PersonMotion(intrusion.human())
    sim = ArmSimulator(
        arm,
        joint_model=task.joint_model.value,
        physics_dt=task.physics_dt,
        control_dt=task.control_dt,
        contacts=person.contact_bodies(),
    )
    controller = ArimotoController(
        arm, task.reference, Kp=np.asarray(task.Kp), Kd=np.asarray(task.Kd)
    )
    start = time.perf_counter()
    sim.run(np.asarray(task.q0, dtype=float), duration, controller)
    return duration / (time.perf_counter() - start)


#: The logs compared between the default and the reference run, bit for bit.
_LOGS = ("t", "q", "qdot", "tau", "sigma", "F_R", "distance", "contact_force")


def campaign_trial(quick: bool = False) -> dict:
    """CPU seconds of one campaign trial, default against reference (module docstring)."""
    config = ClosedLoopConfig()
    config = replace(config, monitor=replace(config.monitor, stop_on_failure=False))
    if quick:
        config = replace(config, task=replace(config.task, max_duration=1.0))
    shared_atlas(config.task.arm, config.perception)
    intrusion = sample_intrusions(np.random.default_rng(2026), 1, config, (0.05, 0.2))[0]
    spec = TrialSpec(config, intrusion, "md", "blended", "none", True, seed=2026)
    cpu: dict[bool, list[float]] = {True: [], False: []}
    runs = {}
    for _ in range(1 if quick else 2):
        for reference in (True, False):
            start = time.process_time()
            runs[reference] = run_trial(spec, reference=reference)
            cpu[reference].append(time.process_time() - start)
    fast, slow = runs[False], runs[True]
    return {
        "sim_seconds": fast.sim_time,
        "cpu_s": min(cpu[False]),
        "cpu_s_reference": min(cpu[True]),
        "speedup": min(cpu[True]) / min(cpu[False]),
        "identical": all(
            np.array_equal(getattr(fast, name), getattr(slow, name)) for name in _LOGS
        ),
    }


def run(quick: bool = False) -> dict:
    """Real-time factors of the closed loop and of the loop without vision (module docstring)."""
    config = ClosedLoopConfig()
    if quick:
        config = config.quick()
    # The hand stays past the end of the run, so the run is not stopped at the target.
    intrusion = replace(default_intrusion(0.2), hold=10.0)
    duration = 2.0 if quick else 6.0
    config = replace(config, task=replace(config.task, duration=duration, max_duration=duration))
    shared_atlas(config.task.arm, config.perception)  # build or load the atlas outside the timing
    repeats = 1 if quick else 2
    results = [
        run_closed_loop(config, intrusion, Method.MD, Law.BLENDED, seed=k) for k in range(repeats)
    ]
    best = max(results, key=lambda r: r.real_time_factor)
    baseline = max(_baseline(config, intrusion, best.sim_time) for _ in range(repeats))
    steps = best.t.size
    frames = max(best.frames, 1)
    timing = best.timing
    return {
        "sim_seconds": best.sim_time,
        "grid_shape": list(config.perception.grid_shape),
        "image": [config.perception.width, config.perception.height],
        "frame_rate_hz": config.perception.frame_rate,
        "closed_loop_rtf": best.real_time_factor,
        "baseline_rtf": baseline,
        "ratio": best.real_time_factor / baseline,
        "render_ms_per_frame": 1e3 * timing["render"] / frames,
        "c_obstacle_ms_per_frame": 1e3 * timing["c_obstacle"] / frames,
        "force_us_per_step": 1e6 * timing["force"] / steps,
        "law_us_per_step": 1e6 * timing["law"] / steps,
        "ground_truth_us_per_step": 1e6 * timing["truth"] / steps,
        "controller_us_per_step": 1e6 * timing["total"] / steps,
        "real_time": best.real_time_factor >= 1.0,
        "campaign_trial": campaign_trial(quick),
    }
