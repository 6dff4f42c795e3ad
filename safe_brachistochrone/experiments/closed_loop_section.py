"""The report's closed-loop part: one run with a person reaching in, and a small campaign.

The paper's Sections VI-B and VI-C (Figs. 11 and 12): the figures of one run,
its 3-D replay, and a randomized campaign whose collisions are counted per
speed bin with 95 % Wilson intervals and explained
(:mod:`safe_brachistochrone.experiments.campaign_stats`).
"""

from __future__ import annotations

from pathlib import Path

from safe_brachistochrone.closed_loop.config import ClosedLoopConfig
from safe_brachistochrone.closed_loop.run import run_closed_loop
from safe_brachistochrone.experiments.campaign import run_campaign
from safe_brachistochrone.experiments.campaign_stats import collision_sentences
from safe_brachistochrone.experiments.report import Section, replay_lines
from safe_brachistochrone.experiments.report import markdown_table as _table
from safe_brachistochrone.plotting.campaign import plot_campaign
from safe_brachistochrone.plotting.closed_loop import plot_cspace, plot_timeline, plot_workspace
from safe_brachistochrone.viewer.html import write_replay_files
from safe_brachistochrone.viewer.sources import closed_loop_replay

__all__ = ["section_closed_loop", "speed_table"]


def section_closed_loop(out: Path, settings, executor, progress: bool) -> Section:
    """Figs. 11 and 12: the arm reaching its target around a person's hand; a small campaign.

    ``settings`` is :class:`safe_brachistochrone.experiments.reproduce.Settings` (its
    ``closed_loop_quick`` and ``campaign_n``).
    """
    sec = Section("closed_loop", "The closed loop with a person reaching in (Sections VI-B, VI-C)")
    config = ClosedLoopConfig().quick() if settings.closed_loop_quick else ClosedLoopConfig()
    run = run_closed_loop(config, method="md", law="blended")
    sec.figures += [
        Path(plot_cspace(run, out / "closed_loop_cspace.png")),
        Path(plot_workspace(run, out / "closed_loop_workspace.png")),
        Path(plot_timeline(run, out / "closed_loop_timeline.png")),
    ]
    replay = write_replay_files(closed_loop_replay(run, config), out / "closed_loop_replay")
    campaign = run_campaign(
        settings.campaign_n, seed=0, methods=("static", "md"), laws=("blended", "MAX"),
        config=config, executor=executor, progress=progress,
    )  # fmt: skip
    sec.figures += [Path(p) for p in plot_campaign(campaign, out)]
    summary = campaign.to_json()
    summary.pop("trials")
    trial = run.summary()
    sec.results = {"run": trial.to_dict(), "real_time_factor": run.real_time_factor,
                   "campaign": summary, "replay": replay}  # fmt: skip
    sec.text += [
        f"MD C-force with the blended stiffness law, a hand reaching into the arm's path at "
        f"{run.intrusion.speed:g} m/s: outcome {run.outcome}, smallest true distance "
        f"{run.min_distance * 1000:.1f} mm (Coal), peak contact force {run.peak_force:.1f} N, "
        f"{run.real_time_factor:.1f} times real time with the camera at 30 Hz.",
        "",
        *replay_lines(replay),
        f"Campaign: {campaign.n} randomized intrusions per C-force and law "
        f"({summary['collisions']} collisions in all; hand speed uniform in 0.05-2 m/s, "
        f"executor {campaign.executor}):",
        "",
    ]
    rows = [
        [key, g["n_trials"], g["collisions"], g["completed"], g["min_distance_m"]["q00"],
         g["peak_force_N"]["q100"]]
        for key, g in summary["results"].items()
    ]  # fmt: skip
    sec.text += _table(
        ["method / law", "trials", "collisions", "reached target", "smallest distance (m)",
         "largest peak force (N)"],
        rows,
    )  # fmt: skip
    sec.text += ["", *speed_table(summary["results"]), ""]
    sec.text += collision_sentences(summary["collisions_explained"])
    return sec


def speed_table(groups: dict[str, dict]) -> list[str]:
    """Collisions per speed bin and method/law: counts and 95 % Wilson intervals."""
    rows = [
        [key, f"{r['lo']:.1f}-{r['hi']:.1f}", f"{r['collisions']}/{r['n']}",
         f"{100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f} %"]
        for key, g in groups.items()
        for r in g["collision_rate_by_speed"]
    ]  # fmt: skip
    head = [
        "Collisions by the hand's speed (95 % Wilson intervals; few trials per bin give wide "
        "intervals):",
        "",
    ]
    return head + _table(["method / law", "speed (m/s)", "collided", "95 % interval"], rows)
