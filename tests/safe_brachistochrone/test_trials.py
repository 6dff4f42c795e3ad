"""Campaigns lose nothing: a trial that raises is recorded and the others go on, each
finished trial is in the journal as it finishes, an interrupt keeps what finished, and a
campaign resumes from its journal.

The trials here are stand-ins (a function of the spec, on a thread pool), so these
tests take milliseconds; the last one runs a real one-trial campaign through the command.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import threading

import pytest

from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.intrusion import Intrusion
from safe_brachistochrone.closed_loop.result import TrialSummary
from safe_brachistochrone.closed_loop.run import TrialSpec
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.trials import (
    TrialJournal,
    map_on_executor,
    run_trials,
    spec_key,
)

HEADER = {"kind": "test", "n": 5, "seed": 3, "speed_range": (0.1, 0.2)}


@pytest.fixture(scope="module")
def specs():
    config = ClosedLoopConfig()
    return [
        TrialSpec(
            config,
            Intrusion(
                start=(1.0, 0.0, 0.5), target=(0.5, 0.0, 0.5), speed=0.1 + 0.1 * k, t_arrive=1.0
            ),
            "md",
            "blended",
            "none",
            True,
            seed=1000 + k,
            index=k,
        )
        for k in range(5)
    ]


def fake_trial(spec: TrialSpec) -> TrialSummary:
    """A stand-in for a closed-loop run: a summary that depends on the spec only."""
    if spec.index == 2:
        raise ValueError(f"trial {spec.index} diverged")
    return TrialSummary(
        index=spec.index,
        method=spec.method.value,
        law=spec.law.value,
        fault=spec.fault,
        fallback=spec.fallback,
        speed=spec.intrusion.speed,
        outcome="reached",
        collided=False,
        min_distance=0.1,
        peak_force=0.0,
        impulse=0.0,
        hic=float("nan"),
        reached=True,
        time_to_target=2.0,
        sim_time=3.0,
        wall_time_s=0.0,
    )


def journal_lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_a_trial_that_raises_is_recorded_and_the_others_go_on(specs, tmp_path):
    journal = TrialJournal(tmp_path / "j.jsonl", HEADER)
    with cf.ThreadPoolExecutor(2) as pool:
        done = run_trials(fake_trial, specs, pool, journal=journal)
    assert [t.index for t in done.trials] == [0, 1, 3, 4]
    assert not done.interrupted
    (failure,) = done.failures
    assert failure.index == 2 and failure.seed == 1002
    assert "ValueError: trial 2 diverged" in failure.error
    lines = journal_lines(tmp_path / "j.jsonl")
    assert lines[0] == {"campaign": json.loads(json.dumps(HEADER))}
    by_key = {line["key"]: line for line in lines[1:]}
    assert set(by_key) == {spec_key(s) for s in specs}  # one line per trial, failed ones too
    assert "diverged" in by_key[spec_key(specs[2])]["error"]
    first = by_key[spec_key(specs[0])]
    assert first["spec"]["seed"] == 1000 and first["spec"]["intrusion"]["speed"] == 0.1
    assert TrialSummary(**first["trial"]).speed == 0.1


def test_map_without_a_callback_still_raises_naming_the_item():
    with pytest.raises(RuntimeError, match="work item 1"):
        map_on_executor(lambda x: 1 / x, [1.0, 0.0], cf.ThreadPoolExecutor(1))


def test_an_interrupt_keeps_the_finished_trials(specs, tmp_path):
    def interrupted_at_3(spec):
        if spec.index == 3:
            raise KeyboardInterrupt  # what Ctrl-C raises in the process running the trial
        return fake_trial(spec) if spec.index != 2 else fake_trial(specs[0])

    journal = TrialJournal(tmp_path / "j.jsonl", HEADER)
    with cf.ThreadPoolExecutor(1) as pool:  # one worker: trials finish in order
        done = run_trials(interrupted_at_3, specs, pool, journal=journal)
    assert done.interrupted
    assert [t.index for t in done.trials] == [0, 1, 0]
    lines = journal_lines(tmp_path / "j.jsonl")[1:]  # after the header: the 3 finished
    # In any order: as_completed hands out the futures already done when it is first asked
    # (all three, on a loaded machine) in no fixed order, and the journal records them so.
    assert sorted(line["spec"]["index"] for line in lines) == [0, 1, 2]
    assert all("trial" in line for line in lines)  # the interrupt itself is no failed trial


def test_resume_runs_only_what_the_journal_lacks(specs, tmp_path):
    path = tmp_path / "j.jsonl"
    with cf.ThreadPoolExecutor(1) as pool:
        first = run_trials(fake_trial, specs[:2], pool, journal=TrialJournal(path, HEADER))
    with path.open("a") as f:
        f.write('{"key": "md/blended/none/fallback/3", "tri')  # a line cut short by a kill
    ran = []
    lock = threading.Lock()

    def counting(spec):
        with lock:
            ran.append(spec.index)
        return fake_trial(spec)

    with cf.ThreadPoolExecutor(2) as pool:
        resumed = run_trials(counting, specs, pool, journal=TrialJournal(path, HEADER, resume=True))
    assert sorted(ran) == [2, 3, 4]  # 0 and 1 were in the journal; 2 fails again
    assert [t.index for t in resumed.trials] == [0, 1, 3, 4]
    as_text = [json.dumps(t.to_dict()) for t in resumed.trials[:2]]  # NaN != NaN, "NaN" == "NaN"
    assert as_text == [json.dumps(t.to_dict()) for t in first.trials]
    assert [f.index for f in resumed.failures] == [2]


def test_a_journal_of_another_campaign_or_an_existing_one_is_refused(specs, tmp_path):
    path = tmp_path / "j.jsonl"
    TrialJournal(path, HEADER)
    with pytest.raises(InvalidInputError, match="exists"):
        TrialJournal(path, HEADER)
    with pytest.raises(InvalidInputError, match="another campaign"):
        TrialJournal(path, HEADER | {"seed": 4}, resume=True)
    with pytest.raises(InvalidInputError, match="no journal"):
        TrialJournal(tmp_path / "none.jsonl", HEADER, resume=True)
    path.write_text(path.read_text() + "not json\n{}\n")
    with pytest.raises(InvalidInputError, match="not a JSON line"):
        TrialJournal(path, HEADER, resume=True)


def test_campaign_command_writes_its_journal_and_resumes_from_it(tmp_path, capsys):
    from safe_brachistochrone.cli import main

    journal = tmp_path / "campaign.jsonl"
    argv = [
        "campaign",
        "--n",
        "1",
        "--seed",
        "4",
        "--quick",
        "--json",
        "--workers",
        "1",
        "--law",
        "MAX",
        "--method",
        "pd",
        "--trials",
        "--journal",
        str(journal),
    ]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    lines = journal_lines(journal)
    assert len(lines) == 2 and lines[1]["spec"]["method"] == "pd"
    assert first["failures"] == [] and first["interrupted"] is False
    assert main(argv) == 2  # the journal exists: refused, not overwritten
    assert "resume" in capsys.readouterr().err
    assert main([*argv, "--resume"]) == 0  # nothing left to run: the journal's trial
    resumed = json.loads(capsys.readouterr().out)
    assert resumed["trials"] == first["trials"]
    assert len(journal_lines(journal)) == 2
