"""The paper's Section V outcomes over a neighbourhood of a scenario, not at one tuning.

A pattern reproduces when it survives small changes of the set-up. Each
shipped scenario declares a neighbourhood in its ``[neighbourhood]`` table:
a range for each of some parameters of :data:`~cforce.sim2d.ranges.PARAMETERS`
(the obstacle's start time ``t_ref`` and speed, the frame period ``Delta t``,
factors on the force gains, the obstacle's centre). :func:`sample_cases`
draws ``n`` cases from it by Latin hypercube sampling
(:class:`scipy.stats.qmc.LatinHypercube`, seeded, so a seed names one sample),
:func:`apply_case` makes each case's scenario and :func:`run_neighbourhood`
runs every C-force on every case.

Every run goes on through a collision (``through_collisions`` of
:func:`~cforce.sim2d.simulation.simulate`): the least clearance of a run that
collides is then how deep the point went into the obstacle, so that "the
static C-force collides" is held to a margin as "MD avoids" is.

The patterns checked (:meth:`NeighbourhoodResult.pattern`):

* moving obstacle (Fig. 8): the static C-force's path enters the obstacle by
  at least :data:`CLEARANCE_MARGIN`, while MD's and PD's keep at least that
  clearance;
* static obstacle (Fig. 7): every method reaches the target with at least
  that clearance, and the COG and MD paths are the same within
  :data:`PATH_TOLERANCE` (their Hausdorff distance, :func:`path_gap`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.stats import qmc

from cforce import checks
from cforce.errors import InvalidInputError
from cforce.forces.method import Method
from cforce.progress import track
from cforce.sim2d.scenario import Scenario, load_scenario
from cforce.sim2d.simulation import SimResult, simulate

CLEARANCE_MARGIN = 0.02
"""rad: the margin a pattern holds by: an avoiding run keeps at least this clearance, a
colliding one goes at least this deep into the obstacle (less than one 0.05 rad cell)."""

PATH_TOLERANCE = 0.05
"""rad: two paths are "the same" when their Hausdorff distance is at most one grid cell
of the shipped scenarios (0.05 rad), the resolution at which the C-force knows the obstacle."""

DEFAULT_CASES = 32
"""Cases of ``cforce sim2d --neighbourhood`` unless ``--cases`` says otherwise."""


def sample_cases(scenario: Scenario, n: int, seed: int) -> list[dict[str, float]]:
    """``n`` cases of the scenario's neighbourhood, a Latin hypercube sample seeded by ``seed``.

    Raises:
        InvalidInputError: the scenario declares no neighbourhood, or ``n`` is not
            a positive integer.
    """
    n = checks.positive_int("cases", n)
    ranges = scenario.neighbourhood
    if not ranges:
        raise InvalidInputError(
            f"scenario {scenario.name!r} declares no [neighbourhood] table", name="scenario"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInputError(f"seed must be an integer >= 0, got {seed!r}", name="seed")
    names = list(ranges)
    low = np.array([ranges[k][0] for k in names])
    high = np.array([ranges[k][1] for k in names])
    unit = qmc.LatinHypercube(d=len(names), seed=np.random.default_rng(int(seed))).random(n)
    return [dict(zip(names, (low + (high - low) * row).tolist(), strict=True)) for row in unit]


def apply_case(scenario: Scenario, case: dict[str, float]) -> Scenario:
    """The scenario with the parameters of ``case`` (names of
    :data:`~cforce.sim2d.ranges.PARAMETERS`) set."""
    sc = scenario.with_obstacle_speed(case["speed"]) if "speed" in case else scenario
    ob = sc.obstacle
    center = ob.center.copy()
    if "center_x" in case:
        center[0] = case["center_x"]
    if "center_y" in case:
        center[1] = case["center_y"]
    changes: dict[str, Any] = {
        "obstacle": dataclasses.replace(ob, center=center, t_ref=case.get("t_ref", ob.t_ref))
    }
    if "delta_t" in case:
        steps = max(1, round(case["delta_t"] / sc.dt))
        changes["delta_t"] = round(steps * sc.dt, 12)
    if "K_S_scale" in case:
        changes["K_S"] = sc.K_S * case["K_S_scale"]
    if "K_scale" in case:
        changes["K"] = {m: k * case["K_scale"] for m, k in sc.K.items()}
    return sc.replace(**changes)


def path_gap(a: SimResult, b: SimResult) -> float:
    """Hausdorff distance (rad) between the paths of two runs (their sampled configurations)."""
    d_ab = cKDTree(b.q).query(a.q)[0].max()
    d_ba = cKDTree(a.q).query(b.q)[0].max()
    return float(max(d_ab, d_ba))


@dataclass(frozen=True)
class NeighbourhoodResult:
    """Every C-force on every case of a scenario's neighbourhood.

    Attributes:
        scenario: scenario name.
        moving: whether its obstacle moves (Fig. 8) or not (Fig. 7).
        seed: the seed of the sample.
        ranges: the declared ranges, ``name -> (low, high)``.
        cases: the sampled parameters, one dict per case.
        methods: method names, the columns of the arrays.
        collided, reached: ``(n_cases, n_methods)`` booleans.
        min_clearance: ``(n_cases, n_methods)``, least signed clearance (rad);
            negative: how deep a colliding run went in.
        arrival: ``(n_cases, n_methods)``, time (s) to the target of the runs
            that reached it without a collision, NaN otherwise.
        cog_md_gap: ``(n_cases,)``, :func:`path_gap` of the COG and MD runs (rad),
            NaN unless both were run.
    """

    scenario: str
    moving: bool
    seed: int
    ranges: dict[str, tuple[float, float]]
    cases: list[dict[str, float]]
    methods: tuple[str, ...]
    collided: NDArray[np.bool_]
    reached: NDArray[np.bool_]
    min_clearance: NDArray[np.float64]
    arrival: NDArray[np.float64]
    cog_md_gap: NDArray[np.float64]

    @property
    def n(self) -> int:
        """Number of cases."""
        return len(self.cases)

    def column(self, method: Method | str) -> int:
        """Column of ``method`` in the arrays."""
        name = Method.parse(method).value
        if name not in self.methods:
            raise InvalidInputError(f"method {name!r} was not run; run: {list(self.methods)}")
        return self.methods.index(name)

    def summary(self, method: Method | str) -> dict[str, Any]:
        """The figures of one method over the neighbourhood.

        ``avoid_fraction``: cases without a collision; ``min_clearance_rad``: the
        least clearance over all cases (rad); ``median_arrival_s``: median time to
        the target of the cases that reached it without a collision (``None`` if
        none did); ``reach_fraction``; the 20th, 50th and 80th percentiles of the
        clearance (rad) under ``clearance_percentiles_rad``.
        """
        k = self.column(method)
        cl = self.min_clearance[:, k]
        t = self.arrival[:, k]
        t = t[np.isfinite(t)]
        return {
            "avoid_fraction": float(np.mean(~self.collided[:, k])),
            "min_clearance_rad": float(cl.min()),
            "median_arrival_s": float(np.median(t)) if t.size else None,
            "reach_fraction": float(np.mean(np.isfinite(self.arrival[:, k]))),
            "clearance_percentiles_rad": {
                f"p{p}": float(np.percentile(cl, p)) for p in (20, 50, 80)
            },
        }

    def holds(self) -> NDArray[np.bool_]:
        """Per case, whether the scenario's pattern holds with its margin (module docstring).

        Needs the static, MD and PD runs of a moving scenario, the COG and MD runs
        of a static one (the pattern of a static scenario is judged on the methods run).
        """
        m = CLEARANCE_MARGIN
        cl = self.min_clearance
        if self.moving:
            deep = cl[:, self.column(Method.STATIC)] <= -m
            safe = [cl[:, self.column(x)] >= m for x in (Method.MD, Method.PD)]
            return deep & safe[0] & safe[1]
        all_safe = np.all(cl >= m, axis=1) & np.all(np.isfinite(self.arrival), axis=1)
        return all_safe & (self.cog_md_gap <= PATH_TOLERANCE)

    def pattern(self) -> dict[str, Any]:
        """The pattern's statement, the fraction of cases where it holds, and its margins."""
        if self.moving:
            text = (
                "static C-force collides (depth >= margin); MD and PD avoid (clearance >= margin)"
            )
        else:
            text = (
                "every C-force reaches with clearance >= margin; COG and MD paths agree "
                "within path_tolerance"
            )
        out = {
            "statement": text,
            "holds_fraction": float(np.mean(self.holds())),
            "margin_rad": CLEARANCE_MARGIN,
        }
        if not self.moving:
            gap = self.cog_md_gap
            out["path_tolerance_rad"] = PATH_TOLERANCE
            out["cog_md_gap_max_rad"] = float(np.max(gap)) if np.all(np.isfinite(gap)) else None
        return out

    def to_dict(self, rows: bool = False) -> dict[str, Any]:
        """The JSON of ``cforce sim2d --neighbourhood``; ``rows`` adds one row per case."""
        out: dict[str, Any] = {
            "cases": self.n,
            "methods": {m: self.summary(m) for m in self.methods},
            "scenario": self.scenario,
            "seed": self.seed,
            "ranges": {k: list(v) for k, v in self.ranges.items()},
        }
        needed = ("static", "md", "pd") if self.moving else ("cog", "md")
        if all(m in self.methods for m in needed):  # the pattern's methods were run
            out["pattern"] = self.pattern()
        if rows:
            out["rows"] = [self._row(i) for i in range(self.n)]
        return out

    def _row(self, i: int) -> dict[str, Any]:
        runs = {
            m: {
                "collided": bool(self.collided[i, k]),
                "reached": bool(self.reached[i, k]),
                "min_clearance_rad": float(self.min_clearance[i, k]),
            }
            for k, m in enumerate(self.methods)
        }
        return {"parameters": self.cases[i], "runs": runs}


