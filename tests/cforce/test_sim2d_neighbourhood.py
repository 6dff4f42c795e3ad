"""Figs. 7 and 8 over the scenarios' declared neighbourhoods, with the margins stated.

The scenarios were tuned on seed 101 of the neighbourhood sample (and on hand-picked
variants before it); the seeds below were not used in tuning. The margin of every pattern is
``CLEARANCE_MARGIN`` (0.02 rad, less than half a 0.05 rad cell): an avoiding run
keeps at least that clearance, a colliding one goes at least that deep; the COG
and MD paths of Fig. 7 agree within ``PATH_TOLERANCE`` (one 0.05 rad cell).
"""

import json

import numpy as np
import pytest

from cforce import InvalidInputError
from cforce.cli import main
from cforce.sim2d import load_scenario, run_neighbourhood
from cforce.sim2d.neighbourhood import (
    CLEARANCE_MARGIN,
    PATH_TOLERANCE,
    apply_case,
    sample_cases,
)
from cforce.sim2d.ranges import check_ranges

FAST_SEED = 7  # not used in tuning
SLOW_SEED = 2027  # not used in tuning


def test_sample_is_seeded_latin_and_within_the_declared_ranges():
    sc = load_scenario("moving")
    a, b = sample_cases(sc, 8, 5), sample_cases(sc, 8, 5)
    assert a == b and a != sample_cases(sc, 8, 6)
    for name, (lo, hi) in sc.neighbourhood.items():
        x = np.array([c[name] for c in a])
        assert np.all((lo <= x) & (x <= hi)), name
        # Latin hypercube: each of the 8 equal strata of the range holds one case.
        strata = np.floor((x - lo) / (hi - lo) * 8).astype(int)
        assert sorted(strata.tolist()) == list(range(8)), name
    assert set(sc.neighbourhood) == {"t_ref", "speed", "delta_t", "K_S_scale", "K_scale"}


def test_a_case_sets_exactly_its_parameters():
    sc = load_scenario("moving")
    case = {"t_ref": 1.6, "speed": 0.7, "delta_t": 0.1731, "K_S_scale": 1.1, "K_scale": 0.9}
    out = apply_case(sc, case)
    assert out.obstacle.t_ref == 1.6
    assert np.linalg.norm(out.obstacle.velocity) == pytest.approx(0.7, rel=1e-12)
    assert out.delta_t == pytest.approx(0.175)  # the nearest multiple of dt = 0.005 s
    assert out.K_S == pytest.approx(1.1 * sc.K_S)
    assert out.K == pytest.approx({m: 0.9 * k for m, k in sc.K.items()})
    assert out.start.tolist() == sc.start.tolist() and out.obstacle.axes.tolist() == [0.35, 0.35]
    static = apply_case(load_scenario("static"), {"center_x": -0.15, "center_y": 0.42})
    assert static.obstacle.center.tolist() == [-0.15, 0.42] and not static.obstacle.moving


def test_bad_ranges_and_requests_are_refused():
    with pytest.raises(InvalidInputError, match="unknown parameter 'tref'"):
        check_ranges({"tref": [1, 2]})
    with pytest.raises(InvalidInputError, match="low <= high"):
        check_ranges({"t_ref": [2, 1]})
    with pytest.raises(InvalidInputError, match="low <= high"):
        check_ranges({"speed": [0.5]})
    with pytest.raises(InvalidInputError, match="positive"):
        check_ranges({"K_scale": [0.0, 1.0]})
    sc = load_scenario("moving")
    with pytest.raises(InvalidInputError, match="no \\[neighbourhood\\]"):
        sample_cases(sc.replace(neighbourhood={}), 4, 0)
    with pytest.raises(InvalidInputError, match="cases"):
        sample_cases(sc, 0, 0)
    with pytest.raises(InvalidInputError, match="seed"):
        sample_cases(sc, 4, -1)


def _moving_claims(result, fraction):
    """Fig. 8 over the sample: the pattern holds in at least ``fraction`` of the cases."""
    holds = result.holds()
    assert np.mean(holds) >= fraction, result.to_dict(rows=True)
    static = result.min_clearance[:, result.column("static")]
    assert np.mean(static <= -CLEARANCE_MARGIN) >= fraction  # collides, not grazes
    for m in ("md", "pd"):
        s = result.summary(m)
        assert s["avoid_fraction"] >= fraction and s["reach_fraction"] >= fraction, m
        assert np.mean(result.min_clearance[:, result.column(m)] >= CLEARANCE_MARGIN) >= fraction


def _static_claims(result, fraction):
    """Fig. 7 over the sample: every method reaches with the margin; COG and MD agree."""
    assert np.mean(result.holds()) >= fraction, result.to_dict(rows=True)
    assert np.all(result.reached) and not result.collided.any()
    assert np.all(result.cog_md_gap <= PATH_TOLERANCE)
    assert result.min_clearance.min() >= CLEARANCE_MARGIN


def test_fig8_over_the_neighbourhood_fast_sample():
    # 5 cases: "at least 80 %" means at least 4 of them.
    result = run_neighbourhood("moving", cases=5, seed=FAST_SEED, methods=("static", "md", "pd"))
    _moving_claims(result, 0.8)


def test_fig7_over_the_neighbourhood_fast_sample():
    _static_claims(run_neighbourhood("static", cases=2, seed=FAST_SEED), 1.0)


@pytest.mark.slow
def test_fig8_over_the_neighbourhood():
    _moving_claims(run_neighbourhood("moving", cases=48, seed=SLOW_SEED), 0.8)


@pytest.mark.slow
def test_fig7_over_the_neighbourhood():
    _static_claims(run_neighbourhood("static", cases=32, seed=SLOW_SEED), 1.0)


def test_command_prints_the_neighbourhood_json_and_table(capsys):
    args = ["sim2d", "--scenario", "moving", "--neighbourhood", "--cases", "1", "--seed", "11"]
    assert main([*args, "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cases"] == 1 and out["seed"] == 11
    assert list(out["methods"]) == ["static", "cog", "md", "pd"]
    for figures in out["methods"].values():
        assert {"avoid_fraction", "min_clearance_rad", "median_arrival_s"} <= set(figures)
    assert out["ranges"]["speed"] == [0.5, 0.8] and len(out["rows"]) == 1
    assert out["methods"]["static"]["median_arrival_s"] is None  # it never arrives unhurt
    assert main([*args[:-4], "--cases", "1", "--method", "md", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "neighbourhood of scenario moving: 1 cases" in text and "md" in text
    assert main(["sim2d", "--neighbourhood", "--sweep"]) == 2
    assert "choose one" in capsys.readouterr().err
    assert main(["sim2d", "--cases", "3"]) == 2
    assert "--neighbourhood" in capsys.readouterr().err
