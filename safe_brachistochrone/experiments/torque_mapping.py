"""The C-force's torque mapping compared: the paper's ``tau_C + F_R`` against ``M(q) F_R / m_ref``.

The paper adds the C-force to the joint torques as it is (Section III,
``tau = tau_C + F_R``: :attr:`ForceMetric.IDENTITY`, the closed loop's
default). The alternative, :attr:`ForceMetric.INERTIA`, maps it through the
inertia matrix (``tau_R = M(q) F_R / m_ref``), so that the repulsion
accelerates the arm along ``F_R`` whatever each joint's inertia
(:mod:`safe_brachistochrone.closed_loop.controller`).
:func:`compare_force_metrics` runs the same campaign (the same intrusions,
seeds and sensor noise) under both mappings and reports, per mapping,

* collisions with their 95 % Wilson interval,
* the smallest true distance (quantiles), and
* the peak contact force over the trials that touched;

and, intrusion by intrusion (a paired comparison), the difference of the
smallest true distance, inertia minus identity, with its mean and a 95 %
normal interval of the mean. ``keep_inertia`` is true only when the
inertia-weighted mapping shows fewer collisions, or as many and a clearance
difference whose interval lies above zero.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from safe_brachistochrone.closed_loop.config import ClosedLoopConfig, ForceMetric
from safe_brachistochrone.experiments.campaign import run_campaign
from safe_brachistochrone.experiments.campaign_stats import Z95, wilson_interval

__all__ = ["compare_force_metrics", "mapping_sentences"]


def _metric_figures(result) -> dict:
    s = result.summary
    n = s["n_trials"]
    lo, hi = wilson_interval(s["collisions"], n)
    return {
        "n_trials": n,
        "collisions": s["collisions"],
        "collision_rate": s["collision_rate"],
        "collision_rate_ci95": [lo, hi],
        "min_distance_m": s["min_distance_m"],
        "peak_force_N": s["peak_force_N"],
        "completed": s["completed"],
        "failed": s["failed"],
        "wall_time_s": result.wall_time_s,
    }


def _paired(a, b) -> dict:
    """Mean difference ``a - b`` of the smallest distance (m) by intrusion, with its 95 %."""
    da = {t.index: t.min_distance for t in a.trials}
    db = {t.index: t.min_distance for t in b.trials}
    common = sorted(set(da) & set(db))
    d = np.array([da[k] - db[k] for k in common], dtype=float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return {"n": int(d.size), "mean_m": math.nan, "ci95_m": [math.nan, math.nan]}
    mean = float(d.mean())
    half = Z95 * float(d.std(ddof=1)) / math.sqrt(d.size)
    return {
        "n": int(d.size),
        "mean_m": mean,
        "ci95_m": [mean - half, mean + half],
        "inertia_farther": int(np.count_nonzero(d > 0)),
        "identity_farther": int(np.count_nonzero(d < 0)),
    }


def _journal_of(path: Path, metric: str) -> Path:
    """The journal of one mapping beside ``path``: ``STEM_METRIC.SUFFIX``."""
    return path.with_name(f"{path.stem}_{metric}{path.suffix or '.jsonl'}")


def compare_force_metrics(
    n: int,
    seed: int,
    method: str = "md",
    law: str = "blended",
    config: ClosedLoopConfig | None = None,
    executor=None,
    max_workers: int = 2,
    speed_range: tuple[float, float] = (0.05, 2.0),
    progress: bool = False,
    journal: str | Path | None = None,
    resume: bool = False,
) -> dict:
    """The campaign of ``n`` intrusions under each torque mapping (module docstring).

    ``config`` (default the shipped task) is run as it is but for the
    mapping; ``journal`` (``FILE.jsonl``) keeps one journal per mapping
    (``FILE_inertia.jsonl``, ``FILE_identity.jsonl``) for ``resume``.
    """
    config = ClosedLoopConfig() if config is None else config
    results = {}
    for metric in (ForceMetric.INERTIA, ForceMetric.IDENTITY):
        cfg = replace(config, force=replace(config.force, metric=metric))
        book = None if journal is None else _journal_of(Path(journal), metric.value)
        results[metric.value] = run_campaign(
            n, seed=seed, methods=(method,), laws=(law,), config=cfg, executor=executor,
            max_workers=max_workers, speed_range=speed_range, progress=progress,
            journal=book, resume=resume,
        )  # fmt: skip
    inertia, identity = results["inertia"], results["identity"]
    paired = _paired(inertia, identity)
    fewer = inertia.summary["collisions"] < identity.summary["collisions"]
    same = inertia.summary["collisions"] == identity.summary["collisions"]
    farther = paired["n"] >= 2 and paired["ci95_m"][0] > 0
    return {
        "n": n,
        "seed": seed,
        "method": method,
        "law": law,
        "speed_range_m_s": list(speed_range),
        "metrics": {k: _metric_figures(r) for k, r in results.items()},
        "clearance_difference": paired,
        "keep_inertia": bool(fewer or (same and farther)),
        "collisions_explained": {k: r.summary["collisions_explained"] for k, r in results.items()},
    }


def mapping_sentences(cmp: dict) -> list[str]:
    """Sentences of the comparison, computed from :func:`compare_force_metrics`'s dictionary."""
    lines = []
    for name, label in (("inertia", "M(q) F_R / m_ref"), ("identity", "F_R (the paper's)")):
        m = cmp["metrics"][name]
        lo, hi = m["collision_rate_ci95"]
        md = m["min_distance_m"]
        pf = m["peak_force_N"]
        peak = (
            f"peak force median {pf['q50']:.0f} N, max {pf['q100']:.0f} N"
            if pf["count"]
            else ("no contact")
        )
        lines.append(
            f"- {name} ({label}): {m['collisions']} collisions in {m['n_trials']} "
            f"(95 % interval {100 * lo:.0f}-{100 * hi:.0f} %), smallest distance median "
            f"{1000 * md['q50']:.1f} mm, 5 % quantile {1000 * md['q05']:.1f} mm; {peak}."
        )
    d = cmp["clearance_difference"]
    if d["n"] >= 2:
        lines.append(
            f"- paired by intrusion (n = {d['n']}): inertia minus identity smallest distance "
            f"{1000 * d['mean_m']:+.1f} mm on average (95 % interval "
            f"{1000 * d['ci95_m'][0]:+.1f} to {1000 * d['ci95_m'][1]:+.1f} mm); inertia farther in "
            f"{d['inertia_farther']}, identity farther in {d['identity_farther']}."
        )
    verdict = (
        "the inertia-weighted mapping shows fewer collisions or more clearance"
        if cmp["keep_inertia"]
        else "the inertia-weighted mapping shows neither fewer collisions nor more clearance: "
        "the paper's tau = tau_C + F_R is the default"
    )
    lines.append(f"- verdict: {verdict}.")
    return lines
