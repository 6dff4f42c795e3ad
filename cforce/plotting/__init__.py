"""Figures of the paper's Sections II and V: the depth image and C-obstacle (Figs. 2 and 3)
and the 2-D C-space runs and speed sweep (Figs. 7 and 8).

Every figure is a :class:`matplotlib.figure.Figure` built without pyplot and saved to a
file (:mod:`~cforce.plotting.cobstacle`, :mod:`~cforce.plotting.sim2d`); the results it
draws never import this package.
"""

from cforce.plotting.cobstacle import plot_c_obstacle_3d, plot_c_obstacle_slices, plot_depth
from cforce.plotting.sim2d import plot_runs, plot_sweep, runs_figure, sweep_figure

__all__ = [
    "plot_c_obstacle_3d",
    "plot_c_obstacle_slices",
    "plot_depth",
    "plot_runs",
    "plot_sweep",
    "runs_figure",
    "sweep_figure",
]
