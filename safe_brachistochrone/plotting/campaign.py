"""Figures of a safety campaign and of a fault study (paper, Sec. VI-C and VII).

* :func:`collision_rate_figure`: the collision rate against the person's hand speed;
* :func:`distance_and_force_figure`: the minimum true distance and the peak
  contact force of every trial against the speed;
* :func:`fault_study_figure`: collisions and the largest peak force per fault,
  with and without the fallback.

Each ``*_figure`` function builds a :class:`matplotlib.figure.Figure` (no
pyplot, no global backend); :func:`plot_campaign` and :func:`plot_fault_study`
save them as PNG files and return their paths.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from safe_brachistochrone.experiments.campaign import (
    ISO_HAND_LIMIT_N,
    CampaignResult,
    TrialSummary,
    collision_rate_by_speed,
)

#: The speed (m/s) at or below which the campaign's target is no collision.
SLOW_PERSON_SPEED = 0.2


def _groups(result: CampaignResult) -> dict[str, list[TrialSummary]]:
    groups: dict[str, list[TrialSummary]] = {}
    for t in result.trials:
        groups.setdefault(f"{t.method}/{t.law}", []).append(t)
    return groups


def collision_rate_figure(result: CampaignResult) -> Figure:
    """Collision rate per bin of the person's hand speed (m/s), one curve per method/law.

    Each point is a bin's rate with its 95 % Wilson interval (error bar) and its
    count ``collisions/trials`` beside it; the curves are offset sideways by a
    few hundredths of a m/s so that pairs with equal rates stay visible. The
    legend sits to the right of the axes, off the data.
    """
    fig = Figure(figsize=(8, 4.2))
    ax = fig.add_subplot()
    groups = _groups(result)
    width = 0.03 * max(len(groups) - 1, 1)
    markers = "osD^vP*X"
    for g, (key, ts) in enumerate(groups.items()):
        rows = collision_rate_by_speed(ts)
        shift = (g / max(len(groups) - 1, 1) - 0.5) * width if len(groups) > 1 else 0.0
        x = np.array([r["speed"] for r in rows]) + shift
        rate = np.array([r["rate"] for r in rows])
        err = np.array(
            [[r["rate"] - r["ci_low"] for r in rows], [r["ci_high"] - r["rate"] for r in rows]]
        )
        line = ax.errorbar(
            x, rate, yerr=err, fmt=markers[g % len(markers)] + "-", ms=5, lw=1, capsize=3,
            label=key,
        )  # fmt: skip
        colour = line[0].get_color()
        for xi, yi, r in zip(x, rate, rows, strict=True):
            ax.annotate(
                f"{r['collisions']}/{r['n']}", (xi, yi), textcoords="offset points",
                xytext=(4, 4 + 7 * g), fontsize=6, color=colour,
            )  # fmt: skip
    ax.set_xlabel("person's hand speed, bin mean (m/s)")
    ax.set_ylabel("collision rate (95 % Wilson interval)")
    ax.set_ylim(-0.05, 1.1)
    ax.axvline(SLOW_PERSON_SPEED, color="grey", ls=":", lw=1, label="0.2 m/s (no-contact target)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.set_title(f"collision rate, {result.n} intrusions per method/law; labels: collided/trials")
    fig.tight_layout()
    return fig


def distance_and_force_figure(result: CampaignResult) -> Figure:
    """Minimum true distance (mm) and peak contact force (N) of each trial against its speed."""
    fig = Figure(figsize=(12, 4.2))
    axes = fig.subplots(1, 2)
    for key, ts in _groups(result).items():
        speeds = [t.speed for t in ts]
        axes[0].scatter(speeds, [1000 * t.min_distance for t in ts], s=12, label=key)
        hits = [t for t in ts if t.collided]
        axes[1].scatter([t.speed for t in hits], [t.peak_force for t in hits], s=12, label=key)
    axes[0].axhline(0.0, color="k", lw=0.8, label="contact (0 mm)")
    axes[0].set_xlabel("person's hand speed (m/s)")
    axes[0].set_ylabel("minimum true distance, Coal (mm)")
    axes[0].set_title("clearance of every trial")
    axes[1].axhline(
        ISO_HAND_LIMIT_N, color="r", ls="--", lw=1, label="ISO/TS 15066 hand, transient (2 x 140 N)"
    )
    axes[1].set_xlabel("person's hand speed (m/s)")
    axes[1].set_ylabel("peak contact force (N)")
    axes[1].set_title("trials that touched")
    peaks = [t.peak_force for t in result.trials if t.collided]
    axes[1].set_ylim(0.0, 1.1 * max([300.0, *peaks]))
    for ax in axes:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


def fault_study_figure(study: dict) -> Figure:
    """Bar charts of collisions and the largest peak force (N) per fault, with and without fallback.

    ``study`` is the dictionary of
    :func:`safe_brachistochrone.experiments.campaign.run_fault_study`.
    """
    names = list(study["faults"])
    x = np.arange(len(names))
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for k, mode in enumerate(("fallback", "no_fallback")):
        col = [study["faults"][f][mode]["collisions"] for f in names]
        peak = [study["faults"][f][mode]["max_peak_force_N"] for f in names]
        axes[0].bar(x + (k - 0.5) * 0.4, col, width=0.4, label=mode.replace("_", " "))
        axes[1].bar(x + (k - 0.5) * 0.4, peak, width=0.4, label=mode.replace("_", " "))
    axes[1].axhline(
        study["iso_hand_limit_N"], color="r", ls="--", lw=1, label="ISO/TS 15066 hand, transient"
    )
    axes[0].set_ylabel(f"collisions (of {study['n']})")
    axes[1].set_ylabel("largest peak contact force (N)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_xlabel("sensor fault")
        ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, 1.01), ncols=3)
    fig.tight_layout()
    return fig


def _write(figures: dict[str, Figure], out_dir) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures.items():
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=120)
    return paths


def plot_campaign(result: CampaignResult, out_dir) -> list[Path]:
    """Figures of a campaign in ``out_dir``: collision rate vs speed, min distance, peak force.

    Returns the paths written (PNG).
    """
    return _write(
        {
            "collision_rate_vs_speed.png": collision_rate_figure(result),
            "distance_and_force_vs_speed.png": distance_and_force_figure(result),
        },
        out_dir,
    )


def plot_fault_study(study: dict, out_dir) -> list[Path]:
    """:func:`fault_study_figure` written to ``out_dir/faults.png``; returns ``[path]``."""
    return _write({"faults.png": fault_study_figure(study)}, out_dir)
