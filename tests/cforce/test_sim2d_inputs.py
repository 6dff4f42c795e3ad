"""Scenario files of the 2-D simulator: a missing gain, a boolean gain and an endless run are
refused before the simulation starts, each naming the field."""

from __future__ import annotations

import re
import time
import tomllib

import pytest

from cforce.errors import InvalidInputError
from cforce.resources import models_dir
from cforce.sim2d.scenario import MAX_STEPS, scenario_from_dict
from cforce.sim2d.simulation import simulate

SHIPPED = tomllib.loads((models_dir() / "scenes" / "sim2d" / "static.toml").read_text())


def _with(**tables) -> dict:
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in SHIPPED.items()}
    data["cforce"] = {
        k: dict(v) if isinstance(v, dict) else v for k, v in SHIPPED["cforce"].items()
    }
    for table, changes in tables.items():
        data[table] = {**data.get(table, {}), **changes}
    return data


def test_a_missing_gain_section_is_an_error_not_zero():
    data = _with()
    del data["cforce"]["md"]
    sc = scenario_from_dict(data)
    with pytest.raises(InvalidInputError, match=r"no gain for method 'md': add \[cforce.md\]"):
        simulate(sc, "md")
    # the other methods still run, and an explicit K = 0 is accepted
    assert sc.make_force("pd").K == SHIPPED["cforce"]["pd"]["K"]
    data["cforce"]["md"] = {"K": 0.0}
    assert scenario_from_dict(data).make_force("md").K == 0.0


@pytest.mark.parametrize(
    "table, changes, match",
    [
        ("cforce", {"K_S": True}, "K_S must be a number"),
        ("cforce", {"radius": False}, "radius must be a number"),
        ("cforce", {"pd": {"K": True}}, r"\[cforce.pd\] K must be a number"),
        ("task", {"dt": True}, "dt must be a number"),
        ("sensing", {"flip_probability": 1.5}, "flip_probability must lie in"),
        ("sensing", {"seed": 1.5}, "seed must be an integer"),
        ("controller", {"reversal_speed": -1.0}, "reversal_speed must be finite and >= 0"),
    ],
)
def test_bad_numbers_are_refused_and_named(table, changes, match):
    with pytest.raises(InvalidInputError, match=match):
        scenario_from_dict(_with(**{table: changes}))


def test_a_tiny_step_is_refused_at_once():
    start = time.perf_counter()
    with pytest.raises(
        InvalidInputError,
        match=rf"time_limit / dt = .* exceeds the limit {re.escape(f'{MAX_STEPS:g}')}",
    ):
        scenario_from_dict(_with(task={"dt": 1e-9}, sensing={"delta_t": 0.1}))
    assert time.perf_counter() - start < 1.0  # s: no simulation ran
