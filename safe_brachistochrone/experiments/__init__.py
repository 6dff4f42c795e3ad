"""The paper's experiments in simulation, in one namespace.

Section VI-A (Table I) and the comparison of the laws with the optimum.

* :func:`table1` (:mod:`safe_brachistochrone.experiments.table_i`): Table I, the five
  stiffness laws in a free step and a clamped collision with a force sensor.
* :func:`compare_laws` (:mod:`safe_brachistochrone.experiments.compare`): every law on one
  joint beside the safe brachistochrone, with the vision failing.
"""

from safe_brachistochrone.experiments.compare import (
    CompareScenario,
    Comparison,
    LawRun,
    compare_laws,
    plot_comparison,
)
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    PAPER_TABLE_I,
    ColumnRun,
    Table1Result,
    Table1Setup,
    plot_table1,
    table1,
)

__all__ = [
    "COLUMNS",
    "PAPER_TABLE_I",
    "ColumnRun",
    "CompareScenario",
    "Comparison",
    "LawRun",
    "Table1Result",
    "Table1Setup",
    "compare_laws",
    "plot_comparison",
    "plot_table1",
    "table1",
]
