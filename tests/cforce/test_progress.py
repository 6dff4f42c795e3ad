"""Progress on standard error: plain lines when nobody watches a terminal, a bar when one does."""

from __future__ import annotations

import io
import json
import re

from cforce.cli import main
from cforce.progress import Progress, track


def lines_of(total: int, steps: int, **kw) -> list[str]:
    out = io.StringIO()
    with Progress(total, "job", "trial", stream=out, bar=False, **kw) as p:
        for k in range(steps):
            p.update(what=f"item {k}")
    return out.getvalue().splitlines()


def test_few_steps_give_one_line_each_with_elapsed_and_remaining_time():
    lines = lines_of(4, 4)
    assert len(lines) == 4
    assert lines[0].startswith("job: 1/4 trials (item 0), 25 %, ")
    assert "elapsed, about" in lines[0] and lines[0].endswith(" s left")
    assert "left" not in lines[-1]  # nothing is left once all are done


def test_many_steps_give_a_line_per_tenth():
    lines = lines_of(250, 250)
    percents = [int(re.search(r", (\d+) %", line).group(1)) for line in lines]
    assert percents == list(range(10, 101, 10))


def test_disabled_progress_says_nothing():
    assert lines_of(5, 5, enabled=False) == []


def test_a_bar_on_a_terminal_still_prints_what_each_step_was():
    out = io.StringIO()
    with Progress(3, "reproduce", "part", stream=out, bar=True) as p:
        p.update(what="cobstacle done in 1.0 s")
    assert "reproduce: cobstacle done in 1.0 s" in out.getvalue()


def test_track_yields_every_item():
    assert list(track(range(5), "x", enabled=False)) == [0, 1, 2, 3, 4]


def test_json_stays_alone_on_stdout_while_progress_goes_to_stderr(capsys):
    code = main(["sim2d", "--sweep", "--speeds", "0.5,1.5", "--delta-ts", "0.1", "--json"])
    assert code == 0
    out, err = capsys.readouterr()
    json.loads(out)  # the whole of standard output is one JSON document
    assert re.search(r"sweep static: 2/2 runs, 100 %, [\d.]+ s elapsed", err)
    main(["sim2d", "--sweep", "--speeds", "0.5,1.5", "--delta-ts", "0.1", "--json", "--quiet"])
    assert capsys.readouterr().err == ""
