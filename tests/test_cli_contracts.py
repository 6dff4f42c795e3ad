"""The commands' contract: bad input exits with code 2 and a message naming the value,
checked before any long work starts; a missed benchmark goal exits 1; a closed pipe
ends a command quietly.

Every case here fails in argument parsing or in the first checks of a command, so
each takes well under a second (no solve, simulation or campaign runs).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from cforce.cli import main as cforce_main
from cforce.cli.bench import missed_goals
from cforce.cli.kit import EXIT_BROKEN_PIPE, EXIT_FAILED, EXIT_OK, EXIT_USAGE, run_cli
from safe_brachistochrone.cli import main as sb_main

UNWRITABLE = "/proc/no-such-folder"  # /proc takes no new entries, not even from root


@pytest.fixture
def paths(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    a_folder = tmp_path / "a_folder"
    a_folder.mkdir()
    return {"file": a_file, "folder": a_folder, "missing": tmp_path / "missing" / "deeper"}


def exit_code(main, argv) -> int:
    """The exit code of ``main(argv)``, whether it returns it or argparse raises SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def usage_error(main, argv, capsys, *names: str) -> str:
    assert exit_code(main, argv) == EXIT_USAGE, argv
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for name in names:
        assert name in err, (name, err)
    return err


# --- folders named by --out or --plot DIR: a file, an unwritable place --------------

FOLDER_OPTIONS = [
    pytest.param(main, argv, id=argv[0])
    for main, argv in [
        (cforce_main, ["map", "--scene", "default", "--out"]),
        (sb_main, ["reproduce", "--quick", "--out"]),
        (sb_main, ["table1", "--plot"]),
        (sb_main, ["compare", "--plot"]),
        (sb_main, ["campaign", "--n", "1", "--quick", "--plot"]),
        (sb_main, ["faults", "--n", "1", "--quick", "--plot"]),
    ]
]


@pytest.mark.parametrize(("main", "argv"), FOLDER_OPTIONS)
def test_an_output_folder_that_is_a_file_is_refused_at_once(main, argv, paths, capsys):
    usage_error(
        main, [*argv, str(paths["file"] / "sub")], capsys, str(paths["file"]), "not a folder"
    )
    usage_error(main, [*argv, str(paths["file"])], capsys, str(paths["file"]), "not a folder")


@pytest.mark.parametrize(("main", "argv"), FOLDER_OPTIONS)
def test_an_unwritable_output_folder_is_refused_at_once(main, argv, capsys):
    usage_error(main, [*argv, UNWRITABLE], capsys, UNWRITABLE, "cannot write")


# --- figure files named by --plot FILE -----------------------------------------------

FILE_OPTIONS = [
    pytest.param(main, argv, id=argv[0])
    for main, argv in [
        (cforce_main, ["sim2d", "--plot"]),
        (sb_main, ["solve", "--plot"]),
        (sb_main, ["simulate", "--plot"]),
    ]
]


@pytest.mark.parametrize(("main", "argv"), FILE_OPTIONS)
def test_a_figure_file_in_a_bad_place_is_refused_at_once(main, argv, paths, capsys):
    usage_error(main, [*argv, str(paths["file"] / "x.png")], capsys, "is a file, not a folder")
    usage_error(main, [*argv, str(paths["missing"] / "x.png")], capsys, "does not exist")
    usage_error(main, [*argv, f"{UNWRITABLE}/x.png"], capsys, UNWRITABLE)
    usage_error(main, [*argv, str(paths["folder"].parent / "x.nosuchformat")], capsys, ".png")


@pytest.mark.parametrize(("main", "argv"), FILE_OPTIONS)
def test_a_figure_file_that_is_a_folder_is_refused_not_written_beside_it(main, argv, paths, capsys):
    err = usage_error(main, [*argv, str(paths["folder"])], capsys, "is a folder")
    assert str(paths["folder"] / "figure.png") in err  # says what to give instead
    assert not paths["folder"].with_suffix(".png").exists()


# --- values checked in this process before any worker starts -------------------------


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["faults", "--n", "1", "--quick", "--method", "bogus"], "bogus"),
        (["faults", "--n", "1", "--quick", "--law", "bogus"], "bogus"),
        (["faults", "--n", "1", "--quick", "--start", "nan"], "nan"),
        (["faults", "--n", "1", "--quick", "--start", "-1"], "-1"),
        (["faults", "--n", "1", "--quick", "--fault", "bogus"], "bogus"),
        (["campaign", "--n", "1", "--quick", "--fault", "bogus"], "bogus"),
        (["campaign", "--n", "1", "--quick", "--method", "bogus"], "bogus"),
    ],
)
def test_campaign_options_are_checked_before_any_trial(argv, named, capsys):
    usage_error(sb_main, argv, capsys, named)


@pytest.mark.parametrize("text", ["joint = 5", "problem = 'fast'", "joint = [1, 2]"])
def test_solve_config_whose_table_is_a_value(text, tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text(text + "\n")
    table = text.split(" ")[0]
    usage_error(sb_main, ["solve", "--config", str(config)], capsys, table, "must be a table")


# --- benchmarks that miss their goal ---------------------------------------------------


def test_missed_goals_are_found_at_any_depth():
    figures = {"a": {"meets_goal": True}, "b": {"meets_goal": False, "c": {"meets_goal": False}}}
    assert missed_goals(figures) == ["b", "b.c"]
    assert missed_goals({"meets_goal": True, "x": 1.0}) == []


@pytest.fixture
def fake_bench(tmp_path, monkeypatch):
    """A command ``fake`` whose ``bench`` runs one benchmark that misses its goal."""
    pkg = tmp_path / "fake_benchmarks"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('"""Fake benchmarks."""\n')
    (pkg / "slow.py").write_text(
        "def run(quick=False):\n    return {'case': {'us_per_step': 80.0, 'meets_goal': False}}\n"
    )
    (tmp_path / "fake_cli.py").write_text(
        textwrap.dedent(
            """
            from cforce.cli.bench import register_bench_command

            def register(subparsers):
                register_bench_command(subparsers, "fake", "fake_benchmarks", default=None)
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return lambda *argv: run_cli("fake", "a fake command", ["fake_cli"], ["bench", "slow", *argv])


def test_a_benchmark_that_misses_its_goal_exits_1(fake_bench, capsys):
    assert fake_bench() == EXIT_FAILED
    captured = capsys.readouterr()
    assert '"us_per_step": 80.0' in captured.out  # the figures are printed first
    assert "goal missed by slow.case" in captured.err
    assert fake_bench("--json") == EXIT_FAILED
    assert fake_bench("--allow-missed-goal") == EXIT_OK
    assert fake_bench("--quick") == EXIT_OK  # a smoke test's sizes judge no goal


# --- a reader that leaves -----------------------------------------------------------


@pytest.mark.parametrize(
    "command", [["safe_brachistochrone", "arm", "--json"], ["cforce", "--help"]]
)
def test_a_closed_pipe_ends_the_command_quietly(command):
    proc = subprocess.Popen(
        [sys.executable, "-m", *command], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # the reader is gone before the command prints (``| head -0``)
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    assert proc.returncode in (EXIT_BROKEN_PIPE, EXIT_OK)  # --help prints before run_cli's guard
