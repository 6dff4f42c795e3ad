"""The arm simulator's real-time factor (simulated s per wall s) against its reference path.

The task is the shipped point-to-point motion (``controllers.point_to_point``:
Arimoto PD plus gravity compensation from ``q = 0`` to ``DEFAULT_TARGET``, 1 kHz
control, 0.5 ms physics step) for 10 s of simulated time, for each joint
model, once in free space and once with the force sensor of the tests in the
path (an impact, then a clamped contact). The baseline is the same simulation
with every speed-up off (``ArmSimulator(reference=True)``: forward dynamics by
CRBA and a dense solve, the joints' equations through numpy arrays, Coal
queried for every pair at every physics step), measured in the same run;
``speedup`` is baseline wall time over fast wall time, and the two
trajectories must agree (``max_q_difference_rad``). Goal: a real-time factor of
at least 5.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from safe_brachistochrone.control.free_motion import DEFAULT_TARGET, point_to_point
from safe_brachistochrone.hardware.arm import load_arm
from safe_brachistochrone.sim.contact import ForceSensor

GOAL_RTF = 5.0


def _sensor_in_path(arm) -> ForceSensor:
    """A force sensor under the forearm, 1 cm below it at q = (0, 0.3, 0.6)."""
    model, data = arm.model, arm.model.createData()
    pin.framesForwardKinematics(model, data, np.array([0.0, 0.3, 0.6]))
    tip = data.oMf[model.getFrameId("tool")].translation
    return ForceSensor(position=tip + np.array([0.0, 0.0, -0.09]))


def run(quick: bool = False, duration: float | None = None) -> dict:
    """Figures per joint model and scene: RTF, baseline RTF, speed-up, agreement, goal.

    ``duration`` (s) overrides the simulated time (10 s, or 2 s when ``quick``).
    """
    arm = load_arm()
    if duration is None:
        duration = 2.0 if quick else 10.0
    scenes = {
        "free": ((), np.array(DEFAULT_TARGET)),
        "sensor": ((_sensor_in_path(arm),), np.array([0.0, 0.55, 0.6])),
    }
    out: dict = {"simulated_s": duration, "goal_rtf": GOAL_RTF}
    for joint_model in ("mckibben", "vsa"):
        for scene, (contacts, target) in scenes.items():
            runs = {}
            for label, reference in (("fast", False), ("baseline", True)):
                runs[label], _ = point_to_point(
                    arm,
                    target,
                    duration,
                    joint_model,
                    contacts=contacts,
                    reference=reference,
                )
            fast, base = runs["fast"], runs["baseline"]
            figures = {
                "rtf": fast.real_time_factor,
                "baseline_rtf": base.real_time_factor,
                "speedup": base.wall_time_s / fast.wall_time_s,
                "max_q_difference_rad": float(np.max(np.abs(fast.q - base.q))),
                "final_error_rad": fast.final_error(target).max(),
                "meets_goal": fast.real_time_factor >= GOAL_RTF,
            }
            if contacts:
                figures["peak_force_N"] = float(fast.peak_contact_force()[0])
            out[f"{joint_model}_{scene}"] = figures
    return out
