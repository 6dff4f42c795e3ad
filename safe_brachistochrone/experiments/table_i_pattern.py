"""The paper's Table I, its ratios to MAX, and its pattern judged claim by claim on a simulation.

Table I of Schiavi, Flacco and Bicchi (ICRA 2009, Sec. VI-A) was measured on
the real arm; a simulated arm cannot match its numbers, only its pattern (the
order of the columns, and how far apart they are). :func:`table1_pattern`
states each claim of that pattern with the simulated figures, the paper's,
whether it holds and by what margin; :func:`pattern_sentences` gives the
sentences of the reproduction report.

Every ``margin`` is relative and signed: positive when the claim holds (the
fraction by which it could shrink and still hold), negative when it fails.

Why the clamp lifts the arm. A clamped joint presses with its whole torque
capacity (Arimoto's position error asks several times more), and in the
McKibben model that capacity is proportional to the total pressure. A joint
free of gravity (the yaw) therefore presses at the 30 % floor with 30 % of
MAX's force, and CF-VSTb's impulse cannot fall below 0.30 of MAX's (0.33 in
this simulation with a yaw clamp, against the paper's 0.048). A joint that
lifts the arm spends part of its capacity on gravity and presses with the
rest, ``capacity(sigma) - g(q)``: at the 30 % floor the shoulder's 7.0 N m
barely holds the arm's 5.9 N m, so the soft arm yields, while at 68 % and
100 % most of the capacity presses (about 9.6 of 15.4 N m, and 16.6 of
22.5 N m). This is the paper's "if the stiffness is below 68 % the arm
workspace decreases": softness costs the torque that holds the arm up. The
package's tests check the steady clamping force against that balance,
computed independently of the simulator.

Why the pattern comes out (physics, not special cases): the softer the
joint, the less torque it has to brake, so it overshoots and lags more
(MIN); V-VST is soft only while fast. The peak force at the impact is mostly
the link's momentum against the sensor's spring (the muscles cannot change
their pressures within the impact), so it falls with the speed at impact: a
joint that softened on the way (CF-VST seeing the sensor) has less torque to
accelerate and arrives slower. Afterwards the clamped joint stops, V-VST
stiffens back to 100 % and presses like MAX, while CF-VST, inside the
sensor's C-obstacle, stays soft and presses with what its 68 % (a) or 30 %
(b) leave after holding the arm up. The simulated forces are larger than the
paper's (about 400 N against 176 N for MAX); the pattern, not the numbers,
is what a simulation of a chosen arm can reproduce.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

PAPER_TABLE_I = {
    "overshoot_pct": {"MAX": 1.48, "MIN": 19.17, "V-VST": 7.47, "CF-VSTa": 1.48, "CF-VSTb": 1.48},
    "mean_error_rad": {"MAX": 0.11, "MIN": 0.19, "V-VST": 0.11, "CF-VSTa": 0.11, "CF-VSTb": 0.11},
    "peak_force_N": {
        "MAX": 175.67,
        "MIN": 124.08,
        "V-VST": 143.17,
        "CF-VSTa": 146.95,
        "CF-VSTb": 104.92,
    },
    "impulse_3s_Ns": {
        "MAX": 20.54,
        "MIN": 12.19,
        "V-VST": 20.78,
        "CF-VSTa": 10.61,
        "CF-VSTb": 0.99,
    },
}
"""Table I of the paper (measured on the real arm), for side-by-side display."""

METRICS = ("overshoot_pct", "mean_error_rad", "peak_force_N", "impulse_3s_Ns")
"""Table I's rows: free-run overshoot (%) and mean error (rad), peak force (N), impulse (N s)."""

RATIO_METRICS = ("peak_force_N", "impulse_3s_Ns")
"""The rows given also as ratios to MAX's (the clamped collision's)."""

CLAMP_TOLERANCE = 0.10
"""V-VST "clamps as hard as MAX" when its impulse is within this fraction of MAX's."""

FAR_BELOW = 0.2
"""CF-VSTb's impulse is "by far the lowest" at most this fraction of the next lowest
(the paper's: 0.99 against 10.61 N s, 0.093)."""


@dataclass(frozen=True)
class PatternClaim:
    """One claim of Table I's pattern, judged on a set of figures.

    Attributes:
        claim: the claim, as the paper's results show it.
        holds: whether the simulated figures show it.
        margin: relative margin, positive when it holds (module docstring).
        sentence: the claim with the simulated and the paper's figures.
    """

    claim: str
    holds: bool
    margin: float
    sentence: str

    def to_json(self) -> dict:
        """``{"claim", "holds", "margin", "sentence"}``."""
        return asdict(self)


def ratios_to_max(figures: dict) -> dict[str, dict[str, float]]:
    """Each column's peak force and impulse over MAX's: ``{metric: {column: ratio}}``."""
    return {
        key: {n: float(v / figures[key]["MAX"]) for n, v in figures[key].items()}
        for key in RATIO_METRICS
    }


def _judged(claim: str, margin: float, detail: str) -> PatternClaim:
    verdict = f"holds, margin {margin:.0%}" if margin > 0 else f"does not hold ({margin:.0%})"
    return PatternClaim(claim, bool(margin > 0), float(margin), f"{claim}: {detail}; {verdict}.")


def _extreme(fig: dict, key: str, column: str, largest: bool) -> tuple[str, float, float]:
    """(next column, its value, the relative margin) of ``column`` as the extreme of ``key``."""
    others = {n: v for n, v in fig[key].items() if n != column}
    nxt = (max if largest else min)(others, key=others.get)
    v, w = fig[key][column], others[nxt]
    return nxt, w, ((v - w) / w if largest else (w - v) / w)


