"""Commands that explain themselves: every ``--help`` runs, ends with examples, shows defaults;
``--json`` prints plain numbers (no numpy reprs)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

import cforce.cli
import safe_brachistochrone.cli
from cforce.cli.kit import build_parser, to_jsonable

TOOLS = {
    "cforce": (cforce.cli.main, cforce.cli.COMMANDS, cforce.cli.EXAMPLES),
    "safe-brachistochrone": (
        safe_brachistochrone.cli.main,
        safe_brachistochrone.cli.COMMANDS,
        safe_brachistochrone.cli.EXAMPLES,
    ),
}


def subparsers(prog: str) -> dict[str, argparse.ArgumentParser]:
    _, commands, examples = TOOLS[prog]
    parser = build_parser(prog, "", commands, examples)
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


COMMANDS = [(prog, name) for prog in TOOLS for name in subparsers(prog)]


@pytest.mark.parametrize("prog", list(TOOLS))
def test_the_top_level_help_has_examples(prog, capsys):
    main = TOOLS[prog][0]
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "\nexamples:\n" in out and f"  {prog} " in out.split("examples:")[1]


@pytest.mark.parametrize(("prog", "name"), COMMANDS, ids=[f"{p} {n}" for p, n in COMMANDS])
def test_every_help_runs_and_ends_with_examples(prog, name, capsys):
    with pytest.raises(SystemExit) as exit_:
        TOOLS[prog][0]([name, "--help"])
    assert exit_.value.code == 0
    examples = capsys.readouterr().out.split("\nexamples:\n")
    assert len(examples) == 2, f"{prog} {name} --help has no examples section"
    assert f"{prog} {name}" in examples[1]


@pytest.mark.parametrize(("prog", "name"), COMMANDS, ids=[f"{p} {n}" for p, n in COMMANDS])
def test_every_option_with_a_default_shows_it(prog, name):
    parser = subparsers(prog)[name]
    text = parser.format_help()
    missing = []
    for action in parser._actions:
        if action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            continue
        rendered = parser._get_formatter()._expand_help(action)  # as --help prints it
        if "default" not in rendered.lower():
            missing.append(action.option_strings[0])
    assert missing == [], f"{prog} {name}: defaults not shown for {missing}\n{text}"


FAST_JSON = [
    ("safe-brachistochrone", ["arm", "--json"]),
    ("safe-brachistochrone", ["solve", "--N", "20", "--json"]),
    ("safe-brachistochrone", ["simulate", "--duration", "0.2", "--json"]),
    ("cforce", ["sim2d", "--scenario", "static", "--method", "md", "--json"]),
]


@pytest.mark.parametrize(("prog", "argv"), FAST_JSON, ids=[" ".join(a) for _, a in FAST_JSON])
def test_json_output_has_plain_numbers(prog, argv, capsys):
    assert TOOLS[prog][0](argv) == 0
    out = capsys.readouterr().out
    assert "np.float64(" not in out and "np.int64(" not in out and "array(" not in out
    json.loads(out)


def test_to_jsonable_leaves_no_numpy_scalar():
    plain = to_jsonable({"a": np.float64(1.5), "b": [np.int64(2), np.bool_(True)],
                         "c": np.array([np.nan, 1.0])})  # fmt: skip
    assert repr(plain) == "{'a': 1.5, 'b': [2, True], 'c': [None, 1.0]}"
