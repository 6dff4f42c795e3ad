"""The paper's experiments in simulation (Section VI), and their drivers in one namespace.

* :func:`table1` (:mod:`~safe_brachistochrone.experiments.table_i`): Table I
  (Section VI-A), the five stiffness laws in a free step and a clamped collision with a
  force sensor.
* :func:`compare_laws` (:mod:`~safe_brachistochrone.experiments.compare`, on the one-joint
  scenario of :mod:`~safe_brachistochrone.experiments.one_joint`): every law of Section IV
  beside the safe brachistochrone, with the vision failing.
* :func:`tradeoff_curve` (:mod:`~safe_brachistochrone.experiments.tradeoff`): the optimal
  time against the injury bound.
* :func:`run_campaign` and :func:`run_fault_study`
  (:mod:`~safe_brachistochrone.experiments.campaign`): randomized intrusions of a person
  in closed loop (Sections VI-B and VI-C), and each depth-sensor fault with and without
  the fallback.

The figures of these results are drawn by :mod:`safe_brachistochrone.plotting`, which
imports the results (never the reverse). The reproduction of the whole paper as one
report with its figures, :func:`safe_brachistochrone.experiments.reproduce.reproduce`,
sits above both and is imported from its module.
"""

from safe_brachistochrone.experiments.campaign import (
    CampaignResult,
    run_campaign,
    run_fault_study,
)
from safe_brachistochrone.experiments.compare import Comparison, compare_laws, solve_optimum
from safe_brachistochrone.experiments.one_joint import (
    CompareScenario,
    LawRun,
    OneJointSetup,
    simulate_law,
)
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    PAPER_TABLE_I,
    ColumnRun,
    Table1Result,
    Table1Setup,
    table1,
)
from safe_brachistochrone.experiments.tradeoff import TradeoffPoint, tradeoff_curve

__all__ = [
    "COLUMNS",
    "CampaignResult",
    "ColumnRun",
    "CompareScenario",
    "Comparison",
    "LawRun",
    "OneJointSetup",
    "PAPER_TABLE_I",
    "Table1Result",
    "Table1Setup",
    "TradeoffPoint",
    "compare_laws",
    "run_campaign",
    "run_fault_study",
    "simulate_law",
    "solve_optimum",
    "table1",
    "tradeoff_curve",
]