def _free_claims(fig: dict, paper: dict) -> list[PatternClaim]:
    over, err, p_over, p_err = (
        fig["overshoot_pct"],
        fig["mean_error_rad"],
        paper["overshoot_pct"],
        paper["mean_error_rad"],
    )
    nxt, w, margin = _extreme(fig, "overshoot_pct", "MIN", largest=True)
    out = [
        _judged(
            "MIN overshoots most",
            margin,
            f"{over['MIN']:.2f} % against {nxt}'s {w:.2f} % "
            f"(paper {p_over['MIN']:.2f} % against {p_over['V-VST']:.2f} %)",
        )
    ]
    nxt, w, margin = _extreme(fig, "mean_error_rad", "MIN", largest=True)
    out.append(
        _judged(
            "MIN tracks worst",
            margin,
            f"mean error {err['MIN']:.3f} rad against {nxt}'s {w:.3f} rad "
            f"(paper {p_err['MIN']:.2f} against {p_err['MAX']:.2f} rad)",
        )
    )
    out.append(
        _judged(
            "V-VST overshoots more than MAX",
            (over["V-VST"] - over["MAX"]) / over["MAX"],
            f"{over['V-VST']:.2f} % against {over['MAX']:.2f} % "
            f"(paper {p_over['V-VST']:.2f} % against {p_over['MAX']:.2f} %)",
        )
    )
    return out


def _peak_claims(ratio: dict, paper_ratio: dict) -> list[PatternClaim]:
    peak, p_peak = ratio["peak_force_N"], paper_ratio["peak_force_N"]
    fig = {"peak_force_N": peak}
    nxt, w, _ = _extreme(fig, "peak_force_N", "MAX", largest=True)
    lo_next, lo_w, lo_margin = _extreme(fig, "peak_force_N", "CF-VSTb", largest=False)
    return [
        _judged(
            "MAX has the highest peak force",
            1.0 - w,
            f"the next highest, {nxt}'s, is {w:.2f} of MAX's (paper {nxt} {p_peak[nxt]:.2f})",
        ),
        _judged(
            "V-VST hits softer than MAX",
            1.0 - peak["V-VST"],
            f"V-VST's peak force is {peak['V-VST']:.2f} of MAX's (paper {p_peak['V-VST']:.2f})",
        ),
        _judged(
            "CF-VSTb has the lowest peak force",
            lo_margin,
            f"CF-VSTb's peak force is {peak['CF-VSTb']:.2f} of MAX's (paper "
            f"{p_peak['CF-VSTb']:.2f}), the next lowest {lo_next}'s {lo_w:.2f} "
            f"(paper {p_peak[lo_next]:.2f})",
        ),
    ]


def _impulse_claims(ratio: dict, paper_ratio: dict) -> list[PatternClaim]:
    imp, p_imp = ratio["impulse_3s_Ns"], paper_ratio["impulse_3s_Ns"]
    nxt, w, _ = _extreme({"i": imp}, "i", "CF-VSTb", largest=False)
    p_others = {n: v for n, v in p_imp.items() if n != "CF-VSTb"}
    p_next = min(p_others.values())
    far = imp["CF-VSTb"] / w
    return [
        _judged(
            "V-VST clamps as hard as MAX",
            1.0 - abs(imp["V-VST"] - 1.0) / CLAMP_TOLERANCE,
            f"its impulse is {imp['V-VST']:.2f} of MAX's (paper {p_imp['V-VST']:.2f}; "
            f"within {CLAMP_TOLERANCE:.0%})",
        ),
        _judged(
            "CF-VSTb's impulse is by far the lowest",
            1.0 - far / FAR_BELOW,
            f"{imp['CF-VSTb']:.3f} of MAX's and {far:.2f} of the next lowest, {nxt}'s "
            f"(paper {p_imp['CF-VSTb']:.3f} and {p_imp['CF-VSTb'] / p_next:.3f}; "
            f"at most {FAR_BELOW:.0%} of it)",
        ),
    ]


def table1_pattern(figures: dict, paper: dict = PAPER_TABLE_I) -> list[PatternClaim]:
    """The claims of Table I's pattern judged on ``figures`` (``{metric: {column: value}}``).

    The free-run claims need the overshoot and mean error of MAX, MIN and
    V-VST, and are left out when they are missing or NaN (clamped runs only);
    the clamped-run claims need MAX, MIN, V-VST and CF-VSTb among the columns
    of the peak force and impulse, and are left out otherwise. Only the paper's columns
    (those of ``paper``) are judged: a column the paper has not (MPC-VST) is left out.
    """
    ours = set(paper["peak_force_N"])
    figures = {
        k: {n: v for n, v in figures[k].items() if n in ours} for k in METRICS if k in figures
    }
    columns = set(figures.get("peak_force_N", {}))
    free = figures.get("overshoot_pct", {})
    out: list[PatternClaim] = []
    if {"MAX", "MIN", "V-VST"} <= set(free) and not any(math.isnan(v) for v in free.values()):
        out += _free_claims(figures, paper)
    if {"MAX", "MIN", "V-VST", "CF-VSTb"} <= columns:
        ratio, paper_ratio = ratios_to_max(figures), ratios_to_max(paper)
        out += _peak_claims(ratio, paper_ratio) + _impulse_claims(ratio, paper_ratio)
    return out


def pattern_sentences(figures: dict, paper: dict = PAPER_TABLE_I) -> list[str]:
    """The sentences of :func:`table1_pattern`, one per claim, for the reproduction report."""
    return [claim.sentence for claim in table1_pattern(figures, paper)]
