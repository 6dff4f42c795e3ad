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
    """Collision rate per bin of the person's hand speed (m/s), one line per method/law."""
    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    for key, ts in _groups(result).items():
        rows = collision_rate_by_speed(ts)
        ax.plot([r["speed"] for r in rows], [r["rate"] for r in rows], "o-", label=key)
    ax.set_xlabel("person's hand speed (m/s)")
    ax.set_ylabel("collision rate")
    ax.set_ylim(-0.05, 1.05)
    ax.axvline(SLOW_PERSON_SPEED, color="grey", ls=":", lw=1)
    ax.legend(fontsize=8)
    ax.set_title(f"collision rate, {result.n} intrusions per pair")
    fig.tight_layout()
    return fig


def distance_and_force_figure(result: CampaignResult) -> Figure:
    """Minimum true distance (mm) and peak contact force (N) of each trial against its speed."""
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for key, ts in _groups(result).items():
        speeds = [t.speed for t in ts]
        axes[0].scatter(speeds, [1000 * t.min_distance for t in ts], s=12, label=key)
        hits = [t for t in ts if t.collided]
        if hits:
            axes[1].scatter([t.speed for t in hits], [t.peak_force for t in hits], s=12, label=key)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set_xlabel("person's hand speed (m/s)")
    axes[0].set_ylabel("minimum true distance (mm)")
    axes[1].axhline(
        ISO_HAND_LIMIT_N, color="r", ls="--", lw=1, label="ISO/TS 15066 hand, transient (2 x 140 N)"
    )
    axes[1].set_xlabel("person's hand speed (m/s)")
    axes[1].set_ylabel("peak contact force (N)")
    peaks = [t.peak_force for t in result.trials if t.collided]
    axes[1].set_ylim(0.0, 1.1 * max([300.0, *peaks]))
    for ax in axes:
        ax.legend(fontsize=8)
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
        ax.legend(fontsize=8)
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
