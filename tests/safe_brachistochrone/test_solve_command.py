"""``safe-brachistochrone solve``: JSON keys, exit codes, parse errors naming the bad value."""

import json

import pytest

from safe_brachistochrone.cli import main
from safe_brachistochrone.cli.solve import parse_safety
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.injury.safety import HICSafety, ISO15066Safety, LinearSafety


def test_json_output(capsys, tmp_path):
    code = main(
        [
            "solve",
            "--safety",
            "linear:K=60",
            "--N",
            "30",
            "--json",
            "--plot",
            str(tmp_path / "p.png"),
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "T",
        "success",
        "iterations",
        "solve_time_s",
        "max_violation",
        "t",
        "sigma",
        "qdot",
    ):
        assert key in data
    assert len(data["t"]) == len(data["sigma"]) == len(data["qdot"]) == 31
    assert data["success"] is True and 0.2 < data["T"] < 0.4
    assert (tmp_path / "p.png").is_file()


def test_config_file_and_overrides(capsys, tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        'safety = "linear:K=30"\n[joint]\nsigma_max = 100.0\n[problem]\nqf = 0.5\nN = 20\n'
    )
    assert main(["solve", "--config", str(cfg), "--joint", "torque_max=5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["safety"] == {"kind": "linear", "K": 30.0}
    assert max(data["sigma"]) <= 100.0 * (1 + 1e-9) and len(data["t"]) == 21


@pytest.mark.parametrize(
    "args,word",
    [
        (["--safety", "linear:K=abc"], "abc"),
        (["--safety", "iso15066:knee"], "knee"),
        (["--safety", "foo:1"], "foo"),
        (["--joint", "sigma_max=x"], "sigma_max"),
        (["--joint", "mass=1"], "mass"),
    ],
)
def test_parse_errors_exit_2(args, word, capsys):
    assert main(["solve", *args]) == 2
    assert word in capsys.readouterr().err


def test_infeasible_exits_1(capsys):
    assert main(["solve", "--safety", "linear:K=1e-3", "--N", "10"]) == 1
    assert "injury bound" in capsys.readouterr().err


def test_parse_safety_kinds():
    assert parse_safety("linear:60") == LinearSafety(K_sigma=60.0)
    assert parse_safety("hic:0.5,lever=0.3") == HICSafety(0.5, lever=0.3)
    assert parse_safety("iso15066:hand,transient=false") == ISO15066Safety("hand", transient=False)
    with pytest.raises(InvalidInputError, match="transient"):
        parse_safety("iso15066:hand,transient=maybe")
