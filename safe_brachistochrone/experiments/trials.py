"""Running a campaign's trials so that nothing is lost: executors, failures, a journal, resume.

:func:`map_on_executor` computes a function over work items on any
:class:`concurrent.futures.Executor`. :func:`run_trials` runs a campaign's
:class:`~safe_brachistochrone.closed_loop.run.TrialSpec` items with it and

* writes each finished trial to a :class:`TrialJournal` (one JSON line per
  trial, with its seed and spec) the moment it finishes;
* records a trial that raises as a :class:`TrialFailure` (its error) and goes on
  with the others;
* stops at a keyboard interrupt (SIGINT), keeping the trials that finished;
* skips, when resuming a journal, every trial the journal holds as finished
  (the failed ones run again).

Trial ``k``'s seed is part of its spec, so a resumed campaign gives the same
trials as one run in one go.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cforce.progress import progress_bar
from safe_brachistochrone.closed_loop.result import TrialSummary
from safe_brachistochrone.closed_loop.run import TrialSpec
from safe_brachistochrone.errors import InvalidInputError

__all__ = [
    "TrialFailure",
    "TrialJournal",
    "TrialsOutcome",
    "executor_name",
    "map_on_executor",
    "run_trials",
    "spec_key",
]


def executor_name(executor: cf.Executor) -> str:
    """A short name of an executor for reports (``process``, ``thread``, ``dask``, ...)."""
    kind = type(executor).__name__
    if "Client" in kind or type(executor).__module__.startswith("distributed"):
        return "dask"
    if isinstance(executor, cf.ProcessPoolExecutor):
        return "process"
    if isinstance(executor, cf.ThreadPoolExecutor):
        return "thread"
    return kind


def map_on_executor(
    fn: Callable,
    items: Sequence,
    executor: cf.Executor | None = None,
    max_workers: int = 2,
    progress: bool = False,
    desc: str = "trials",
    on_result: Callable[[int, Any, Exception | None], None] | None = None,
) -> list:
    """``[fn(item) for item in items]`` computed on ``executor``, in the order of ``items``.

    ``executor`` is any :class:`concurrent.futures.Executor`; ``None`` makes a
    ``ProcessPoolExecutor(max_workers)`` for the call and shuts it down after.
    ``fn`` and the items must pickle (a top-level function and plain data).

    Without ``on_result`` a worker's exception is raised here, naming the item
    that failed, and the other items are cancelled. With it, ``on_result(k,
    value, error)`` is called as each item ``k`` finishes (``error`` is the
    exception of a failed item, whose entry in the returned list is ``None``)
    and every item runs. A keyboard interrupt cancels the items not started and
    propagates.
    """
    items = list(items)
    own = executor is None
    if own:
        executor = cf.ProcessPoolExecutor(max_workers=max_workers)
    futures = []
    try:
        futures = [executor.submit(fn, item) for item in items]
        index = {f: k for k, f in enumerate(futures)}
        results: list = [None] * len(futures)
        bar = progress_bar(len(futures), desc, "trial", enabled=progress)
        for fut in cf.as_completed(futures):
            k = index[fut]
            try:
                results[k] = fut.result()
            except Exception as exc:
                if on_result is None:
                    raise RuntimeError(f"work item {k} ({items[k]!r:.200}) failed: {exc}") from exc
                on_result(k, None, exc)
            else:
                if on_result is not None:
                    on_result(k, results[k], None)
            bar.update()
        bar.close()
        return results
    finally:
        for other in futures:
            other.cancel()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)


def spec_key(spec: TrialSpec) -> str:
    """The name of a trial within its campaign: ``method/law/fault/fallback/index``."""
    fallback = "fallback" if spec.fallback else "no-fallback"
    return f"{spec.method.value}/{spec.law.value}/{spec.fault}/{fallback}/{spec.index}"


def spec_record(spec: TrialSpec) -> dict:
    """A trial's spec as JSON data (all but the campaign's shared configuration)."""
    return {
        "index": spec.index,
        "seed": spec.seed,
        "method": spec.method.value,
        "law": spec.law.value,
        "fault": spec.fault,
        "fallback": spec.fallback,
        "fault_start": spec.fault_start,
        "intrusion": asdict(spec.intrusion),
    }


@dataclass(frozen=True)
class TrialFailure:
    """A trial that raised instead of finishing: its name, seed and error message."""

    key: str
    index: int
    seed: int
    error: str

    def to_dict(self) -> dict:
        """The failure as a JSON-ready dictionary."""
        return asdict(self)


class TrialJournal:
    """A JSON-lines file of a campaign's finished trials, written as each one finishes.

    The first line holds the campaign's parameters (``header``); each further
    line holds one trial: ``key``, ``spec`` (:func:`spec_record`, with the
    trial's seed) and either ``trial`` (the :class:`TrialSummary`) or ``error``.
    A new journal refuses to overwrite a file that holds trials; ``resume=True``
    reads it instead (its header must match this campaign's) and keeps its
    finished trials in :attr:`done`. A last line cut short by a kill is ignored.
    """

    def __init__(self, path: str | Path, header: dict, resume: bool = False) -> None:
        self.path = Path(path)
        self.header = json.loads(json.dumps(header))  # as it reads back (lists, not tuples)
        self.done: dict[str, TrialSummary] = {}
        if resume:
            self._read()
        elif self.path.exists() and self.path.stat().st_size > 0:
            raise InvalidInputError(
                f"{self.path}: a campaign journal exists; resume it or name a new file",
                name="journal",
                value=self.path,
            )
        else:
            self._write({"campaign": self.header})

    def _read(self) -> None:
        if not self.path.is_file():
            raise InvalidInputError(f"{self.path}: no journal to resume", name="journal")
        lines = self.path.read_text().splitlines()
        records = []
        for n, line in enumerate(lines, 1):
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                if n < len(lines):
                    raise InvalidInputError(
                        f"{self.path}:{n}: not a JSON line", name="journal", value=line[:80]
                    ) from None
        if not records or records[0].get("campaign") != self.header:
            found = records[0].get("campaign") if records else None
            raise InvalidInputError(
                f"{self.path}: the journal is of another campaign: {found} != {self.header}",
                name="journal",
                value=self.path,
            )
        for record in records[1:]:
            if "trial" in record:
                self.done[record["key"]] = TrialSummary(**record["trial"])
            else:
                self.done.pop(record["key"], None)

    def _write(self, record: dict) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(record) + "\n")

    def record(self, spec: TrialSpec, trial: TrialSummary | None, error: Exception | None) -> None:
        """Append one finished (``trial``) or failed (``error``) trial."""
        entry: dict = {"key": spec_key(spec), "spec": spec_record(spec)}
        if error is None:
            entry["trial"] = trial.to_dict()
        else:
            entry["error"] = f"{type(error).__name__}: {error}"
        self._write(entry)


@dataclass(frozen=True)
class TrialsOutcome:
    """What :func:`run_trials` gives back: the finished trials (in spec order), the
    failures, and whether a keyboard interrupt stopped the run early."""

    trials: list[TrialSummary]
    failures: list[TrialFailure]
    interrupted: bool


def run_trials(
    fn: Callable[[TrialSpec], TrialSummary],
    specs: Sequence[TrialSpec],
    executor: cf.Executor | None = None,
    max_workers: int = 2,
    progress: bool = False,
    desc: str = "trials",
    journal: TrialJournal | None = None,
) -> TrialsOutcome:
    """Run ``fn`` over ``specs``; see the module's description of what is kept."""
    results: list[TrialSummary | None] = [None] * len(specs)
    errors: dict[int, TrialFailure] = {}
    todo = []
    for k, spec in enumerate(specs):
        done = journal.done.get(spec_key(spec)) if journal is not None else None
        if done is None:
            todo.append(k)
        else:
            results[k] = done

    def finished(j: int, trial: TrialSummary | None, error: Exception | None) -> None:
        spec = specs[todo[j]]
        results[todo[j]] = trial
        if error is not None:
            errors[todo[j]] = TrialFailure(
                spec_key(spec), spec.index, spec.seed, f"{type(error).__name__}: {error}"
            )
        if journal is not None:
            journal.record(spec, trial, error)

    interrupted = False
    try:
        map_on_executor(
            fn, [specs[k] for k in todo], executor, max_workers, progress, desc, finished
        )
    except KeyboardInterrupt:
        interrupted = True
    trials = [t for t in results if t is not None]
    failures = [errors[k] for k in sorted(errors)]
    return TrialsOutcome(trials, failures, interrupted)
