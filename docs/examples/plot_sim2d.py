"""
C-forces in a 2-D C-space (the paper's Figs. 7 and 8)
=====================================================

A point-to-point task in a 2-D C-space with an elliptic C-obstacle that the
avoidance algorithm sees only every ``Delta t`` seconds (paper, Section V).
With a static obstacle every C-force reaches the target and the repulsion is
idle far from the obstacle; with an obstacle coming head-on along the path, the
static C-force is caught between two frames while the MD and PD C-forces
step aside, PD reaching the target sooner and MD changing direction less often.
A sweep of obstacle speed against ``Delta t`` shows where the static C-force
starts to fail.
"""

import os

import numpy as np

from cforce.plotting.sim2d import plot_runs, plot_sweep
from cforce.sim2d import compare, speed_threshold_sweep

QUICK = os.environ.get("SAFE_COEXISTENCE_QUICK") == "1"

# %%
# Static obstacle (Fig. 7): all four C-forces.
static = compare("static")
for name, run in static.items():
    print(name, run.metrics())
plot_runs(list(static.values()), "sim2d_static.png")

# %%
# Moving obstacle (Fig. 8): the static C-force collides, MD and PD avoid.
# (The same over the scenario's declared neighbourhood: ``cforce sim2d
# --scenario moving --neighbourhood``.)
moving = compare("moving")
for name, run in moving.items():
    m = run.metrics()
    print(
        f"{name:6s} collided={m['collided']} reached={m['reached']} t={m['time_to_target']} "
        f"jerk^2={m['smoothness']:.0f} reversals={m['direction_changes']}"
    )
plot_runs(list(moving.values()), "sim2d_moving.png")

# %%
# Where the static C-force starts to fail: the slowest colliding obstacle speed
# falls as the frames come less often.
speeds = np.arange(1.0, 2.1, 0.25) if QUICK else None
delta_ts = [0.05, 0.5] if QUICK else None
sweep = speed_threshold_sweep("sweep", speeds=speeds, delta_ts=delta_ts)
print(dict(zip(sweep.delta_ts.tolist(), sweep.threshold.tolist(), strict=True)))
plot_sweep(sweep, "sim2d_sweep.png")
