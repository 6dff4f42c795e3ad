"""MPC-VST as Table I's opt-in column."""

from __future__ import annotations

import numpy as np
import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.control.mpc_arm import MPCArmSettings
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.table_i import COLUMNS, ColumnRun, Table1Result, Table1Setup
from safe_brachistochrone.experiments.table_i_mpc import (
    MPC_COLUMN,
    mpc_column_figures,
    table1_with_mpc,
)
from safe_brachistochrone.experiments.table_i_pattern import PAPER_TABLE_I, table1_pattern


def test_the_paper_columns_stay_the_default_and_mpc_vst_is_opt_in():
    assert MPC_COLUMN not in COLUMNS and len(COLUMNS) == 5
    with pytest.raises(InvalidInputError, match="unknown columns"):
        table1_with_mpc(columns=[MPC_COLUMN, "MPC"])
    with pytest.raises(SystemExit) as exit_:
        main(["table1", "--laws", "MPC", "--json"])
    assert exit_.value.code == 2


@pytest.mark.slow  # about 30 s of CPU: the clamp's 3.6 s with 90 re-solves
def test_mpc_vst_column_clamps_the_sensor_and_counts_its_fallbacks():
    result = table1_with_mpc(columns=[MPC_COLUMN], free_run=False)
    column = result.columns[MPC_COLUMN]
    assert np.isfinite(column.impact_time) and column.peak_force_N > 0
    figures = mpc_column_figures(result)
    assert figures["free"] is None
    clamped = figures["clamped"]
    # the yaw drives into the sensor and presses for 3.6 s: 180 periods, the yaw off its
    # goal throughout, so re-solved in all but at most a few cold-retry waits (0.5 s each)
    assert clamped["resolves"] >= 0.5 * 3.6 / MPCArmSettings().period
    assert clamped["late_resolves"] == 0  # the default deadline: no clock
    assert result.to_json(with_paper=False)["columns"] == [MPC_COLUMN]


def _column(name: str, figures: dict) -> ColumnRun:
    values = {k: figures[k][name] for k in figures}
    return ColumnRun(name, None, None, None, **values, impact_time=1.0)


def test_the_papers_pattern_is_judged_on_the_papers_columns_only():
    # The paper's own Table I plus an MPC-VST column that would be the extreme of every
    # claim (highest peak, lowest impulse) if it were judged: the claims must be the
    # paper's own, exactly as without the extra column.
    extra = {"overshoot_pct": 0.0, "mean_error_rad": 0.0}
    extra |= {"peak_force_N": 1e3, "impulse_3s_Ns": 1e-3}
    figures = {k: {**v, MPC_COLUMN: extra[k]} for k, v in PAPER_TABLE_I.items()}
    alone = [c.to_json() for c in table1_pattern(PAPER_TABLE_I)]
    assert [c.to_json() for c in table1_pattern(figures)] == alone
    columns = {n: _column(n, figures) for n in (*COLUMNS, MPC_COLUMN)}
    out = Table1Result(Table1Setup(), columns).to_json()
    assert out["pattern"] == alone and all(c["holds"] for c in alone)
    assert out["columns"] == [*COLUMNS, MPC_COLUMN]
