"""A randomized safety campaign: many intrusions of a person into the arm's task, on any executor.

The paper reports (Section VI-C) that "a collision could occur if the human
velocity is greater than a threshold related to the depth sensor bandwidth".
The campaign measures that threshold: ``n`` intrusions, each with the
person's speed, path and arrival time drawn from a seeded distribution
(:func:`sample_intrusions`), are run in closed loop
(:func:`safe_brachistochrone.closed_loop.run.run_trial_spec`) for every pair of
C-force method and stiffness law, and summarised (:func:`summarize`) as

* the collision rate against the person's speed (bins),
* quantiles of the minimum true (Coal) distance between arm and person,
* quantiles of the peak contact force over the trials that touched,
* task completion (reached the target) and the time it took.

Work goes through any :class:`concurrent.futures.Executor`: a
``ProcessPoolExecutor(max_workers=2)`` by default, or Dask's
``distributed.Client(...).get_executor()``. The work items are plain frozen
dataclasses and the work function is a top-level function, so they pickle;
each worker process builds or loads the cached atlas once
(:func:`safe_brachistochrone.closed_loop.perception.shared_atlas`). Trial ``k`` draws its
sensor noise from ``SeedSequence(seed).spawn(n)[k]``, so the results do not
depend on the executor, the number of workers, or the order of completion.

The figures of a campaign are drawn by :mod:`safe_brachistochrone.plotting.campaign`.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cforce.forces.method import Method
from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.faults import FAULT_NAMES
from safe_brachistochrone.closed_loop.intrusion import sample_intrusions
from safe_brachistochrone.closed_loop.perception import cell_footprint
from safe_brachistochrone.closed_loop.result import TrialSummary, filter_figures, mpc_trial_figures
from safe_brachistochrone.closed_loop.run import TrialSpec, run_trial_spec
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.experiments.campaign_stats import (
    SPEED_EDGES,
    collision_rate_by_speed,
    explain_collisions,
    perception_margin,
)
from safe_brachistochrone.experiments.trials import (
    TrialFailure,
    TrialJournal,
    TrialsOutcome,
    executor_name,
    map_on_executor,
    run_trials,
)
from safe_brachistochrone.hardware.arm import load_arm

__all__ = [
    "ISO_HAND_LIMIT_N",
    "SPEED_EDGES",
    "CampaignResult",
    "check_faults",
    "collision_rate_by_speed",
    "executor_name",
    "map_on_executor",
    "run_campaign",
    "run_fault_study",
    "summarize",
    "summarize_by_group",
    "trial_seeds",
]

QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


#: ISO/TS 15066 transient contact limit for the hand, N (2 x 140 N).
ISO_HAND_LIMIT_N = 2.0 * 140.0


@dataclass(frozen=True)
class CampaignResult:
    """All trials of a campaign and their summary per method and law.

    Attributes:
        n: intrusions per (method, law) pair.
        seed: the campaign's seed.
        trials: one :class:`TrialSummary` per run.
        wall_time_s: wall time of the campaign, s.
        executor: the executor's short name (:func:`executor_name`).
        summary: the :func:`summarize` figures, with ``results`` per group.
        failures: the trials that raised instead of finishing (the campaign went on).
        interrupted: a keyboard interrupt stopped the campaign before every trial ran;
            ``trials`` holds those that finished.
    """

    n: int
    seed: int
    trials: list[TrialSummary]
    wall_time_s: float
    executor: str
    summary: dict = field(default_factory=dict)
    failures: list[TrialFailure] = field(default_factory=list)
    interrupted: bool = False

    def to_json(self) -> dict:
        """The campaign as a JSON-ready dictionary (the keys of ``campaign --json``)."""
        out = dict(self.summary)
        out["n"] = self.n
        out["seed"] = self.seed
        out["executor"] = self.executor
        out["wall_time_s"] = self.wall_time_s
        out["interrupted"] = self.interrupted
        out["failures"] = [f.to_dict() for f in self.failures]
        out["trials"] = [t.to_dict() for t in self.trials]
        return out


def _quantiles(values: Sequence[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {f"q{int(round(100 * q)):02d}": None for q in QUANTILES} | {"count": 0}
    qs = np.quantile(v, QUANTILES)
    out: dict[str, float | None] = {
        f"q{int(round(100 * q)):02d}": float(x) for q, x in zip(QUANTILES, qs, strict=True)
    }
    out["mean"] = float(v.mean())
    out["count"] = int(v.size)
    return out


def summarize(trials: Sequence[TrialSummary]) -> dict:
    """Campaign figures over ``trials`` (the keys of ``campaign --json``).

    ``n_trials``, ``collisions``, ``collision_rate_by_speed``, ``min_distance_m`` (quantiles),
    ``peak_force_N`` (quantiles over the trials with contact), ``completed``
    (trials that reached the target), ``time_to_target_s`` (quantiles),
    ``outcomes`` (count per outcome), ``failure_modes_declared`` (count of
    the first failure mode declared, also in runs that went on),
    ``slow_person`` (the trials at or below 0.2 m/s: count and collisions), ``safety_filter``
    (:func:`~safe_brachistochrone.closed_loop.result.filter_figures`), ``mpc``
    (:func:`~safe_brachistochrone.closed_loop.result.mpc_trial_figures`).
    """
    trials = list(trials)
    outcomes: dict[str, int] = {}
    failures: dict[str, int] = {}
    for t in trials:
        outcomes[t.outcome] = outcomes.get(t.outcome, 0) + 1
        if t.failure:
            failures[t.failure] = failures.get(t.failure, 0) + 1
    slow = [t for t in trials if t.speed <= 0.2 + 1e-12]
    return {
        "n_trials": len(trials),
        "collisions": sum(t.collided for t in trials),
        "collision_rate": (sum(t.collided for t in trials) / len(trials)) if trials else None,
        "collision_rate_by_speed": collision_rate_by_speed(trials),
        "min_distance_m": _quantiles([t.min_distance for t in trials]),
        "peak_force_N": _quantiles([t.peak_force for t in trials if t.collided]),
        "impulse_Ns": _quantiles([t.impulse for t in trials if t.collided]),
        "completed": sum(t.reached for t in trials),
        "completion_rate": (sum(t.reached for t in trials) / len(trials)) if trials else None,
        "time_to_target_s": _quantiles([t.time_to_target for t in trials if t.reached]),
        "outcomes": outcomes,
        "failure_modes_declared": failures,
        "slow_person": {
            "max_speed": 0.2,
            "n": len(slow),
            "collisions": sum(t.collided for t in slow),
        },
        "safety_filter": filter_figures(trials),
        "mpc": mpc_trial_figures(trials),
    }


def summarize_by_group(trials: Sequence[TrialSummary]) -> dict[str, dict]:
    """:func:`summarize` per ``"method/law"`` (and per fault and fallback when they vary)."""
    groups: dict[str, list[TrialSummary]] = {}
    faults = {t.fault for t in trials}
    fallbacks = {t.fallback for t in trials}
    for t in trials:
        key = f"{t.method}/{t.law}"
        if len(faults) > 1:
            key += f"/{t.fault}"
        if len(fallbacks) > 1:
            key += "/fallback" if t.fallback else "/no-fallback"
        groups.setdefault(key, []).append(t)
    return {k: summarize(v) for k, v in sorted(groups.items())}


def trial_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent 63-bit seeds from ``SeedSequence(seed)`` (trial ``k`` gets entry ``k``)."""
    if n < 0:
        raise InvalidInputError(f"n must be >= 0, got {n}")
    return [
        int(s.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
        for s in np.random.SeedSequence(seed).spawn(n)
    ]


def check_faults(faults: Iterable[str], fault_start: float = 0.3) -> tuple[str, ...]:
    """The fault names, checked before any trial runs (a worker's error would come late).

    Raises :class:`InvalidInputError` for an unknown name or a ``fault_start``
    (s) that is not a finite time >= 0.
    """
    faults = tuple(faults)
    unknown = [f for f in faults if f not in FAULT_NAMES]
    if unknown:
        raise InvalidInputError(
            f"unknown fault(s) {unknown}; known: {', '.join(FAULT_NAMES)}",
            name="fault",
            value=unknown,
        )
    if isinstance(fault_start, bool) or not (
        isinstance(fault_start, int | float) and math.isfinite(fault_start) and fault_start >= 0
    ):
        raise InvalidInputError(
            f"fault_start must be a finite time >= 0 s, got {fault_start!r}",
            name="fault_start",
            value=fault_start,
        )
    return faults


def _intrusions_and_seeds(n: int, seed: int, config: ClosedLoopConfig, speed_range) -> tuple:
    """The campaign's ``n`` intrusions (drawn from ``seed``) and the trials' seeds."""
    if n < 1:
        raise InvalidInputError(f"n must be a positive number of intrusions, got {n}")
    rng = np.random.default_rng(seed)
    intrusions = sample_intrusions(rng, n, config, speed_range=speed_range)
    return intrusions, trial_seeds(seed, n)


def run_campaign(
    n: int,
    seed: int = 0,
    methods: Iterable[Method | str] = (Method.MD,),
    laws: Iterable[Law | str] = (Law.BLENDED,),
    config: ClosedLoopConfig | None = None,
    executor: cf.Executor | None = None,
    max_workers: int = 2,
    speed_range: tuple[float, float] = (0.05, 2.0),
    fault: str = "none",
    fallback: bool = True,
    progress: bool = False,
    journal: str | Path | None = None,
    resume: bool = False,
) -> CampaignResult:
    """Run ``n`` randomized intrusions per (method, law) pair in closed loop.

    Nothing finished is lost (:mod:`safe_brachistochrone.experiments.trials`): a
    trial that raises is recorded in ``failures`` and the others go on; a
    keyboard interrupt returns the trials that finished (``interrupted``); with
    ``journal`` each trial is written to that JSON-lines file as it finishes,
    and ``resume=True`` continues the campaign that file holds.

    Args:
        n: intrusions per pair (the same ``n`` intrusions for every pair).
        seed: seed of the intrusion distribution and the sensor noise.
        methods: C-force methods (:class:`~cforce.forces.method.Method`
            or their names ``static``, ``cog``, ``md``, ``pd``).
        laws: stiffness laws (:class:`~safe_brachistochrone.control.laws.Law`
            or their names).
        config: a :class:`~safe_brachistochrone.closed_loop.config.ClosedLoopConfig`
            (default: the shipped task).
        executor: any :class:`concurrent.futures.Executor`; ``None`` makes a
            process pool of ``max_workers``.
        speed_range: the person's hand speed is uniform in this range, m/s.
        fault: a name of :data:`safe_brachistochrone.closed_loop.faults.FAULT_NAMES`.
        fallback: enable the degraded-perception fallback.
        progress: show a progress bar (stderr).
        journal: a JSON-lines file of the finished trials (``None``: none).
        resume: continue the campaign of ``journal`` (its parameters must match).
    """
    methods = tuple(Method.parse(m) for m in methods)
    laws = tuple(Law.parse(law) for law in laws)
    (fault,) = check_faults([fault])
    config = ClosedLoopConfig() if config is None else config
    intrusions, seeds = _intrusions_and_seeds(n, seed, config, speed_range)
    specs = [
        TrialSpec(config, intrusions[k], method, law, fault, fallback, seeds[k], index=k)
        for method in methods
        for law in laws
        for k in range(n)
    ]
    header = {
        "kind": "campaign",
        "n": n,
        "seed": seed,
        "methods": [m.value for m in methods],
        "laws": [law.value for law in laws],
        "fault": fault,
        "fallback": fallback,
        "speed_range": list(speed_range),
        "config": repr(config),
    }
    start = time.perf_counter()
    name = "process" if executor is None else executor_name(executor)
    done = _run(specs, executor, max_workers, progress, "trials", header, journal, resume)
    wall = time.perf_counter() - start
    summary = summarize(done.trials)
    summary["results"] = summarize_by_group(done.trials)
    summary["methods"] = header["methods"]
    summary["laws"] = header["laws"]
    summary["fault"] = fault
    summary["fallback"] = fallback
    summary["failed"] = len(done.failures)
    summary["collisions_explained"] = explain_collisions(done.trials, _margin(config))
    return CampaignResult(
        n=n,
        seed=seed,
        trials=done.trials,
        wall_time_s=wall,
        executor=name,
        summary=summary,
        failures=done.failures,
        interrupted=done.interrupted,
    )


def _margin(config: ClosedLoopConfig) -> dict:
    """The perception's blind time and margin (:func:`perception_margin`) for ``config``."""
    arm = load_arm(config.task.arm)
    footprint = cell_footprint(arm, config.perception.grid(arm.model))
    return perception_margin(config.perception, footprint)


def _run(specs, executor, max_workers, progress, desc, header, journal, resume) -> TrialsOutcome:
    """:func:`run_trials` of ``specs``, with a journal when one is named."""
    book = None if journal is None else TrialJournal(journal, header, resume=resume)
    if book is None and resume:
        raise InvalidInputError("resume needs the journal to resume", name="resume", value=resume)
    return run_trials(run_trial_spec, specs, executor, max_workers, progress, desc, book)


def _fault_entry(
    trials: Sequence[TrialSummary], fault: str, fallbacks: Sequence[bool] = (True, False)
) -> dict:
    """One fault's figures, with (``fallback``) and without (``no_fallback``) the fallback."""
    entry = {}
    for fallback in fallbacks:
        ts = [t for t in trials if t.fault == fault and t.fallback == fallback]
        s = summarize(ts)
        s["detection_delay_s"] = _quantiles([t.detection_delay for t in ts])
        s["within_hand_limit"] = all(t.peak_force <= ISO_HAND_LIMIT_N for t in ts)
        s["max_peak_force_N"] = max((t.peak_force for t in ts), default=0.0)
        entry["fallback" if fallback else "no_fallback"] = s
    return entry


def _check_fallbacks(fallbacks: Iterable[bool]) -> tuple[bool, ...]:
    """The study's fallback arms: distinct ``True``/``False`` values, at least one."""
    out = tuple(fallbacks)
    if not out or len(set(out)) != len(out) or not all(isinstance(f, bool) for f in out):
        raise InvalidInputError(
            f"fallbacks must be distinct True/False values, at least one; got {out!r}",
            name="fallbacks",
            value=out,
        )
    return out


def run_fault_study(
    n: int,
    seed: int = 0,
    faults: Iterable[str] | None = None,
    method: Method | str = Method.MD,
    law: Law | str = Law.BLENDED,
    config: ClosedLoopConfig | None = None,
    executor: cf.Executor | None = None,
    max_workers: int = 2,
    speed_range: tuple[float, float] = (0.05, 1.0),
    fault_start: float = 0.3,
    progress: bool = False,
    journal: str | Path | None = None,
    resume: bool = False,
    fallbacks: Iterable[bool] = (True, False),
) -> dict:
    """Each sensor fault, with and without the fallback, over the same ``n`` intrusions.

    The fault starts at ``fault_start`` s and lasts to the end of the run. For
    each fault the dictionary holds, under ``"fallback"`` and
    ``"no_fallback"``, the :func:`summarize` figures (``collisions``,
    ``peak_force_N``, ...) and the watchdog's ``detection_delay_s``
    (quantiles over the runs: fault start to first alarm). ``iso_hand_limit_N``
    is the ISO/TS 15066 transient limit for the hand (2 x 140 N)
    and ``within_hand_limit`` says whether every contact stayed below it.
    ``failures``, ``interrupted``, ``journal`` and ``resume`` are as in
    :func:`run_campaign`. ``fallbacks`` chooses the arms of the study: ``(True,)``
    runs only the trials with the fallback (half the work, for a check of the
    fallback's claim alone), and the dictionary then has no ``"no_fallback"``.
    """
    faults = check_faults(FAULT_NAMES if faults is None else faults, fault_start)
    fallbacks = _check_fallbacks(fallbacks)
    method, law = Method.parse(method), Law.parse(law)
    config = ClosedLoopConfig() if config is None else config
    intrusions, seeds = _intrusions_and_seeds(n, seed, config, speed_range)
    specs = [
        TrialSpec(
            config,
            intrusions[k],
            method,
            law,
            fault,
            fallback,
            seeds[k],
            index=k,
            fault_start=fault_start,
        )
        for fault in faults
        for fallback in fallbacks
        for k in range(n)
    ]
    header = {
        "kind": "fault study",
        "n": n,
        "seed": seed,
        "faults": list(faults),
        "method": method.value,
        "law": law.value,
        "speed_range": list(speed_range),
        "fault_start": fault_start,
        "config": repr(config),
    }
    if fallbacks != (True, False):  # the journal of a full study keeps its old header
        header["fallbacks"] = list(fallbacks)
    start = time.perf_counter()
    done = _run(specs, executor, max_workers, progress, "fault runs", header, journal, resume)
    trials = done.trials
    out: dict = {
        "n": n,
        "seed": seed,
        "method": method.value,
        "law": law.value,
        "fault_start_s": fault_start,
        "speed_range_m_s": list(speed_range),
        "iso_hand_limit_N": ISO_HAND_LIMIT_N,
        "executor": "process" if executor is None else executor_name(executor),
        "faults": {fault: _fault_entry(trials, fault, fallbacks) for fault in faults},
    }
    out["wall_time_s"] = time.perf_counter() - start
    out["interrupted"] = done.interrupted
    out["failures"] = [f.to_dict() for f in done.failures]
    out["trials"] = [t.to_dict() for t in trials]
    return out
