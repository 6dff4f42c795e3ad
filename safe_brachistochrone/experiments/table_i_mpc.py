"""MPC-VST as an opt-in column of the simulated Table I (``table1 --laws ... MPC-VST``).

The paper's Table I has five columns (:data:`~safe_brachistochrone.experiments.table_i.COLUMNS`);
this module adds MPC-VST (:class:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw`) beside
them, run through the same two motions, simulator and Arimoto controller
(:class:`~safe_brachistochrone.experiments.table_i.LawController`): each joint's plan goes
from ``q = 0`` to the run's reference (the free step's ``q_ref``, the clamp's
``clamp_q_ref``) under V-VST's bound ``K_sigma``, tightened near the force sensor's
C-obstacle, which the column sees as the CF-VST columns do. The law gives the stiffness
through the hooks every law has (``stiffness_at``, ``for_motion``, ``figures``) and, in the
free run (nothing perceived), its plans' motion (``set_point_at``), which the Arimoto
controller tracks in place of its reference; in the clamped run the torque is the Arimoto
controller's. Its re-solves and fallbacks per run are
:func:`mpc_column_figures`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.control.mpc_arm import MPCArmLaw
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import (
    COLUMNS,
    ColumnRun,
    Table1Result,
    Table1Setup,
    clamped_column,
    run_column,
    sensor_c_force,
    sensor_c_obstacle,
    table1,
)
from safe_brachistochrone.hardware.arm import Arm, load_arm

__all__ = ["MPC_COLUMN", "mpc_column", "mpc_column_figures", "table1_with_mpc"]

MPC_COLUMN = Law.MPC_VST.value
"""The opt-in column's name (the law's name in
:class:`~safe_brachistochrone.control.laws.Law`)."""


def mpc_column(arm: Arm, setup: Table1Setup, free_run: bool = True) -> ColumnRun:
    """The MPC-VST column: both runs (``free_run=False``: the clamped one alone)."""
    _, grid = sensor_c_obstacle(arm.name, setup)
    law = MPCArmLaw(arm, np.zeros(arm.nq), setup.q_ref, setup.K_sigma, grid=grid)
    run = run_column if free_run else clamped_column
    return run(arm, setup, MPC_COLUMN, law, sensor_c_force(arm, setup))


def table1_with_mpc(
    setup: Table1Setup | None = None,
    arm: Arm | None = None,
    columns: Sequence[str] = (*COLUMNS, MPC_COLUMN),
    progress: bool = False,
    free_run: bool = True,
) -> Table1Result:
    """:func:`~safe_brachistochrone.experiments.table_i.table1` with MPC-VST among the
    ``columns`` allowed (it comes last)."""
    unknown = [c for c in columns if c not in (*COLUMNS, MPC_COLUMN)]
    if unknown:
        raise InvalidInputError(
            f"unknown columns {unknown}; available: {', '.join((*COLUMNS, MPC_COLUMN))}"
        )
    setup = Table1Setup() if setup is None else setup
    arm = load_arm() if arm is None else arm
    paper = [c for c in columns if c != MPC_COLUMN]
    result = table1(setup, arm, paper, progress=progress, free_run=free_run)
    if MPC_COLUMN in columns:
        result.columns[MPC_COLUMN] = mpc_column(arm, setup, free_run)
    return result


def mpc_column_figures(result: Table1Result) -> dict:
    """The MPC-VST column's figures per run, ``{"free": ..., "clamped": ...}``
    (:meth:`~safe_brachistochrone.control.mpc_arm.MPCArmLaw.figures`; ``None`` for a run
    not made), or ``{}`` without the column."""
    column = result.columns.get(MPC_COLUMN)
    if column is None:
        return {}
    runs = column.filter_activity
    return {k: (runs[k] or {}).get("mpc") for k in ("free", "clamped")}
