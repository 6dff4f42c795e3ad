"""The one error tree of cforce and safe_brachistochrone, its fields, and the CLIs' exit codes."""

from __future__ import annotations

import argparse
import pickle
import sys
import types

import numpy as np
import pytest

import cforce.errors as ce
import safe_brachistochrone.errors as se
from cforce.cli.kit import EXIT_FAILED, EXIT_USAGE, add_subcommand, run_cli
from cforce.grid import CGrid
from safe_brachistochrone.hardware.arm import load_arm


def test_safe_brachistochrone_errors_are_cforce_errors():
    for cls in (
        se.SafeBrachistochroneError,
        se.NonFiniteStateError,
        se.InfeasibleProblem,
        se.SolverError,
        se.InvalidInputError,
        se.ModelError,
    ):
        assert issubclass(cls, ce.CForceError), cls
    assert issubclass(se.NonFiniteStateError, FloatingPointError)
    assert issubclass(ce.InvalidInputError, ValueError)


def test_the_shared_leaves_are_one_class():
    assert se.InvalidInputError is ce.InvalidInputError
    assert se.ModelError is ce.ModelError


def test_a_cforce_error_raised_in_safe_brachistochrone_code_is_caught_by_its_name():
    with pytest.raises(se.InvalidInputError):
        CGrid([0.0], [1.0], [0])  # a cforce raise site
    with pytest.raises(se.ModelError):
        load_arm("no_such_arm")  # a safe_brachistochrone raise site
    try:
        CGrid([0.0], [1.0], [0])
    except se.InvalidInputError as exc:
        assert isinstance(exc, ce.CForceError)
    else:  # pragma: no cover
        pytest.fail("no error")


def test_fields_are_keyword_only_optional_and_survive_pickling():
    plain = ce.InvalidInputError("bad")
    assert (plain.name, plain.value, str(plain), plain.message) == (None, None, "bad", "bad")
    err = ce.InvalidInputError("sigma must be positive", name="sigma", value=-5.0)
    assert (err.name, err.value) == ("sigma", -5.0)
    with pytest.raises(TypeError):
        ce.InvalidInputError("bad", "sigma")  # type: ignore[misc]
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ce.InvalidInputError and (back.name, back.value) == ("sigma", -5.0)
    assert str(ce.CacheError("stale", path="/tmp/a.npz").path) == "/tmp/a.npz"
    model = ce.ModelError("no scene", name="nowhere", path="x.toml")
    assert model.name == "nowhere" and model.path.name == "x.toml"
    state = se.NonFiniteStateError("q is NaN", name="q", value=np.array([np.nan]))
    assert state.name == "q" and np.isnan(state.value[0])
    assert se.InfeasibleProblem("too slow", bound="sigma_max").bound == "sigma_max"
    assert se.SolverError("failed", solver="ipopt").solver == "ipopt"
    assert se.InfeasibleProblem("x").bound is None


def test_raise_sites_fill_the_fields():
    with pytest.raises(ce.InvalidInputError) as info:
        CGrid([0.0], [1.0], [0])
    assert info.value.name == "shape"
    from cforce.resources import scene_path

    with pytest.raises(ce.ModelError) as info:
        scene_path("nowhere")
    assert info.value.name == "nowhere"


def _tool(monkeypatch, exc: BaseException) -> list[str]:
    module = types.ModuleType("fake_errors_command")

    def run(args: argparse.Namespace) -> None:
        raise exc

    module.register = lambda sub: add_subcommand(sub, "boom", "raise", "  x boom\n", run)
    monkeypatch.setitem(sys.modules, module.__name__, module)
    return [module.__name__]


@pytest.mark.parametrize(
    "exc",
    [
        ce.InvalidInputError("bad eps", name="eps", value=-1.0),
        ce.CacheError("stale"),
        ce.ModelError("no scene"),
        se.InfeasibleProblem("too slow"),
        se.NonFiniteStateError("nan"),
        argparse.ArgumentTypeError("not a number"),
        FileNotFoundError("no such folder: out/"),  # a path given on the command line
    ],
)
def test_the_cli_maps_the_tree_to_exit_2(monkeypatch, capsys, exc):
    assert run_cli("x", "test", _tool(monkeypatch, exc), ["boom"]) == EXIT_USAGE
    assert str(exc) in capsys.readouterr().err


@pytest.mark.parametrize("exc", [RuntimeError("a bug"), ValueError("a bug"), KeyError("a bug")])
def test_any_other_exception_is_a_traceback(monkeypatch, exc):
    with pytest.raises(type(exc)):
        run_cli("x", "test", _tool(monkeypatch, exc), ["boom"])


def test_the_cli_in_a_subprocess_exits_1_with_a_traceback_on_a_bug(tmp_path):
    import subprocess

    script = tmp_path / "bug.py"
    script.write_text(
        "import sys, types\n"
        "from cforce.cli.kit import add_subcommand, run_cli\n"
        "m = types.ModuleType('bug_cmd')\n"
        "def run(args):\n    raise RuntimeError('a bug')\n"
        "m.register = lambda sub: add_subcommand(sub, 'boom', 'raise', '', run)\n"
        "sys.modules['bug_cmd'] = m\n"
        "raise SystemExit(run_cli('x', 'test', ['bug_cmd'], ['boom']))\n"
    )
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True)
    assert res.returncode == 1 and "Traceback" in res.stderr and "RuntimeError: a bug" in res.stderr
    assert EXIT_FAILED == 1


def test_the_real_tools_map_bad_input_to_exit_2(capsys):
    from cforce.cli import main as cforce_main
    from safe_brachistochrone.cli import main as sb_main

    assert cforce_main(["bench", "nosuch"]) == EXIT_USAGE
    assert "nosuch" in capsys.readouterr().err
    assert sb_main(["solve", "--config", "/nonexistent/config.toml"]) == EXIT_USAGE
    assert "config file not found" in capsys.readouterr().err
