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

Also the per-part cost: milliseconds per camera frame (render + sensor, and
self-filter + C-obstacle) and microseconds per control step (C-force, law and
torque, ground truth). The goal is ``closed_loop_rtf >= 1`` (real time on one
core with the camera at 30 Hz).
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
    }
