"""The 2-D C-space simulator of the paper's Section V (Figs. 7 and 8).

A point runs a point-to-point task while an elliptic C-obstacle, static or
moving (:mod:`~cforce.sim2d.ellipse`), is told to a repulsive C-force only every
``Delta t`` seconds: the task and its TOML file (:mod:`~cforce.sim2d.scenario`),
the method chosen by name (:mod:`~cforce.forces.method`), the run and its metrics
(:mod:`~cforce.sim2d.simulation`), and the obstacle-speed threshold against
``Delta t`` (:mod:`~cforce.sim2d.sweep`, Section V-2), and the outcomes over a
scenario's declared neighbourhood (:mod:`~cforce.sim2d.neighbourhood`).
"""

from cforce.forces.method import METHODS, Method
from cforce.sim2d.ellipse import EllipseObstacle, ellipse_signed_distance
from cforce.sim2d.neighbourhood import NeighbourhoodResult, run_neighbourhood
from cforce.sim2d.scenario import Scenario, load_scenario, scenario_from_dict, scenario_path
from cforce.sim2d.simulation import SimResult, add_noise, compare, count_reversals, simulate
from cforce.sim2d.sweep import SweepResult, fit_threshold, speed_threshold_sweep

__all__ = [
    "METHODS",
    "EllipseObstacle",
    "Method",
    "NeighbourhoodResult",
    "Scenario",
    "SimResult",
    "SweepResult",
    "add_noise",
    "compare",
    "count_reversals",
    "ellipse_signed_distance",
    "fit_threshold",
    "load_scenario",
    "run_neighbourhood",
    "scenario_from_dict",
    "scenario_path",
    "simulate",
    "speed_threshold_sweep",
]
