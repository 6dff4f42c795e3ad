"""Figures of the passive-compliance side and of the experiments (Sections IV and VI).

Every builder returns a :class:`matplotlib.figure.Figure` made without pyplot and
without switching the global backend (a notebook keeps its own); the ``plot_*``
functions save such a figure to a file. The results they draw never import this
package.

* :mod:`~safe_brachistochrone.plotting.solution`: a safe-brachistochrone solution
  (speed, stiffness, torque).
* :mod:`~safe_brachistochrone.plotting.tradeoff`: the optimal time against the
  injury bound.
* :mod:`~safe_brachistochrone.plotting.trajectory`: a simulated motion of the arm.
* :mod:`~safe_brachistochrone.plotting.table1`: Table I's free step and clamped
  collision (Figs. 9 and 10).
* :mod:`~safe_brachistochrone.plotting.compare`: every stiffness law beside the optimum.
* :mod:`~safe_brachistochrone.plotting.closed_loop`: a closed-loop run with a person
  (after Figs. 11 and 12).
* :mod:`~safe_brachistochrone.plotting.campaign`: a randomized campaign and the fault
  study.
"""

from safe_brachistochrone.plotting.campaign import (
    collision_rate_figure,
    distance_and_force_figure,
    fault_study_figure,
    plot_campaign,
    plot_fault_study,
)
from safe_brachistochrone.plotting.closed_loop import (
    cspace_figure,
    plot_cspace,
    plot_timeline,
    plot_workspace,
    timeline_figure,
    workspace_figure,
)
from safe_brachistochrone.plotting.compare import comparison_figure, plot_comparison
from safe_brachistochrone.plotting.solution import plot_solution, solution_figure
from safe_brachistochrone.plotting.table1 import (
    clamped_collision_figure,
    free_motion_figure,
    plot_table1,
)
from safe_brachistochrone.plotting.tradeoff import plot_tradeoff, tradeoff_figure
from safe_brachistochrone.plotting.trajectory import plot_trajectory, trajectory_figure

__all__ = [
    "clamped_collision_figure",
    "collision_rate_figure",
    "comparison_figure",
    "cspace_figure",
    "distance_and_force_figure",
    "fault_study_figure",
    "free_motion_figure",
    "plot_campaign",
    "plot_comparison",
    "plot_cspace",
    "plot_fault_study",
    "plot_solution",
    "plot_table1",
    "plot_timeline",
    "plot_tradeoff",
    "plot_trajectory",
    "plot_workspace",
    "solution_figure",
    "timeline_figure",
    "tradeoff_figure",
    "trajectory_figure",
    "workspace_figure",
]
