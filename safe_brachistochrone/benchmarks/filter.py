"""The safety filter: microseconds per control step of its closed form, against OSQP.

Two input streams of the shipped arm under the linear injury bound
``sigma |qdot| <= 6 N m/s``: a smooth one (a 1 kHz control loop along a
sinusoidal motion, the case OSQP's warm start is for) and a random one (each
step unrelated to the last, the worst case). Per stream, in the same run:
``filter_us_per_step``, the production path (:meth:`SafetyFilter.filter`
with the closed form, its input checks and its result); ``osqp_us_per_step``,
the same filter on OSQP set up once and warm-started (the reference);
``fresh_setup_us_per_step``, a new OSQP problem for every step; ``ratio`` is
the OSQP path over the closed form, ``fresh_ratio`` the fresh set-up over the
closed form, and ``max_difference_vs_osqp`` the largest difference of their
answers (normalised by ``c sigma_hi`` and ``sigma_hi``). The goal is at most
50 microseconds a step of the closed form's own work: ``filter_cpu_us_per_step``,
the process's CPU time (``time.process_time``), which leaves out the time a
shared machine keeps the process waiting for a core; the wall times are given
beside it.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from safe_brachistochrone.control import FilterSolver, SafetyFilter
from safe_brachistochrone.control.laws import VelocityVST
from safe_brachistochrone.hardware.arm import load_arm


def _smooth_stream(arm, steps: int, dt: float = 1e-3):
    law = VelocityVST.from_injury_bound(arm, K_sigma=6.0, lo=0.3)
    t = np.arange(steps) * dt
    w = np.array([2.0, 3.0, 4.0])  # rad/s
    qdot = 2.0 * np.cos(t[:, None] * w)  # rad/s
    tau = 20.0 * np.sin(t[:, None] * w + 0.3)  # N m, past capacity at times
    F_R = np.zeros_like(tau)
    sigma = law.stiffness(qdot)
    return list(zip(tau, F_R, sigma, qdot, strict=True))


def _random_stream(arm, steps: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [
        (
            rng.normal(scale=15.0, size=3),
            rng.normal(scale=5.0, size=3),
            arm.sigma_max * rng.uniform(0.3, 1.0, size=3),
            rng.normal(scale=1.5, size=3),
        )
        for _ in range(steps)
    ]


def _time_per_step(fn, stream, chunks: int = 5) -> tuple[float, float]:
    """Medians over ``chunks`` consecutive parts of ``stream`` of the wall time and the
    CPU time per step, s.

    The machine is shared: the median of several parts discards the parts
    another process slowed down.
    """
    size = max(1, len(stream) // chunks)
    wall, cpu = [], []
    for k in range(0, len(stream) - size + 1, size):
        part = stream[k : k + size]
        start, start_cpu = time.perf_counter(), time.process_time()
        for step in part:
            fn(*step)
        cpu.append((time.process_time() - start_cpu) / len(part))
        wall.append((time.perf_counter() - start) / len(part))
    return statistics.median(wall), statistics.median(cpu)


def _stream_figures(arm, stream, baseline_steps: int) -> dict:
    """The figures of one stream (module docstring)."""
    fast = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3)
    reference = SafetyFilter.from_arm(arm, K_sigma=6.0, lo=0.3, solver=FilterSolver.OSQP)
    fast.filter(*stream[0])
    reference.filter(*stream[0])
    fast_results, osqp_results = [], []

    def step(*args, filt=fast, results=fast_results):
        results.append(filt.filter(*args))

    def osqp_step(*args, filt=reference, results=osqp_results):
        results.append(filt.filter(*args))

    per_step, per_step_cpu = _time_per_step(step, stream)
    osqp, osqp_cpu = _time_per_step(osqp_step, stream)
    baseline, _ = _time_per_step(fast.fresh_solve, stream[:baseline_steps])
    tau_scale, sigma_scale = fast.capacity * fast.sigma_hi, fast.sigma_hi
    difference = max(
        max(
            np.max(np.abs(a.tau - b.tau) / tau_scale),
            np.max(np.abs(a.sigma - b.sigma) / sigma_scale),
        )
        for a, b in zip(fast_results[: len(stream)], osqp_results[: len(stream)], strict=True)
    )
    return {
        "filter_us_per_step": per_step * 1e6,
        "filter_cpu_us_per_step": per_step_cpu * 1e6,
        "osqp_us_per_step": osqp * 1e6,
        "osqp_cpu_us_per_step": osqp_cpu * 1e6,
        "fresh_setup_us_per_step": baseline * 1e6,
        "ratio": osqp / per_step,
        "cpu_ratio": osqp_cpu / per_step_cpu,
        "fresh_ratio": baseline / per_step,
        "max_difference_vs_osqp": float(difference),
        "active_fraction": float(np.mean([r.active for r in fast_results])),
        "osqp_mean_iterations": float(np.mean([r.iterations for r in osqp_results])),
        "fallbacks": sum(r.fallback for r in osqp_results),
        "goal_us": 50.0,
        "meets_goal": per_step_cpu * 1e6 <= 50.0,
    }


def run(quick: bool = False) -> dict:
    """Microseconds per step of the closed form, of OSQP and of a fresh set-up, and the ratios."""
    arm = load_arm()
    steps = 300 if quick else 5000
    baseline_steps = 100 if quick else 1000
    out: dict = {"steps": steps}
    for name, stream in (
        ("smooth", _smooth_stream(arm, steps)),
        ("random", _random_stream(arm, steps)),
    ):
        out[name] = _stream_figures(arm, stream, baseline_steps)
    return out
