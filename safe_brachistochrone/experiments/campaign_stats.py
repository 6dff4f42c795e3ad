"""A campaign's numbers that interpret it: intervals of the rates, and why the collisions happen.

* :func:`wilson_interval`: the Wilson score interval of a binomial proportion
  (E. B. Wilson, "Probable inference, the law of succession, and statistical
  inference", J. Am. Stat. Assoc. 22, 1927), which stays inside ``[0, 1]``
  and is not empty at 0 or ``n`` successes, unlike the normal approximation;
* :func:`perception_margin`: how far the hand moves before the C-force can
  see it, against the margin the C-obstacle keeps;
* :func:`explain_collisions`: for every intrusion that touched, which
  method/law pairs touched and whether the hand outran the camera there.

The perception argument (paper, Sec. VI-C: "a collision could occur if the
human velocity is greater than a threshold related to the depth sensor
bandwidth"): a frame is captured every ``1 / frame_rate`` seconds and arrives
``latency`` seconds later, so the C-force acts on where the hand was up to
``T_blind = latency + 1 / frame_rate`` ago. Eq. 2 marks a configuration as
obstacle when the arm comes within ``eps + footprint`` of what is seen (the
margin, m; ``footprint`` is how far the arm's tip moves within half a grid
cell). A hand at speed ``v`` crosses ``v T_blind`` unseen: when that exceeds
the margin, it is inside the arm's margin before any frame shows it there,
and no C-force or stiffness law can react in time. Staying ahead needs a
blind time below ``margin / v`` (a frame rate above ``1 / (margin / v -
latency)``) or a margin above ``v T_blind``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from safe_brachistochrone.closed_loop.result import TrialSummary

__all__ = [
    "SPEED_EDGES",
    "collision_rate_by_speed",
    "collision_sentences",
    "explain_collisions",
    "perception_margin",
    "wilson_interval",
]

#: Edges of the person's speed bins, m/s (the last bin is open).
SPEED_EDGES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0)
#: The normal quantile of a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of ``k`` successes in ``n`` trials (95 % by default).

    ``n = 0`` gives ``(0, 1)``: no evidence.
    """
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def perception_margin(perception, footprint: float) -> dict:
    """The camera's blind time (s) and the C-obstacle's margin (m) of a perception set-up.

    ``perception`` is a
    :class:`~safe_brachistochrone.closed_loop.perception.PerceptionConfig`;
    ``footprint`` the atlas's cell footprint, m. ``critical_speed_m_s`` is the
    hand speed that crosses the margin within the blind time.
    """
    blind = perception.latency + 1.0 / perception.frame_rate
    margin = perception.eps + footprint
    return {
        "latency_s": perception.latency,
        "frame_period_s": 1.0 / perception.frame_rate,
        "blind_time_s": blind,
        "eps_m": perception.eps,
        "footprint_m": footprint,
        "margin_m": margin,
        "critical_speed_m_s": margin / blind,
    }


def _needed(speed: float, margin: dict) -> dict:
    """What the hand at ``speed`` (m/s) would need: a shorter blind time or a wider margin."""
    blind_travel = speed * margin["blind_time_s"]
    allowed_blind = margin["margin_m"] / speed
    room = allowed_blind - margin["latency_s"]
    return {
        "blind_travel_m": blind_travel,
        "outruns_camera": blind_travel >= margin["margin_m"],
        "travel_over_margin": blind_travel / margin["margin_m"],
        "blind_time_needed_s": allowed_blind,
        "frame_rate_needed_hz": (1.0 / room) if room > 0 else math.inf,
        "margin_needed_m": blind_travel,
        "time_left_s": max(margin["margin_m"] - blind_travel, 0.0) / speed,
    }


def explain_collisions(trials: Sequence[TrialSummary], margin: dict) -> dict:
    """Which intrusions touched, under which method/law pairs, and whether the hand outran them.

    ``margin`` is :func:`perception_margin`'s dictionary. Returns ``pairs`` (the
    method/law pairs), ``intrusions`` (one entry per intrusion index that
    touched under some pair: its speed, the pairs that touched, ``all_pairs``,
    the peak forces and the :func:`_needed` figures), ``all_pairs_fail`` (the
    indices where every pair touched) and ``outran_camera`` (how many of the
    touched intrusions crossed the margin within the blind time).
    """
    pairs = sorted({f"{t.method}/{t.law}" for t in trials})
    by_index: dict[int, list[TrialSummary]] = {}
    for t in trials:
        by_index.setdefault(t.index, []).append(t)
    entries = []
    for index in sorted(by_index):
        ts = by_index[index]
        hit = [t for t in ts if t.collided]
        if not hit:
            continue
        speed = hit[0].speed
        entries.append(
            {
                "index": index,
                "speed_m_s": speed,
                "pairs": sorted(f"{t.method}/{t.law}" for t in hit),
                "all_pairs": len(hit) == len(ts) == len(pairs),
                "peak_force_N": {f"{t.method}/{t.law}": t.peak_force for t in hit},
                "min_distance_m": min(t.min_distance for t in hit),
                **_needed(speed, margin),
            }
        )
    return {
        "pairs": pairs,
        "margin": margin,
        "intrusions": entries,
        "all_pairs_fail": [e["index"] for e in entries if e["all_pairs"]],
        "outran_camera": sum(e["outruns_camera"] for e in entries),
    }


