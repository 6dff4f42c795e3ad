"""The reproduction loses no part: each finished part is saved as it finishes, a part that
raises is reported while the others run, an interrupt keeps the finished parts, and a
resumed run reuses the saved ones (stand-in parts: milliseconds)."""

from __future__ import annotations

import math
from pathlib import Path

from safe_brachistochrone.experiments.report import Section, load_section, run_parts


def part(key: str, calls: list[str]):
    def run() -> Section:
        calls.append(key)
        if key == "bad":
            raise ValueError("solver diverged")
        if key == "stop":
            raise KeyboardInterrupt
        return Section(key, f"part {key}", {"x": 1.5, "none": math.nan}, [Path(f"{key}.png")],
                       ["text"])  # fmt: skip

    return run


def runners(keys, calls):
    return {k: part(k, calls) for k in keys}


def test_a_failing_part_is_reported_and_the_others_run(tmp_path):
    calls = []
    done = run_parts(runners(["a", "bad", "b"], calls), ["a", "bad", "b"], tmp_path, quick=True)
    assert [s.key for s in done.sections] == ["a", "b"] and calls == ["a", "bad", "b"]
    assert done.failures == {"bad": "ValueError: solver diverged"} and not done.interrupted
    saved = load_section(tmp_path / "parts" / "a.json", quick=True)
    assert saved.title == "part a" and saved.figures == [Path("a.png")]
    assert saved.results == {"x": 1.5, "none": None}  # NaN is saved as JSON null
    assert not (tmp_path / "parts" / "bad.json").exists()


def test_an_interrupt_keeps_the_finished_parts_and_resume_runs_the_rest(tmp_path):
    calls = []
    keys = ["a", "stop", "b"]
    first = run_parts(runners(keys, calls), keys, tmp_path, quick=False)
    assert first.interrupted and [s.key for s in first.sections] == ["a"]
    calls.clear()
    fixed = runners(["a", "b"], calls) | {"stop": part("c", calls)}
    resumed = run_parts(fixed, keys, tmp_path, quick=False, resume=True)
    assert calls == ["c", "b"]  # "a" came from its saved file
    assert [s.key for s in resumed.sections] == ["a", "c", "b"]
    assert load_section(tmp_path / "parts" / "a.json", quick=True) is None  # other settings
    calls.clear()
    run_parts(fixed, keys, tmp_path, quick=True, resume=True)
    assert calls == ["a", "c", "b"]  # nothing saved with quick=True: all run