def run_neighbourhood(
    scenario: Scenario | str | Path,
    cases: int = DEFAULT_CASES,
    seed: int = 0,
    methods: tuple[Method | str, ...] = tuple(Method),
    progress: bool = False,
) -> NeighbourhoodResult:
    """Run every method of ``methods`` on ``cases`` cases of the scenario's neighbourhood.

    Args:
        scenario: a scenario with a ``[neighbourhood]`` table (name, path or object).
        cases: number of cases (positive).
        seed: seed of the Latin hypercube sample (integer >= 0).
        methods: the C-forces to run.
        progress: show a progress bar on standard error.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    names = tuple(Method.parse(m).value for m in methods)
    sample = sample_cases(sc, cases, seed)
    shape = (len(sample), len(names))
    collided, reached = np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool)
    clearance, arrival = np.zeros(shape), np.full(shape, np.nan)
    gap = np.full(len(sample), np.nan)
    indices = range(len(sample))
    if progress:
        indices = track(indices, f"neighbourhood of {sc.name}", "case")
    for i in indices:
        case_sc = apply_case(sc, sample[i])
        runs = {m: simulate(case_sc, m, through_collisions=True) for m in names}
        for k, r in enumerate(runs.values()):
            collided[i, k], reached[i, k] = r.collided, r.reached
            clearance[i, k] = r.min_clearance
            if r.reached and not r.collided:
                arrival[i, k] = r.time_to_target
        if "cog" in runs and "md" in runs:
            gap[i] = path_gap(runs["cog"], runs["md"])
    return NeighbourhoodResult(
        sc.name,
        sc.obstacle.moving,
        int(seed),
        dict(sc.neighbourhood),
        sample,
        names,
        collided,
        reached,
        clearance,
        arrival,
        gap,
    )
