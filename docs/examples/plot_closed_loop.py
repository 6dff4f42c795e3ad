"""
The whole loop with a person (the paper's Figs. 11 and 12)
==========================================================

The arm sweeps its base yaw while a person's hand reaches into the middle of
its path. Every millisecond the loop runs the paper's whole scheme:

* a simulated depth camera at 30 Hz, with noise, dropouts and latency;
* the self-filter and the depth-map C-obstacle (Eq. 2);
* a repulsive C-force added to the Arimoto torque, ``tau = tau_C + F_R``;
* a stiffness law fed with the joint speeds and ``|F_R|``.

Meanwhile Coal measures the true distance between the arm and the person.
Then the same intrusion with other C-forces, and with the camera blacked out,
with and without the degraded-perception fallback.

The atlas of the closed loop's camera is built once and cached on disk
(``$CFORCE_CACHE_DIR`` or ``~/.cache/safe-coexistence``).
"""

import os

from cforce.forces import Method
from safe_brachistochrone.closed_loop import ClosedLoopConfig, default_intrusion, run_closed_loop
from safe_brachistochrone.control import Law
from safe_brachistochrone.plotting.closed_loop import plot_cspace, plot_timeline, plot_workspace

quick = bool(os.environ.get("SAFE_COEXISTENCE_QUICK"))
config = ClosedLoopConfig().quick() if quick else ClosedLoopConfig()
intrusion = default_intrusion()
print(intrusion)


def line(result):
    """One line of figures of a run."""
    return (
        f"{result.method:6s} {result.law:8s} fault={result.fault:9s} "
        f"fallback={result.fallback_enabled!s:5s} "
        f"-> {result.outcome:17s} min distance {result.min_distance * 1e3:6.1f} mm, "
        f"peak force {result.peak_force:6.1f} N, reached at {result.reached_at:.2f} s"
    )


# %%
# The MD C-force with the blended stiffness law: the C-space trajectory with
# the C-obstacle at the closest approach (Fig. 11), superimposed frames of
# the arm and the hand (Fig. 12), and the distance, force, ``|F_R|`` and
# stiffness against time.
result = run_closed_loop(config, intrusion, method=Method.MD, law=Law.BLENDED)
print(line(result))
print(f"{result.frames} camera frames, real-time factor {result.real_time_factor:.2f}")
plot_cspace(result, "closed_loop_cspace.png")
plot_workspace(result, "closed_loop_workspace.png")
plot_timeline(result, "closed_loop_timeline.png")

# %%
# The same intrusion with the static and PD C-forces, and with the camera
# blacked out from 0.3 s on. Without the fallback only the stiffness law
# (fed with ``F_R = 0``) is left between the arm and the hand. With it, the
# watchdog notices the blackout, the held C-obstacle is dilated as it ages,
# and the blended law softens the arm.
runs = [dict(method=Method.STATIC, law=Law.BLENDED)]
runs += [] if quick else [dict(method=Method.PD, law=Law.BLENDED)]
runs += [
    dict(method=Method.MD, law=Law.BLENDED, fault="blackout", fallback=f) for f in (False, True)
]
for kwargs in runs:
    print(line(run_closed_loop(config, intrusion, **kwargs)))