def collision_sentences(explained: dict) -> list[str]:
    """The report's sentences on the collisions, computed from :func:`explain_collisions`."""
    m = explained["margin"]
    entries = explained["intrusions"]
    head = (
        f"The camera's blind time is {1000 * m['blind_time_s']:.1f} ms (latency "
        f"{1000 * m['latency_s']:.0f} ms plus one frame period of {1000 * m['frame_period_s']:.1f}"
        f" ms) and the C-obstacle's margin {1000 * m['margin_m']:.0f} mm (eps "
        f"{1000 * m['eps_m']:.0f} mm plus the cell footprint {1000 * m['footprint_m']:.0f} mm): "
        f"a hand faster than {m['critical_speed_m_s']:.2f} m/s crosses the margin unseen."
    )
    if not entries:
        return [head + " No intrusion touched the arm."]
    lines = [
        head
        + f" {len(entries)} intrusion(s) touched under some pair, "
        + f"{len(explained['all_pairs_fail'])} under every pair "
        + f"({', '.join(explained['pairs'])}); {explained['outran_camera']} of them outran "
        "the camera.",
        "",
    ]
    for e in entries:
        who = "every pair" if e["all_pairs"] else ", ".join(e["pairs"])
        peak = max(e["peak_force_N"].values())
        if e["outruns_camera"]:
            why = (
                f"the hand moves {1000 * e['blind_travel_m']:.0f} mm within the blind time, "
                f"{e['travel_over_margin']:.2f} times the margin: it is inside the margin before "
                f"a frame shows it; staying ahead would need a blind time of "
                f"{1000 * e['blind_time_needed_s']:.0f} ms (a frame rate of "
                f"{e['frame_rate_needed_hz']:.0f} Hz at this latency) or a margin of "
                f"{1000 * e['margin_needed_m']:.0f} mm"
            )
        else:
            why = (
                f"the hand moves {1000 * e['blind_travel_m']:.0f} mm within the blind time, "
                f"{e['travel_over_margin']:.2f} times the margin: the first frame that shows "
                f"it within the margin leaves the arm {1000 * e['time_left_s']:.0f} ms to get "
                "out of the way of a hand aimed at its path, and the arm did not make it"
            )
        lines.append(
            f"- intrusion {e['index']} at {e['speed_m_s']:.2f} m/s touched under {who} "
            f"(largest peak force {peak:.0f} N): {why}."
        )
    return lines


def collision_rate_by_speed(
    trials: Sequence[TrialSummary], edges: Sequence[float] = SPEED_EDGES
) -> list[dict]:
    """Collision rate per bin of the person's speed.

    Returns one ``{"speed", "lo", "hi", "n", "collisions", "rate"}`` dictionary
    per non-empty bin; ``speed`` is the mean speed of the bin's trials (m/s);
    the last bin is ``[edges[-1], inf)``. ``rate`` is collisions over trials,
    ``ci_low`` and ``ci_high`` its 95 % :func:`wilson_interval`.
    """
    edges = list(edges)
    out = []
    speeds = np.array([t.speed for t in trials], dtype=float)
    hit = np.array([t.collided for t in trials], dtype=bool)
    bounds = list(zip(edges, edges[1:] + [math.inf], strict=True))
    for lo, hi in bounds:
        sel = (speeds >= lo) & (speeds < hi)
        n = int(np.count_nonzero(sel))
        if n == 0:
            continue
        c = int(np.count_nonzero(hit & sel))
        out.append(
            {
                "speed": float(speeds[sel].mean()),
                "lo": lo,
                "hi": hi,
                "n": n,
                "collisions": c,
                "rate": c / n,
                **dict(zip(("ci_low", "ci_high"), wilson_interval(c, n), strict=True)),
            }
        )
    return out
